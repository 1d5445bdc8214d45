"""Strict JSON, output folders checked up front, n/a in reports, the trajectory legend."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

import pytest

from crsaet.errors import CrsAetError
from crsaet.experiments.paper import resolve_studies
from crsaet.experiments.report import Row, markdown_table
from crsaet.experiments.store import ResultStore, RunKey
from crsaet.outputs import dumps, prepare_out_dir, strict_json, write_json
from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method


def no_constants(name: str) -> NoReturn:
    raise AssertionError(f"not strict JSON: {name}")


def strict_load(text: str) -> Any:
    return json.loads(text, parse_constant=no_constants)


def test_non_finite_numbers_become_null_with_a_note() -> None:
    data = {"a": math.nan, "b": [1.0, math.inf], "c": {"d": -math.inf, "e": 2}, "f": "x"}
    out = strict_load(dumps(data))
    assert out["a"] is None and out["a_note"] == "not a finite number (nan)"
    assert out["b"] == [1.0, None]
    assert out["c"] == {"d": None, "d_note": "not a finite number (-inf)", "e": 2}
    assert out["f"] == "x"
    assert strict_json({"g": 1.5}) == {"g": 1.5}
    with pytest.raises(ValueError):
        json.dumps({"a": math.nan}, allow_nan=False)  # what dumps protects against


def test_result_json_and_stored_results_are_strict(tmp_path: Path) -> None:
    res = Mission(resolve("prediction"), get_method("sweep"), 0, max_steps=3).run().to_dict()
    res["min_separation_m"] = math.inf  # a metric that is not finite
    write_json(tmp_path / "result.json", res)
    back = strict_load((tmp_path / "result.json").read_text())
    assert back["min_separation_m"] is None and "inf" in back["min_separation_m_note"]
    with ResultStore(tmp_path / "r.sqlite") as store:
        store.put_ok(RunKey("s", "prediction", "h", "sweep", "m", 0, "0"), res)
        row = next(store.rows("s"))
    assert row["result"]["min_separation_m"] is None


@pytest.mark.parametrize("kind", ["file", "under-file"])
def test_an_unusable_out_folder_is_refused(tmp_path: Path, kind: str) -> None:
    f = tmp_path / "f"
    f.write_text("x")
    target = f if kind == "file" else f / "sub" / "deeper"
    with pytest.raises(CrsAetError, match=r"--out .*is a file"):
        prepare_out_dir(target)
    assert f.read_text() == "x"
    ok = prepare_out_dir(tmp_path / "new" / "dir")
    assert ok.is_dir() and not list(ok.iterdir())


def row(runs: int, lo: float, hi: float, method: str) -> Row:
    return Row(
        study="connectivity",
        method=method,
        runs=runs,
        success=1.0,
        mean_steps=40.0,
        median_steps=40.0,
        censored_mean=40.0,
        censored_std=math.nan if runs < 2 else 30.0,
        ci95_low=lo,
        ci95_high=hi,
        change_pct=None,
        diff_vs_baseline=None if method == "connectivity=4" else -2.0,
        diff_ci95_low=None if method == "connectivity=4" else lo,
        diff_ci95_high=None if method == "connectivity=4" else hi,
        coverage_pct=50.0,
        coverage_at_failure_pct=None,
        ms_per_step=5.0,
        conflicts=0.0,
        min_separation_m=None,
        separation_violations=0,
        runs_below_half=0,
        separation_unsafe_steps=0,
        nfz_entries=0,
    )


def test_report_writes_n_a_for_undefined_intervals() -> None:
    study = resolve_studies("connectivity")[0]
    few = markdown_table(
        study,
        [row(1, math.nan, math.nan, "connectivity=4"), row(2, -250.0, 330.0, "connectivity=8")],
    )
    assert "nan" not in few and "-250" not in few
    assert few.count("[n/a]") == 3 and "at least 3 runs" in few
    many = markdown_table(study, [row(5, 30.0, 50.0, "connectivity=4")])
    assert "[30.0, 50.0]" in many and "n/a" not in many


def test_trajectory_picture_has_a_legend_for_targets_starts_and_zones() -> None:
    from crsaet.viz.trajectories import plot_trajectories

    sc = resolve("scenario2")
    mission = Mission(sc, get_method("sweep"), 0, max_steps=40)
    mission.run()
    assert mission.recorder is not None
    fig = plot_trajectories(sc, mission.recorder.arrays())
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    for want in ("UAV start", "target start", "target path", "no-fly zone", "UAV lost"):
        assert want in labels
    assert labels.count("target start") == 1  # one entry, not one per target
    # the target labels are drawn above every marker
    names = [t for t in fig.axes[0].texts if t.get_text().startswith("T")]
    assert len(names) == sc.n_targets
    assert all(t.get_zorder() > 7 for t in names)
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_a_store_that_fails_mid_study_is_a_clear_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import sqlite3

    from crsaet.errors import StoreError

    store = ResultStore(tmp_path / "r.sqlite")
    key = RunKey("s", "prediction", "h", "sweep", "m", 4, "0")
    store.put_ok(key, {"steps": 1})

    def full(*args: object) -> None:
        raise sqlite3.OperationalError("database or disk is full")

    monkeypatch.setattr(store, "_insert", full)
    with pytest.raises(StoreError, match=r"could not store the run sweep seed 4.*disk is full"):
        store.put_ok(key, {"steps": 2})
    monkeypatch.undo()
    assert store.count() == 1
    store.close()


def test_replaced_writes_a_file_whole_or_leaves_the_old_one(tmp_path: Path) -> None:
    from crsaet.outputs import replaced

    target = tmp_path / "mission.kml"
    target.write_text("the earlier export")
    with pytest.raises(KeyboardInterrupt), replaced(target) as part:
        assert part.parent == tmp_path and part.suffix == ".kml" and part != target
        part.write_text("half a docu")
        raise KeyboardInterrupt
    assert target.read_text() == "the earlier export"  # untouched by the stopped write
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mission.kml"]  # no partial file
    with replaced(target) as part:
        part.write_text("the new export")
    assert target.read_text() == "the new export"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mission.kml"]


def test_a_figure_stopped_while_it_is_written_leaves_the_earlier_picture(
    tmp_path: Path, stop_each_write: Callable[[Callable[[], object], Path], None]
) -> None:
    """The trajectory picture of ``crsaet run``, the map-evolution figure and Fig. 5 are
    written whole or not at all, as every other file crs-aet writes; a path without a
    suffix gets a PNG at that very path."""
    import matplotlib.pyplot as plt
    import numpy as np

    from crsaet.viz.map_evolution import MapFrame, figure_map_evolution
    from crsaet.viz.prediction_figures import figure_dg_effect
    from crsaet.viz.trajectories import plot_trajectories

    sc = resolve("scenario1")
    mission = Mission(sc, get_method("sweep"), 0, max_steps=5)
    mission.run()
    assert mission.recorder is not None
    traj = mission.recorder.arrays()
    prob = np.tile(np.linspace(0.0, 1.0, sc.grid.n_cells), (sc.n_uavs, 1))
    frame = MapFrame(5, 5, prob, traj["uav_poses"][5][:, :2], np.zeros((0, 2)))

    def write() -> None:
        plt.close(plot_trajectories(sc, traj, tmp_path / "trajectories.png"))
        figure_map_evolution([("sweep", [frame])], sc.grid, tmp_path / "fig14.png")
        figure_dg_effect(tmp_path / "fig05")

    write()
    assert (tmp_path / "fig05").read_bytes().startswith(b"\x89PNG")
    stop_each_write(write, tmp_path)
