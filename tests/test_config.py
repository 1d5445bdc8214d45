"""Scenario models and TOML loading (SPEC §10)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from crsaet.config import dump_scenario, load_scenario
from crsaet.errors import ScenarioError
from crsaet.scenarios import builtin_names, builtin_path, resolve

MINIMAL = """
[[uavs]]
position = [100.0, 100.0]

[[targets]]
position = [3000.0, 1500.0]
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_minimal_file_gets_table1_defaults(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, MINIMAL))
    assert s.name == "s"
    assert s.area.size == (6000.0, 6000.0) and s.area.cells == (100, 100)
    assert s.uav.speed == 25.0 and s.uav.max_turn == pytest.approx(math.pi / 4)
    assert s.uav.sensor_radius == 800.0 and s.uav.comm_radius == 2000.0
    assert s.uavs[0].heading == pytest.approx(math.pi / 2)
    assert s.targets[0].sense_radius == 900.0
    assert s.step_distance == 125.0
    assert s.grid.dx == 60.0


def test_builtins_match_the_paper_tables() -> None:
    assert set(builtin_names()) >= {
        "prediction",
        "scenario1",
        "scenario2",
        "scenario3",
        "multi-entry",
    }
    s1 = resolve("scenario1")
    assert [t.position for t in s1.targets] == [
        (3000, 1500),
        (500, 2300),
        (2700, 4200),
        (1500, 4800),
        (5500, 5000),
    ]
    assert s1.targets[4].speed == 0.0
    assert [z.cost_radius for z in s1.no_fly_zones] == [450.0, 450.0]
    assert [u.position[0] for u in s1.uavs] == [100, 1000, 2000, 3000, 4000, 5000, 6000]
    s2 = resolve("scenario2")
    assert [u.fails_at for u in s2.uavs] == [None, None, None, 30, None, None, None]
    s3 = resolve("scenario3")
    assert [t.appears_at for t in s3.targets] == [0, 0, 0, 13, 28, 52]
    assert s3.targets[1].heading == 8.0  # printed in rad, kept as given
    p = resolve("prediction")
    assert [t.heading for t in p.targets] == pytest.approx([math.pi / 2, 0, 0, math.pi / 2])


def test_round_trip_through_toml(tmp_path: Path) -> None:
    s = resolve("scenario3")
    p = tmp_path / "copy.toml"
    p.write_text(dump_scenario(s))
    again = load_scenario(p)
    assert again.model_dump(exclude={"name"}) == s.model_dump(exclude={"name"})
    assert again.config_hash() == s.config_hash()


@pytest.mark.parametrize(
    ("text", "needles"),
    [
        (
            MINIMAL + "\n[uav]\nsensor_radus = 800.0\n",
            ["uav.sensor_radus", "unknown key", "sensor_radius"],
        ),
        (MINIMAL + "\n[uav]\nsensor_radius = -5.0\n", ["uav.sensor_radius", "greater than 0"]),
        (
            MINIMAL.replace("3000.0, 1500.0", "7000.0, 1500.0"),
            ["targets.0.position: [7000.0, 1500.0] is outside the area"],
        ),
        (
            MINIMAL + "\n[uav]\ndetection_prob = 0.1\n",
            ["uav.detection_prob: 0.1 must exceed false_alarm_prob"],
        ),
        ("[[uavs]]\nposition = [1.0, 1.0]\n", ["targets", "required"]),
        (
            MINIMAL + "\n[[no_fly_zones]]\ncenter = [100.0, 100.0]\nradius = 300.0\n",
            ["uavs.0.position: [100.0, 100.0] is inside no_fly_zones.0"],
        ),
        ("this is = not toml [", ["not valid TOML"]),
    ],
)
def test_bad_input_names_the_key(tmp_path: Path, text: str, needles: list[str]) -> None:
    with pytest.raises(ScenarioError) as exc:
        load_scenario(write(tmp_path, text))
    msg = str(exc.value)
    assert str(tmp_path) in msg
    for n in needles:
        assert n in msg


def test_missing_file_and_unknown_name() -> None:
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario("does/not/exist.toml")
    with pytest.raises(ScenarioError, match="neither a built-in"):
        resolve("scenario9")


def test_config_hash_ignores_name_but_not_content() -> None:
    s = resolve("scenario1")
    assert s.model_copy(update={"name": "other"}).config_hash() == s.config_hash()
    assert resolve("scenario2").config_hash() != s.config_hash()


def test_builtin_files_exist() -> None:
    for name in builtin_names():
        assert builtin_path(name).is_file()


def test_method_table_is_checked_when_the_scenario_loads(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError) as exc:
        load_scenario(write(tmp_path, MINIMAL + "\n[method.planner]\nhorizn = 3\n"))
    assert "planner.horizn: unknown key" in str(exc.value) and "horizon" in str(exc.value)
    ok = load_scenario(write(tmp_path, MINIMAL + "\n[method.planner]\nhorizon = 2\n"))
    assert ok.method is not None and ok.method.values() == {"planner": {"horizon": 2}}
    assert ok.method.planner.horizon == 2 and ok.method.prediction is None


def test_the_scenario_grid_is_built_once_per_area() -> None:
    from crsaet.scenarios import resolve

    sc = resolve("scenario1")
    assert sc.grid is sc.grid and sc.redacted().grid is sc.grid
    coarse = sc.model_copy(update={"area": sc.area.model_copy(update={"cells": (50, 50)})})
    assert coarse.grid.shape == (50, 50) and sc.grid.shape == (100, 100)
    assert sc == resolve("scenario1")  # the cache is not part of the scenario's value


def test_choices_are_enums_or_literals() -> None:
    import pydantic

    from crsaet.config import DiffusionForm, PredictionConfig

    assert PredictionConfig(diffusion_form="flux").diffusion_form is DiffusionForm.FLUX
    with pytest.raises(pydantic.ValidationError):
        PredictionConfig(connectivity=6)
    with pytest.raises(pydantic.ValidationError):
        PredictionConfig(diffusion_form="upwind")
