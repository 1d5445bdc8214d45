"""Nested planner keys, the deprecated flat ones, and typed ``[method]`` tables.

The flat planner keys of before the groups (``planner.w_assign``) still load, each with one
warning naming its new key; an unknown key is still an error naming the allowed ones.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from crsaet.config import (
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


def test_every_flat_key_loads_into_its_group_with_a_warning_naming_it() -> None:
    for old, (group, new) in PlannerConfig.legacy_keys.items():
        value = getattr(getattr(PlannerConfig(), group), new)
        if isinstance(value, bool):
            changed: object = not value
        else:
            changed = value + 1 if isinstance(value, int) else value / 2
        with pytest.warns(ConfigDeprecationWarning, match=rf"planner\.{group}\.{new}$"):
            cfg = PlannerConfig.model_validate({old: changed})
        assert getattr(getattr(cfg, group), new) == changed
        assert cfg == PlannerConfig.model_validate({group: {new: changed}})
    assert issubclass(ConfigDeprecationWarning, DeprecationWarning)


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
