"""Monte Carlo runner and results store: resume, failures, foreign files, Dask equality."""

from __future__ import annotations

import math
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from crsaet.errors import StoreError
from crsaet.experiments import runner
from crsaet.experiments.runner import ExecutorKind, RunSpec, expand, run_specs
from crsaet.experiments.store import ResultStore, RunKey, pack_arrays
from crsaet.scenarios import resolve
from crsaet.sim.methods import get_method


def small_specs(n_seeds: int = 3) -> list[RunSpec]:
    sc = resolve("prediction").model_copy(update={"max_steps": 12})
    methods = [("sweep", get_method("sweep")), ("greedy", get_method("greedy"))]
    return expand("t", sc, methods, range(n_seeds))


def timing_free(store: ResultStore) -> dict[tuple[str, int], dict[str, object]]:
    out = {}
    for r in store.rows("t"):
        res = dict(r["result"])
        res.pop("step_time_ms")
        out[(r["method"], r["seed"])] = res
    return out


class Interrupt(Exception):
    pass


def test_interrupted_study_resumes_without_rerunning(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    specs = small_specs()
    db = tmp_path / "r.sqlite"
    calls: list[int] = []
    real = runner.execute

    def counting(payload: dict[str, object]) -> dict[str, object]:
        calls.append(int(payload["seed"]))  # type: ignore[call-overload]
        return real(payload)

    monkeypatch.setattr(runner, "execute", counting)

    def stop_after_two(p: runner.Progress) -> None:
        if p.done == 2:
            raise Interrupt

    with ResultStore(db) as store, pytest.raises(Interrupt):
        run_specs(specs, store, on_progress=stop_after_two)
    with ResultStore(db) as store:
        assert store.count() == 2
        first = timing_free(store)
        stamps = dict(
            sqlite3.connect(db).execute("SELECT method || seed, finished FROM runs").fetchall()
        )
    calls.clear()
    with ResultStore(db) as store:
        prog = run_specs(specs, store)
        assert prog.skipped == 2 and prog.done == len(specs) - 2
        assert store.count() == len(specs)
        again = timing_free(store)
    assert len(calls) == len(specs) - 2
    for k, v in first.items():
        assert again[k] == v
    later = dict(sqlite3.connect(db).execute("SELECT method || seed, finished FROM runs"))
    for k, t in stamps.items():
        assert later[k] == t  # finished runs were not written again


def test_failed_run_is_recorded_and_study_goes_on(tmp_path: Path) -> None:
    specs = small_specs(2)
    bad = RunSpec(
        "t", specs[0].scenario, "broken", get_method("sweep", {"planner": {"horizon": 3}}), 99
    )
    # an impossible payload: the method dict is corrupted inside the worker
    broken_payload = bad.payload()
    broken_payload["method"]["planner"]["kind"] = "warp-drive"
    out = runner.execute(broken_payload)
    assert out["status"] == "failed" and "warp-drive" in out["traceback"]
    with ResultStore(tmp_path / "r.sqlite") as store:
        store.put_failed(bad.key, out["traceback"])
        run_specs(specs, store)
        assert store.count("failed") == 1 and store.count("ok") == len(specs)
        assert not store.is_done(bad.key)


def test_foreign_and_corrupt_databases_are_refused(tmp_path: Path) -> None:
    foreign = tmp_path / "foreign.sqlite"
    con = sqlite3.connect(foreign)
    con.execute("CREATE TABLE customers (id INTEGER)")
    con.commit()
    con.close()
    with pytest.raises(StoreError, match="belongs to something else"):
        ResultStore(foreign)
    corrupt = tmp_path / "corrupt.sqlite"
    corrupt.write_bytes(b"this is not a database at all" * 100)
    with pytest.raises(StoreError, match="not a crs-aet results database"):
        ResultStore(corrupt)


def test_process_pool_equals_serial(tmp_path: Path) -> None:
    specs = small_specs(2)
    with ResultStore(tmp_path / "a.sqlite") as a, ResultStore(tmp_path / "b.sqlite") as b:
        run_specs(specs, a, jobs=1)
        run_specs(specs, b, jobs=2)
        assert timing_free(a) == timing_free(b)


def test_dask_local_cluster_equals_local_executor(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    specs = small_specs(2)
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            host="127.0.0.1",
            dashboard_address=None,
            processes=True,
        ) as cluster,
        ResultStore(tmp_path / "d.sqlite") as d,
    ):
        run_specs(specs, d, executor=ExecutorKind.DASK, address=cluster.scheduler_address)
        dask_results = timing_free(d)
    with ResultStore(tmp_path / "l.sqlite") as loc:
        run_specs(specs, loc)
        assert timing_free(loc) == dask_results


def test_report_uses_only_the_current_configuration(tmp_path: Path) -> None:
    from crsaet.experiments.paper import Study
    from crsaet.experiments.report import summarise

    specs = small_specs(2)
    sc = specs[0].scenario
    study = Study("t", sc, (("sweep", get_method("sweep")),), baseline="sweep", focus="sweep")
    with ResultStore(tmp_path / "r.sqlite") as store:
        run_specs(study.specs([0, 1]), store)
        # an older definition of the same label: another method configuration
        old = RunSpec(
            "t", sc, "sweep", get_method("sweep", {"planner": {"sweep": {"overlap": 0.3}}}), 2
        )
        store.put_ok(old.key, {"bogus": True})
        (row,) = summarise(study, store)
        assert row.runs == 2
        assert math.isnan(row.ci95_low) is False


def test_method_identity_ignores_defaults_but_not_changes() -> None:
    base = RunSpec("t", resolve("scenario1"), "crs-aet", get_method("crs-aet"), 0).key
    same = RunSpec(
        "t",
        resolve("scenario1"),
        "crs-aet",
        get_method("crs-aet", {"planner": {"safety": {"separation_guard": True}}}),
        0,
    ).key
    other = RunSpec(
        "t",
        resolve("scenario1"),
        "crs-aet",
        get_method("crs-aet", {"planner": {"weights": {"w_assign": 10.0}}}),
        0,
    ).key
    assert base.method_hash == same.method_hash != other.method_hash


def test_job_count_is_refused_when_the_missions_do_not_fit_together(tmp_path: Path) -> None:
    specs = small_specs(2)
    sc = specs[0].scenario
    each = runner.mission_bytes(sc)
    assert each == runner.PROCESS_BYTES + sc.n_uavs * sc.grid.n_cells * 8 * 8
    runner.check_jobs(specs, 3, available=3 * each)  # fits exactly
    with pytest.raises(runner.CrsAetError, match=r"--jobs 3: .* use --jobs 2 or fewer"):
        runner.check_jobs(specs, 3, available=3 * each - 1)
    with pytest.raises(runner.CrsAetError, match=r"--jobs 2: .*use --jobs 1$"):
        runner.check_jobs(specs, 2, available=each + 1)
    with pytest.raises(runner.CrsAetError, match=r"one mission of .* use fewer UAVs or cells"):
        runner.check_jobs(specs, 1, available=each - 1)
    runner.check_jobs(specs[:1], 8, available=each)  # one run needs one worker
    runner.check_jobs([], 8, available=0)
    # A larger fleet is the binding mission.
    big = sc.model_copy(update={"uavs": sc.uavs * 2, "name": "twice"})
    mixed = [*specs, RunSpec("t", big, "sweep", specs[0].method, 0)]
    with pytest.raises(runner.CrsAetError, match="twice"):
        runner.check_jobs(mixed, 1, available=each)
    # run_specs refuses before running anything.
    with ResultStore(tmp_path / "r.sqlite") as store:
        monkey = pytest.MonkeyPatch()
        monkey.setattr(runner, "available_memory", lambda: each)
        with pytest.raises(runner.CrsAetError):
            run_specs(specs, store, jobs=2)
        monkey.undo()
        assert list(store.rows("t")) == []


class _StopsOnTrajectory:
    """A connection whose trajectory insert is stopped by Ctrl-C (after the run's row)."""

    def __init__(self, conn: sqlite3.Connection) -> None:
        self.conn = conn

    def __enter__(self) -> sqlite3.Connection:
        return self.conn.__enter__()

    def __exit__(self, *exc: object) -> bool | None:
        return self.conn.__exit__(*exc)  # type: ignore[arg-type]

    def execute(self, sql: str, params: Any = ()) -> sqlite3.Cursor:
        if "trajectories" in sql:
            raise KeyboardInterrupt
        return self.conn.execute(sql, params)


def test_a_run_is_stored_with_its_trajectory_or_not_at_all(tmp_path: Path) -> None:
    """A stop between the run's row and its arrays stores neither: the run is done again on
    resume, with its panels (a run stored alone would be skipped and drawn without them)."""
    key = RunKey("s", "scenario1", "h", "sweep", "m", 0, "0")
    with ResultStore(tmp_path / "r.sqlite") as store:
        real = store._conn
        store._conn = _StopsOnTrajectory(real)  # type: ignore[assignment]
        with pytest.raises(KeyboardInterrupt):
            store.put_ok(key, {"steps": 1}, pack_arrays({"a": np.arange(3)}))
        store._conn = real
        assert not store.is_done(key) and store.trajectory(key) is None
        store.put_ok(key, {"steps": 1}, pack_arrays({"a": np.arange(3)}))
        assert store.is_done(key)
        got = store.trajectory(key)
        assert got is not None and np.array_equal(got["a"], np.arange(3))
