"""Registries by name, and third-party stages and methods through entry points."""

from __future__ import annotations

import importlib
import textwrap
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from crsaet.cli import app
from crsaet.config import PlannerConfig, Scenario
from crsaet.errors import MethodError
from crsaet.planning import PLANNERS, PlanningContext, PlanningResult
from crsaet.prediction import PREDICTORS
from crsaet.registry import Registry
from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission
from crsaet.sim.methods import METHODS, get_method

PLUGIN = """
import numpy as np
from crsaet.config import MethodConfig
from crsaet.planning import PlanningResult

class Straight:
    name = "straight"

    def __init__(self, config, scenario):
        self.n = scenario.n_uavs

    def plan(self, ctx, rng):
        zero = np.zeros(self.n)
        return PlanningResult.from_commands(zero)

STRAIGHT = MethodConfig.model_validate(
    {"name": "straight-flight", "description": "fly straight (plugin)",
     "prediction": {"kind": "none"}, "allocation": {"kind": "none"},
     "planner": {"kind": "straight"}}
)
"""


@pytest.fixture
def plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """A tiny installed distribution on sys.path: a planner and a method by entry points."""
    (tmp_path / "crsaet_plugin_example.py").write_text(textwrap.dedent(PLUGIN))
    info = tmp_path / "crsaet_plugin_example-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: crsaet-plugin-example\nVersion: 0.1\n"
    )
    (info / "entry_points.txt").write_text(
        "[crsaet.planners]\nstraight = crsaet_plugin_example:Straight\n\n"
        "[crsaet.methods]\nstraight-flight = crsaet_plugin_example:STRAIGHT\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.invalidate_caches()
    for reg in (PLANNERS, METHODS):
        monkeypatch.setattr(reg, "_loaded", False)
    yield
    PLANNERS.unregister("straight")
    METHODS.unregister("straight-flight")


def test_entry_points_add_a_planner_and_a_method(plugin: None) -> None:
    assert "straight" in PLANNERS.names()
    assert PLANNERS.origin("straight") == "crsaet-plugin-example"
    m = get_method("straight-flight")
    assert m.planner.kind == "straight"
    res = Mission(resolve("scenario1"), m, 0, record=True, max_steps=4).run()
    assert res.steps == 4 and res.method == "straight-flight"
    out = CliRunner().invoke(app, ["methods"], env={"COLUMNS": "200"})
    assert out.exit_code == 0
    assert "straight-flight" in out.output and "crsaet-plugin-example" in out.output


def test_built_ins_are_registered_and_named_as_their_kinds() -> None:
    assert PLANNERS.names()[:3] == ["dcrto", "greedy", "sweep"]
    assert set(PREDICTORS.names()) >= {"none", "gaussian", "isotropic", "directional"}
    assert METHODS.names()[0] == "crs-aet" and "oracle" in METHODS.names()


def test_unknown_names_and_duplicates_are_method_errors() -> None:
    with pytest.raises(MethodError, match=r"planner.kind: unknown planner 'nope'"):
        get_method("sweep", {"planner": {"kind": "nope"}})
    with pytest.raises(MethodError, match="unknown method 'nope'"):
        get_method("nope")
    with pytest.raises(MethodError, match="registered twice"):
        PLANNERS.register("sweep", PLANNERS.get("sweep"))


def test_a_broken_entry_point_names_itself(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    info = tmp_path / "broken_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[crsaet.test-broken]\nbad = no_such_module:X\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.invalidate_caches()
    reg: Registry[object] = Registry("crsaet.test-broken", "thing")
    with pytest.raises(MethodError, match=r"cannot load thing .bad.*no_such_module"):
        reg.names()


def test_a_registered_planner_runs_in_a_mission() -> None:
    class Left:
        name = "left"

        def __init__(self, config: PlannerConfig, scenario: Scenario) -> None:
            pass

        def plan(self, ctx: PlanningContext, rng: np.random.Generator) -> PlanningResult:
            n = ctx.knowledge.n_uavs
            c = np.full(n, 0.05)
            return PlanningResult.from_commands(c)

    PLANNERS.register("left", Left)
    try:
        m = get_method("sweep", {"planner": {"kind": "left"}})
        mission = Mission(resolve("scenario1"), m, 0, record=False, max_steps=2)
        mission.run()
        assert mission.stages.planner.name == "left"
    finally:
        PLANNERS.unregister("left")
