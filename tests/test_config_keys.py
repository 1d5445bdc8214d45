"""Nested planner and allocation keys, the deprecated flat ones, and typed ``[method]`` tables.

The flat keys of before the groups (``planner.w_assign``, ``allocation.auction_scope``)
still load, each with one warning naming its new key; an unknown key is still an error
naming the allowed ones.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
import typing
from pathlib import Path

import pytest

from crsaet.config import (
    AllocationConfig,
    Frozen,
    MethodConfig,
    PlannerConfig,
    PsoConfig,
    load_scenario,
    scenario_from_dict,
)
from crsaet.env.config import EnvConfig
from crsaet.env.core import SearchCore
from crsaet.errors import ConfigDeprecationWarning, MethodError, ScenarioError
from crsaet.sim.methods import get_method

MINIMAL = """max_steps = 40
[[uavs]]
position = [100.0, 100.0]

[[targets]]
position = [3000.0, 1500.0]
"""
OLD_TABLE = "\n[method.planner]\nw_assign = 20\nseparation_guard = false\n"


def crsaet(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "crsaet.cli", *args], capture_output=True, text=True, timeout=300
    )


GROUPED: list[type[Frozen]] = [PlannerConfig, AllocationConfig]


def _changed(value: object, choices: tuple[object, ...]) -> object:
    """A valid value other than the default ``value`` (``choices``: a Literal's values)."""
    if choices:
        return next(c for c in choices if c != value)
    if isinstance(value, bool):
        return not value
    if value is None:
        return 0.5
    if isinstance(value, int):
        return value + 1
    assert isinstance(value, float)
    return value / 2


@pytest.mark.parametrize("model", GROUPED, ids=lambda m: m.key_path)
def test_every_flat_key_loads_into_its_group_with_a_warning_naming_it(
    model: type[Frozen],
) -> None:
    path = model.key_path
    for old, (group, new) in model.legacy_keys.items():
        sub = type(getattr(model(), group))
        value = getattr(getattr(model(), group), new)
        ann = sub.model_fields[new].annotation
        choices = typing.get_args(ann) if typing.get_origin(ann) is typing.Literal else ()
        changed = _changed(value, choices)
        with pytest.warns(ConfigDeprecationWarning, match=rf"{path}\.{group}\.{new}$"):
            cfg = model.model_validate({old: changed})
        assert getattr(getattr(cfg, group), new) == changed
        assert cfg == model.model_validate({group: {new: changed}})
        assert cfg != model()
    assert issubclass(ConfigDeprecationWarning, DeprecationWarning)


@pytest.mark.parametrize("model", GROUPED, ids=lambda m: m.key_path)
def test_no_flat_key_is_still_a_key_and_every_group_key_exists(model: type[Frozen]) -> None:
    # an old key that were also a group's or a field's name could not be told apart
    assert not set(model.legacy_keys) & set(model.model_fields)
    targets = list(model.legacy_keys.values())
    assert len(set(targets)) == len(targets)  # one old key per new key
    for group, new in targets:
        assert new in type(getattr(model(), group)).model_fields, (group, new)


def test_overrides_and_presets_with_flat_keys_equal_the_nested_ones() -> None:
    with pytest.warns(DeprecationWarning) as caught:
        old = get_method("crs-aet", {"planner": {"particles": 8, "w1": 0.0}})
    assert sorted(str(w.message) for w in caught) == [
        "planner.particles is deprecated; write planner.pso.particles",
        "planner.w1 is deprecated; write planner.weights.w1",
    ]
    new = get_method("crs-aet", {"planner": {"pso": {"particles": 8}, "weights": {"w1": 0.0}}})
    assert old == new and new.planner.pso.particles == 8 and new.planner.weights.w1 == 0.0
    with pytest.warns(DeprecationWarning, match="planner.safety.separation_guard"):
        preset = MethodConfig.model_validate(
            {"name": "mine", "planner": {"separation_guard": False}}
        )
    assert not preset.planner.safety.separation_guard
    env = EnvConfig.build(
        {"method": "sweep", "method_overrides": {"planner": {"sweep_overlap": 0.3}}}
    )
    with pytest.warns(DeprecationWarning, match="planner.sweep.overlap"):
        core = SearchCore("scenario1", env)
    assert core.method.planner.sweep.overlap == 0.3


def test_an_old_key_and_its_new_key_together_is_an_error() -> None:
    with pytest.raises(MethodError, match=r"keep only planner\.pso\.particles"):
        get_method("crs-aet", {"planner": {"particles": 8, "pso": {"particles": 9}}})


def test_pso_defaults_live_in_the_config_only() -> None:
    import inspect

    from crsaet.planning.pso import maximise

    sig = inspect.signature(maximise).parameters
    for name, field in PsoConfig.model_fields.items():
        assert sig[name].default == field.default


def test_cli_set_with_a_flat_key_warns_once_and_runs_the_nested_method(tmp_path: Path) -> None:
    common = ("run", "scenario1", "--method", "sweep", "--max-steps", "4", "--no-plot")
    r = crsaet(*common, "--set", "planner.sweep_overlap=0.3", "--out", str(tmp_path / "old"))
    assert r.returncode == 0, r.stderr
    assert r.stderr.splitlines() == [
        "warning: planner.sweep_overlap is deprecated; write planner.sweep.overlap"
    ]
    r = crsaet(*common, "--set", "planner.sweep.overlap=0.3", "--out", str(tmp_path / "new"))
    assert r.returncode == 0 and r.stderr == ""
    old, new = (json.loads((tmp_path / d / "result.json").read_text()) for d in ("old", "new"))
    assert old["method_config"] == new["method_config"]
    assert old["method_config"]["planner"]["sweep"]["overlap"] == 0.3
    assert old["coverage_curve"] == new["coverage_curve"]


def test_cli_unknown_keys_are_one_error_line_naming_the_allowed_ones(tmp_path: Path) -> None:
    r = crsaet("run", "scenario1", "--set", "planner.particlez=3", "--out", str(tmp_path))
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1
    assert (
        "planner.particlez: unknown key; allowed keys here: greedy, horizon, kind, pso" in r.stderr
    )
    r = crsaet("run", "scenario1", "--set", "planner.pso.speed=3", "--out", str(tmp_path))
    assert r.returncode == 2 and "planner.pso.speed: unknown key" in r.stderr
    assert "velocity_clamp" in r.stderr
    toml = tmp_path / "bad.toml"
    toml.write_text(MINIMAL + "\n[method.planner.weights]\nw9 = 1.0\n")
    r = crsaet("validate", str(toml))
    assert r.returncode == 2 and "method.planner.weights.w9: unknown key" in r.stderr


def test_cli_scenario_table_with_flat_keys_warns_and_flies_the_nested_method(
    tmp_path: Path,
) -> None:
    toml = tmp_path / "old.toml"
    toml.write_text(MINIMAL + OLD_TABLE)
    r = crsaet("run", str(toml), "--method", "sweep", "--no-plot", "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    assert r.stderr.splitlines() == [
        "warning: planner.w_assign is deprecated; write planner.weights.w_assign",
        "warning: planner.separation_guard is deprecated; write planner.safety.separation_guard",
    ]
    planner = json.loads((tmp_path / "o" / "result.json").read_text())["method_config"]["planner"]
    assert planner["weights"]["w_assign"] == 20.0 and planner["safety"]["separation_guard"] is False


def test_method_table_is_typed_and_checked_with_key_paths(tmp_path: Path) -> None:
    p = tmp_path / "s.toml"
    p.write_text(
        MINIMAL + "\n[method.planner.pso]\nparticles = 12\n[method.prediction]\ngamma = 0.2\n"
    )
    s = load_scenario(p)
    assert s.method is not None
    assert s.method.planner.pso.particles == 12 and s.method.planner.weights is None
    assert s.method.prediction.gamma == 0.2 and s.method.allocation is None
    assert s.method.values() == {
        "planner": {"pso": {"particles": 12}},
        "prediction": {"gamma": 0.2},
    }
    p.write_text(MINIMAL + "\n[method.planner.pso]\nparticles = 1\n")
    with pytest.raises(ScenarioError, match=r"method\.planner\.pso\.particles: .*greater than"):
        load_scenario(p)
    p.write_text(MINIMAL + '\n[method.allocation]\ntracks = "truth"\n')
    with pytest.raises(ScenarioError, match=r"method\.allocation\.tracks: .*reference = true"):
        load_scenario(p)


def test_scenario_hash_of_a_method_table_is_the_one_of_before_the_groups() -> None:
    # hashes computed by the code of before the planner groups, for the same two files
    with pytest.warns(DeprecationWarning):
        old = scenario_from_dict(tomllib.loads(MINIMAL + OLD_TABLE), "t")
    assert old.config_hash() == "caed206f41395c00"
    assert scenario_from_dict(tomllib.loads(MINIMAL), "t").config_hash() == "ace27e49ff44cbee"
    # the table is dumped as written, so a worker that rebuilds the scenario (and the
    # result.json it writes) keeps the hash
    dumped = old.model_dump(mode="json")
    assert dumped["method"] == {"planner": {"w_assign": 20, "separation_guard": False}}
    with pytest.warns(DeprecationWarning):
        assert scenario_from_dict(dumped, "t").config_hash() == "caed206f41395c00"


# method hashes computed by the code of before the allocation groups, from the same
# overrides written in the flat keys (allocation.coverage_tasks, ...)
ALLOCATION_HASHES = {
    "coverage tasks": ("crs-aet+", {"coverage": {"tasks": True}}, "81ace0814800b09e"),
    "coverage all": (
        "crs-aet+",
        {
            "coverage": {
                "tasks": True, "map": "uncertainty", "fixes": False, "region": 2000.0,
                "distance": 8000.0, "hysteresis": 0.1, "deconflict": "heard", "memory": 2,
            }
        },
        "e7df1b50ef3e406d",
    ),
    "heard": ("crs-aet+", {"auction": {"scope": "heard"}}, "f1f4bc210a41ab53"),
    "auction all": (
        "crs-aet",
        {
            "auction": {
                "price": 0.5, "max_rounds": 3, "min_bid": 0.0, "fill_first": False,
                "scope": "heard", "memory": 7,
            }
        },
        "dfbc5868bf8bd404",
    ),
    "bearing": ("crs-aet+", {"bearing": {"limit": True, "angle": 0.5}}, "489cd580948a75d9"),
    "target graph": (
        "imraa", {"target_proximity": {"enabled": True, "radius": 2000.0}}, "ad4a436271c7f933"
    ),
    "dhba load": ("dhba+", {"dhba": {"load_term": False}}, "fd3a53ec81c86de4"),
    "top and groups": (
        "crs-aet+",
        {"mu": 0.3, "nu": 0.0, "clip_distance": False, "coverage": {"tasks": True},
         "auction": {"scope": "heard"}},
        "6601d83e580061be",
    ),
    "defaults given": (
        "crs-aet+",
        {"auction": {"scope": "global", "price": 0.8}, "coverage": {"tasks": False}},
        "d14f83296157466f",
    ),
}  # fmt: skip


@pytest.mark.parametrize("label", list(ALLOCATION_HASHES))
def test_allocation_options_keep_the_method_hash_of_before_the_groups(label: str) -> None:
    from crsaet.experiments.runner import RunSpec
    from crsaet.scenarios import resolve

    base, overrides, pinned = ALLOCATION_HASHES[label]
    method = get_method(base, {"allocation": overrides})
    assert RunSpec("s", resolve("scenario1"), label, method, 0).key.method_hash == pinned


def test_cli_set_with_a_flat_allocation_key_warns_once_and_flies_the_same_mission(
    tmp_path: Path,
) -> None:
    common = ("run", "scenario1", "--max-steps", "30", "--no-plot")
    r = crsaet(*common, "--set", "allocation.auction_scope=heard", "--out", str(tmp_path / "old"))
    assert r.returncode == 0, r.stderr
    assert r.stderr.splitlines() == [
        "warning: allocation.auction_scope is deprecated; write allocation.auction.scope"
    ]
    r = crsaet(*common, "--set", "allocation.auction.scope=heard", "--out", str(tmp_path / "new"))
    assert r.returncode == 0 and r.stderr == ""
    old, new = (json.loads((tmp_path / d / "result.json").read_text()) for d in ("old", "new"))
    assert old["method_config"] == new["method_config"]
    assert old["method_config"]["allocation"]["auction"]["scope"] == "heard"
    for key in ("coverage_curve", "detection_steps", "assignment_conflicts", "steps"):
        assert old[key] == new[key], key
    r = crsaet(
        *common, "--set", "allocation.auction_scope=heard", "--set",
        "allocation.auction.scope=global", "--out", str(tmp_path / "both"),
    )  # fmt: skip
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1
    assert "keep only allocation.auction.scope" in r.stderr
    r = crsaet(*common, "--set", "allocation.auction.scope=near", "--out", str(tmp_path / "b"))
    assert r.returncode == 2 and "allocation.auction.scope" in r.stderr
    assert "Traceback" not in r.stderr


def test_scenario_hash_of_a_flat_allocation_table_is_the_one_of_before_the_groups() -> None:
    table = '\n[method.allocation]\ncoverage_tasks = true\nauction_scope = "heard"\nprice = 0.5\n'
    with pytest.warns(DeprecationWarning) as caught:
        old = scenario_from_dict(tomllib.loads(MINIMAL + table), "t")
    assert sorted(str(w.message) for w in caught) == [
        "allocation.auction_scope is deprecated; write allocation.auction.scope",
        "allocation.coverage_tasks is deprecated; write allocation.coverage.tasks",
        "allocation.price is deprecated; write allocation.auction.price",
    ]
    assert old.config_hash() == "1e554567076f4c19"  # computed by the code of before
    assert old.method is not None
    assert old.method.values() == {
        "allocation": {"coverage": {"tasks": True}, "auction": {"scope": "heard", "price": 0.5}}
    }
