"""The learned predictor in missions: its preset, its studies beside crs-aet+, and Fig. 14."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crsaet.experiments.map_evolution import columns, map_evolution, sdd_scenario
from crsaet.experiments.paper import LEARNED_SCENARIOS, main_studies, resolve_studies
from crsaet.experiments.suite import suite_studies
from crsaet.scenarios import resolve
from crsaet.sim.methods import get_method
from crsaet.sim.recorder import decode_maps, load_trajectory


def crsaet(*args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "crsaet.cli", *args], capture_output=True, text=True, timeout=timeout
    )


def test_learned_preset_is_crs_aet_plus_with_the_learned_predictor() -> None:
    learned, plus = get_method("crs-aet-learned+"), get_method("crs-aet+")
    assert learned.prediction.kind == "learned" and learned.prediction.peak_hold
    skip = {"name", "description"}
    a = learned.model_dump(exclude=skip)
    b = plus.model_dump(exclude=skip)
    assert a["prediction"].pop("kind") == "learned"
    assert b["prediction"].pop("kind") == "directional"
    assert a == b
    r = crsaet("methods")
    assert r.returncode == 0, r.stderr
    assert "crs-aet-learn" in r.stdout


def test_learned_studies_pair_the_preset_with_crs_aet_plus_on_the_paper_scenarios() -> None:
    studies = resolve_studies("learned")
    assert [s.name for s in studies] == [f"learned-{sc}" for sc in LEARNED_SCENARIOS]
    paper = main_studies()
    for st, sc in zip(studies, LEARNED_SCENARIOS, strict=True):
        assert [label for label, _ in st.methods] == ["crs-aet+", "crs-aet-learned+"]
        assert (st.baseline, st.focus) == ("crs-aet+", "crs-aet-learned+")
        assert st.scenario.config_hash() == paper[sc].scenario.config_hash()
        base, learned = st.specs([3])
        assert base.key.method_hash != learned.key.method_hash
        assert base.key.seed == learned.key.seed == 3


def test_suite_learned_shares_the_suite_runs_of_crs_aet_plus() -> None:
    suite = suite_studies()
    learned = resolve_studies("suite-learned")
    assert [s.name for s in learned] == list(suite)
    for st in learned[:3]:
        assert [label for label, _ in st.methods] == ["crs-aet+", "crs-aet-learned+"]
        ref = suite[st.name]
        ours = {s.key for s in st.specs([0, 1])}
        theirs = {s.key for s in ref.specs([0, 1])}
        # the crs-aet+ runs are the suite's own (one store serves both), the learned ones new
        assert {k.method for k in ours & theirs} == {"crs-aet+"}
        assert {k.method for k in ours - theirs} == {"crs-aet-learned+"}


def test_a_mission_runs_with_the_learned_preset(tmp_path: Path) -> None:
    out = tmp_path / "run"
    r = crsaet(
        "run", "scenario1", "--method", "crs-aet-learned+", "--max-steps", "4", "--no-plot",
        "--out", str(out),
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    res = json.loads((out / "result.json").read_text())
    assert res["steps"] == 4
    text = (out / "scenario.toml").read_text() + json.dumps(res)
    assert "crs-aet-learned+" in text


def test_map_evolution_frames_are_the_missions_maps(tmp_path: Path) -> None:
    """Fig. 14's panels are the maps `crsaet run --record-maps 1` stores for the same run."""
    sc = resolve("prediction")
    label, method = columns()[1]
    ev = map_evolution(sc, 0, (3, 10_000), [(label, method)])
    first, last = ev.frames[label]
    assert (first.step, first.requested) == (3, 3)
    assert (last.step, last.requested) == (ev.steps[label], 10_000)
    out = tmp_path / "run"
    r = crsaet(
        "run", "prediction", "--method", "crs-aet+", "--record-maps", "1", "--no-plot",
        "--out", str(out),
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    traj = load_trajectory(out / "trajectory.npz")
    steps = list(traj["map_steps"])
    assert steps[-1] == ev.steps[label]
    for frame in (first, last):
        i = steps.index(frame.step)
        np.testing.assert_array_equal(frame.prob, decode_maps(traj["maps"][i]))
        on = traj["uav_active"][frame.step]
        np.testing.assert_array_equal(frame.uavs, traj["uav_poses"][frame.step][on, :2])


def test_map_evolution_command_on_sdd_files(tmp_path: Path, sdd_root: Path) -> None:
    png = tmp_path / "fig14.png"
    r = crsaet("map-evolution", "--sdd-root", str(sdd_root), "--steps", "2,5", "--out", str(png))
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "grid-only" in r.stdout and "graph-enhanced" in r.stdout
    sc = sdd_scenario(resolve("prediction"), str(sdd_root), 0)
    assert sc.target_model.evade and sc.target_model.replay is not None
    bad = crsaet("map-evolution", "--sdd-root", str(sdd_root), "--steps", "0", "--out", str(png))
    assert bad.returncode == 2 and "--steps" in bad.stderr and "Traceback" not in bad.stderr


@pytest.mark.parametrize("args", [["--evade"], ["--targets", "sdd", "--evade"]])
def test_eval_prediction_evade_option(tmp_path: Path, sdd_root: Path, args: list[str]) -> None:
    out = tmp_path / "out"
    r = crsaet(
        "eval-prediction", "--seeds", "1", "--sdd-root", str(sdd_root), *args, "--out", str(out)
    )
    if "sdd" not in args:
        assert r.returncode == 2 and "--targets sdd" in r.stderr
        return
    assert r.returncode == 0, r.stderr
    md = (out / "prediction_study_sdd_evade.md").read_text()
    assert "evading" in md and "graph + node features (learned)" in md
