"""Run folders read back: tracks, detections, the scenario as run or the built-in fallback."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from crsaet.errors import ExportError
from crsaet.sim.rundir import load_run


def test_tracks_and_detections(mission_run: Path) -> None:
    run = load_run(mission_run)
    res = json.loads((mission_run / "result.json").read_text())
    assert run.steps == res["steps"]
    paths = run.traj["uav_paths"]
    for i in range(run.n_uavs):
        tr = run.uav_track(i)
        # every sample once: the start, then s samples per step flown
        assert len(tr.xy) == 1 + run.steps * (paths.shape[2] - 1)
        np.testing.assert_allclose(tr.xy[-1], run.traj["uav_poses"][-1, i, :2])
        assert tr.t[0] == 0.0 and tr.t[-1] == pytest.approx(run.steps * 5.0)
        step = np.linalg.norm(np.diff(tr.xy, axis=0), axis=1)
        assert step.max() < run.scenario.step_distance / (paths.shape[2] - 1) + 1e-6
    dets = run.detections()
    assert [d.step for d in sorted(dets, key=lambda d: d.target)] == [
        s for s in res["detection_steps"] if s is not None
    ]


def test_failed_uav_track_ends_at_its_failure(tmp_path: Path) -> None:
    from crsaet.scenarios import resolve
    from crsaet.sim.engine import Mission
    from crsaet.sim.methods import get_method
    from crsaet.sim.rundir import RunData

    sc = resolve("scenario2")  # UAV 4 fails at step 30
    mission = Mission(sc, get_method("sweep"), 0, max_steps=34)
    res = mission.run()
    assert mission.recorder is not None
    run = RunData(tmp_path, sc, mission.recorder.arrays(), res.to_dict())
    tr = run.uav_track(3)
    assert tr.t[-1] == pytest.approx(30 * sc.step_seconds)
    assert run.uav_track(0).t[-1] == pytest.approx(34 * sc.step_seconds)


def test_builtin_fallback_without_scenario_toml(mission_run: Path, tmp_path: Path) -> None:
    old = tmp_path / "old"
    shutil.copytree(mission_run, old)
    (old / "scenario.toml").unlink()
    assert load_run(old).scenario.name == "scenario1"
    res = json.loads((old / "result.json").read_text())
    res["config_hash"] = "0123456789abcdef"
    (old / "result.json").write_text(json.dumps(res))
    with pytest.raises(ExportError, match="has changed"):
        load_run(old)
    res["scenario"] = "my-own"
    (old / "result.json").write_text(json.dumps(res))
    with pytest.raises(ExportError, match="not a built-in"):
        load_run(old)
    (old / "result.json").unlink()
    with pytest.raises(ExportError, match=r"no scenario\.toml"):
        load_run(old)


def test_unreadable_folders(tmp_path: Path) -> None:
    with pytest.raises(ExportError, match="no such run folder"):
        load_run(tmp_path / "missing")
    with pytest.raises(ExportError, match=r"trajectory\.npz"):
        load_run(tmp_path)
    (tmp_path / "trajectory.npz").write_bytes(b"not a zip")
    with pytest.raises(ExportError, match="not a readable"):
        load_run(tmp_path)
    np.savez(tmp_path / "trajectory.npz", other=np.zeros(3))
    with pytest.raises(ExportError, match="uav_poses"):
        load_run(tmp_path)


def test_run_record_maps_cli_stores_every_step(mission_run: Path) -> None:
    run = load_run(mission_run)  # written by `crsaet run --record-maps 1`
    assert run.traj["map_steps"].tolist() == list(range(1, run.steps + 1))
    assert run.traj["maps"].shape == (run.steps, run.n_uavs, run.scenario.grid.n_cells)
    assert run.traj["maps"].dtype == np.uint8
    # a map after the reports and the first sweeps holds both confirmations and clear ground
    last = run.traj["maps"][-1]
    assert last.max() >= round(255 * 0.9) and last.min() < round(255 * 0.1)
