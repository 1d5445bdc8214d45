"""`crsaet report` figures include the focus method's seed-0 mission as a GIF."""

from __future__ import annotations

import sqlite3
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
from PIL import Image

from crsaet.experiments.paper import Study
from crsaet.experiments.report import write_report
from crsaet.experiments.runner import run_specs
from crsaet.experiments.store import ResultStore
from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method


def crsaet(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "crsaet.cli", *args], capture_output=True, text=True, timeout=600
    )


def test_report_writes_one_animation_per_study(tmp_path: Path) -> None:
    sc = resolve("scenario1").model_copy(update={"max_steps": 9})
    methods = (("sweep", get_method("sweep")), ("greedy", get_method("greedy")))
    study = Study(name="tiny", scenario=sc, methods=methods, baseline="sweep", focus="greedy")
    with ResultStore(tmp_path / "r.sqlite") as store:
        run_specs(study.specs([0]), store, jobs=1)
        path = write_report([study], store, tmp_path / "report", figures=True)
    gif = tmp_path / "report" / "tiny_mission.gif"
    assert gif.is_file()
    assert "![tiny_mission](tiny_mission.gif)" in path.read_text()
    steps = Mission(sc, get_method("greedy"), 0).run().steps
    with Image.open(gif) as im:
        assert im.n_frames == steps  # every step, the last included


def test_report_draws_the_stored_arrays_of_seed_0(tmp_path: Path) -> None:
    """The report is a function of the database: what it draws is what seed 0 recorded,
    the same arrays a re-run with the recorder gives (the report's way before)."""
    from crsaet.experiments.report import drawn_runs
    from crsaet.experiments.runner import RunSpec

    sc = resolve("scenario1").model_copy(update={"max_steps": 9})
    methods = (("sweep", get_method("sweep")), ("greedy", get_method("greedy")))
    study = Study(name="tiny", scenario=sc, methods=methods, baseline="sweep", focus="greedy")
    with ResultStore(tmp_path / "r.sqlite") as store:
        run_specs(study.specs([0, 1]), store, jobs=1)
        drawn = drawn_runs(study, store)
        assert drawn is not None
        for label, method in methods:
            mission = Mission(sc, method, 0, record=True)
            assert mission.recorder is not None
            mission.recorder.map_every = 1 if label == study.focus else 0
            res = mission.run().deterministic_dict()
            result, traj = drawn[label]
            want = mission.recorder.arrays()
            assert sorted(traj) == sorted(want)
            for k in want:
                assert traj[k].dtype == want[k].dtype and np.array_equal(traj[k], want[k]), k
            assert ("maps" in traj) == (label == study.focus)
            result.pop("step_time_ms")
            assert result == res  # recording changes no result
            seed1 = RunSpec(study.name, sc, label, method, 1).key
            assert store.get(seed1) is not None and store.trajectory(seed1) is None


def test_report_of_a_database_without_trajectories_says_how_to_get_them(
    tmp_path: Path,
) -> None:
    db = tmp_path / "r.sqlite"
    r = crsaet("experiment", "separation-scenario1-sweep", "--runs", "1", "--jobs", "1",
               "--db", str(db), "--out", str(tmp_path / "new"))  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "new" / "separation-scenario1-sweep_trajectories.png").is_file()
    assert (tmp_path / "new" / "separation-scenario1-sweep_mission.gif").is_file()
    with sqlite3.connect(db) as conn:  # what a database of before the table looks like
        conn.execute("DROP TABLE trajectories")
    r = crsaet("report", "--db", str(db), "--out", str(tmp_path / "old"))
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "old" / "report.md").read_text()
    notes = [line for line in text.splitlines() if line.startswith("Trajectory panels")]
    assert len(notes) == 1 and "run `crsaet experiment separation-scenario1-sweep`" in notes[0]
    assert (tmp_path / "old" / "separation-scenario1-sweep_curves.png").is_file()
    assert not list((tmp_path / "old").glob("*_trajectories.png"))
    assert not list((tmp_path / "old").glob("*.gif"))
    assert r.stderr.count("warning") == 0


def test_a_stopped_report_keeps_every_earlier_file_whole(
    tmp_path: Path, stop_each_write: Callable[[Callable[[], object], Path], None]
) -> None:
    """A stop while any file of a report is written (the text, a table, a figure, the
    animation) leaves every earlier file as it was, and no partial file beside it."""
    sc = resolve("scenario1").model_copy(update={"max_steps": 5})
    methods = (("sweep", get_method("sweep")), ("greedy", get_method("greedy")))
    study = Study(name="tiny", scenario=sc, methods=methods, baseline="sweep", focus="greedy")
    out = tmp_path / "report"
    with ResultStore(tmp_path / "r.sqlite") as store:
        run_specs(study.specs([0]), store, jobs=1)
        write_report([study], store, out, figures=True)
        names = {p.name for p in out.iterdir()}
        assert {"report.md", "tiny.csv", "tiny_curves.png", "tiny_trajectories.png"} <= names
        assert any(n.endswith(".gif") for n in names)
        stop_each_write(lambda: write_report([study], store, out, figures=True), out)
