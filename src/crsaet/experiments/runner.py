"""Monte Carlo runner: one simulation per task, local processes or a Dask cluster.

Seeds are ``0 .. runs-1`` (or any list); each run derives its streams from its own seed with
``SeedSequence.spawn`` (see :func:`crsaet.sim.streams.rng_streams`), so a run gives the same
numbers serially, in a process pool or on a Dask worker. Results are committed to the
:class:`~crsaet.experiments.store.ResultStore` one by one as they finish.
"""

from __future__ import annotations

import hashlib
import json
import os
import traceback
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import crsaet
from crsaet.config import MEMORY_LIMIT_ENV, MethodConfig, Scenario, identity, memory_limit
from crsaet.errors import CrsAetError, unwrapped_interrupts
from crsaet.experiments.store import ResultStore, RunKey, pack_arrays
from crsaet.parallel import set_threads, start_worker, stop_now, threads_per_job, usable_cores


class ExecutorKind(StrEnum):
    LOCAL = "local"
    DASK = "dask"


@dataclass(frozen=True)
class RunSpec:
    """One run of a study: a scenario, a labelled method and a seed."""

    study: str
    scenario: Scenario
    label: str
    method: MethodConfig
    seed: int
    task: str = "mission"
    """What a worker runs: ``"mission"`` (:class:`~crsaet.sim.engine.Mission`) or
    ``"chase"`` (one run of the prediction study, :mod:`crsaet.experiments.prediction_scoring`)."""
    options: dict[str, Any] | None = None
    """Task options (the chase settings); they must be part of ``study`` to identify a run."""
    record: bool = False
    """Store the mission's recorded arrays with its result (what a report draws from); it
    does not change the result, so it is not part of the run's identity."""
    map_every: int = 0
    """With ``record``: also every UAV's map every N steps (for the report's animation)."""

    @property
    def key(self) -> RunKey:
        # Only the values that differ from the defaults are hashed, so a new option added
        # with a default leaves the identity of every stored run unchanged.
        blob = json.dumps(method_identity(self.method), sort_keys=True).encode()
        return RunKey(
            study=self.study,
            scenario=self.scenario.name,
            scenario_hash=self.scenario.config_hash(),
            method=self.label,
            method_hash=hashlib.sha256(blob).hexdigest()[:16],
            seed=self.seed,
            version=crsaet.__version__,
        )

    def payload(self) -> dict[str, Any]:
        """A plain, picklable description of the run for a worker."""
        return {
            "scenario": self.scenario.model_dump(mode="json"),
            "method": self.method.model_dump(mode="json"),
            "label": self.label,
            "seed": self.seed,
            "task": self.task,
            "options": self.options or {},
            "record": self.record,
            "map_every": self.map_every,
        }


def method_identity(method: MethodConfig) -> dict[str, Any]:
    """The method's non-default values: what identifies it in the results store.

    They are taken in the flat key layout of before the planner and allocation groups
    (:func:`crsaet.config.identity`), so stores written before the nesting stay current.
    """
    return identity(method)


def execute(payload: dict[str, Any]) -> dict[str, Any]:
    """Run one task (a mission or a prediction-study chase) in a worker; never raises.

    A failure is returned with its traceback; a stop (Ctrl-C, SIGTERM) is raised as
    ``KeyboardInterrupt``, also when compiled code wrapped it in another error.
    """
    try:
        with unwrapped_interrupts():  # a stop that compiled code wrapped is not a failure
            return _execute(payload)
    except Exception:
        return {"status": "failed", "traceback": traceback.format_exc()}


def _execute(payload: dict[str, Any]) -> dict[str, Any]:
    """The task of :func:`execute` (raises what it raises)."""
    if payload.get("task", "mission") == "chase":
        from crsaet.experiments.prediction_scoring import execute_chase

        return {"status": "ok", "result": execute_chase(payload)}
    from crsaet.sim.engine import Mission

    scenario = Scenario.model_validate(payload["scenario"])
    method = MethodConfig.model_validate(payload["method"])
    record = bool(payload.get("record", False))
    mission = Mission(scenario, method, int(payload["seed"]), record=record)
    if mission.recorder is not None:
        mission.recorder.map_every = int(payload.get("map_every", 0))
    res = mission.run()
    out = res.to_dict()
    out["method"] = payload["label"]
    done: dict[str, Any] = {"status": "ok", "result": out}
    if mission.recorder is not None:
        done["trajectory"] = pack_arrays(mission.recorder.arrays())
    return done


def execute_on_dask(payload: dict[str, Any]) -> dict[str, Any]:
    """:func:`execute` in a Dask worker, whose threads already run missions side by side:
    one thread per mission unless the worker's environment sets ``$CRSAET_THREADS``."""
    set_threads(threads_per_job(usable_cores()))
    return execute(payload)


@dataclass
class Progress:
    """Counts reported to a progress callback after each finished run."""

    total: int
    done: int = 0
    failed: int = 0
    skipped: int = 0
    last: RunSpec | None = field(default=None, repr=False)


def run_specs(
    specs: Sequence[RunSpec],
    store: ResultStore,
    *,
    jobs: int = 1,
    executor: ExecutorKind = ExecutorKind.LOCAL,
    address: str | None = None,
    on_progress: Callable[[Progress], None] | None = None,
) -> Progress:
    """Run every spec not already finished in ``store``; commit each result as it lands.

    Args:
        specs: the runs of the study.
        store: results database.
        jobs: local worker processes (1 = run in this process).
        executor: local processes or a Dask cluster.
        address: the Dask scheduler address (``tcp://host:8786``); None starts nothing and
            is an error for the Dask executor.
        on_progress: called after each finished run.

    Raises:
        CrsAetError: (local executor) ``jobs`` missions at once would not fit the
            machine's available memory (:func:`check_jobs`); nothing is run.
    """
    todo = [s for s in specs if not store.is_done(s.key)]
    if executor is ExecutorKind.LOCAL:
        check_jobs(todo, jobs)
    prog = Progress(total=len(specs), skipped=len(specs) - len(todo))
    if on_progress:
        on_progress(prog)

    def record(spec: RunSpec, out: dict[str, Any]) -> None:
        if out["status"] == "ok":
            store.put_ok(spec.key, out["result"], out.get("trajectory"))
        else:
            store.put_failed(spec.key, out["traceback"])
            prog.failed += 1
        prog.done += 1
        prog.last = spec
        if on_progress:
            on_progress(prog)

    if not todo:
        return prog
    if executor is ExecutorKind.DASK:
        _run_dask(todo, address, record)
    elif jobs <= 1:
        for spec in todo:
            record(spec, execute(spec.payload()))
    else:
        _run_pool(todo, jobs, record)
    return prog


PROCESS_BYTES = 160 * 1024**2
"""Resident memory of a worker before its mission's maps [bytes]: the interpreter, numpy,
scipy and crs-aet (``crsaet bench scale`` measures 110-160 MiB for the smallest missions)."""
MISSION_MAPS_PER_UAV = 8
"""float64 maps of the grid's size one mission holds per UAV at its peak: the four belief
maps of the validation estimate plus the prediction's and the reports' temporaries
(``crsaet bench scale`` measured 2882 MiB at 50 UAVs over 10^6 cells, i.e. 7.2 maps per
UAV after the process; docs/performance.md)."""


def mission_bytes(scenario: Scenario) -> int:
    """Estimated peak memory of one mission of ``scenario`` in its own process [bytes]."""
    cells = scenario.grid.n_cells
    return PROCESS_BYTES + scenario.n_uavs * cells * 8 * MISSION_MAPS_PER_UAV


def available_memory() -> int:
    """Memory this machine can give new processes now [bytes]: ``MemAvailable`` of
    /proc/meminfo, else the free physical pages; at most ``$CRSAET_MEMORY_LIMIT`` when
    that is set (``--memory-limit``)."""
    avail = 0
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    if not avail:
        avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    if os.environ.get(MEMORY_LIMIT_ENV):
        avail = min(avail, memory_limit())
    return avail


def _size(n: float) -> str:
    return f"{n / 1024**3:.3g} GiB" if n >= 1024**3 else f"{n / 1024**2:.0f} MiB"


def check_jobs(specs: Sequence[RunSpec], jobs: int, available: int | None = None) -> None:
    """Refuse a job count whose missions would not fit in memory together.

    ``jobs`` workers may each hold the largest mission of ``specs`` at once (one worker
    runs in this process when ``jobs`` is 1).

    Args:
        specs: the runs still to do.
        jobs: local worker processes.
        available: bytes to fit in (default :func:`available_memory`).

    Raises:
        CrsAetError: one line naming the scenario, the estimate, what is available and the
            job count that fits.
    """
    if not specs:
        return
    big = max(specs, key=lambda s: mission_bytes(s.scenario))
    each = mission_bytes(big.scenario)
    free = available_memory() if available is None else available
    limited = (
        available is None and bool(os.environ.get(MEMORY_LIMIT_ENV)) and memory_limit() <= free
    )
    room = f"{_size(free)} " + ("allowed (--memory-limit)" if limited else "available")
    workers = max(1, min(jobs, len(specs)))
    if workers * each <= free:
        return
    sc = big.scenario
    what = f"{sc.name} ({sc.n_uavs} UAVs x {sc.grid.n_cells} cells) needs about {_size(each)}"
    fits = free // each
    if fits < 1:
        raise CrsAetError(
            f"--jobs {jobs}: one mission of {what} (estimated), more than the {room}; "
            "use fewer UAVs or cells"
        )
    raise CrsAetError(
        f"--jobs {jobs}: {workers} missions at once would need about {_size(workers * each)}: "
        f"one mission of {what} (estimated), and {room}; "
        + ("use --jobs 1" if fits == 1 else f"use --jobs {fits} or fewer")
    )


def _run_pool(
    todo: Sequence[RunSpec], jobs: int, record: Callable[[RunSpec, dict[str, Any]], None]
) -> None:
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=jobs,
        mp_context=ctx,
        initializer=start_worker,
        initargs=(threads_per_job(jobs),),  # the workers share the cores
    )
    try:
        pending: dict[Future[dict[str, Any]], RunSpec] = {}
        queue = list(todo)
        # keep a bounded number of tasks in flight so an interrupt loses little work
        while queue or pending:
            while queue and len(pending) < 2 * jobs:
                spec = queue.pop(0)
                pending[pool.submit(execute, spec.payload())] = spec
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                record(pending.pop(fut), fut.result())
    except BaseException:
        # interrupted (or the store failed): stop the workers now instead of finishing
        # the runs in flight; every run already recorded stays committed
        stop_now(pool)
        raise
    pool.shutdown(wait=True)


def _run_dask(
    todo: Sequence[RunSpec], address: str | None, record: Callable[[RunSpec, dict[str, Any]], None]
) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise CrsAetError(
            "the dask executor needs dask.distributed: pip install 'crs-aet[dask]'"
        ) from None
    check_dask(address)
    with Client(address, timeout=DASK_CONNECT_TIMEOUT) as client:
        futures = {client.submit(execute_on_dask, s.payload(), pure=False): s for s in todo}
        for fut in as_completed(futures):
            record(futures[fut], fut.result())


DASK_CONNECT_TIMEOUT = "5s"
"""How long to wait for a Dask scheduler before giving up."""


def check_dask(address: str | None) -> None:
    """Refuse, before any run, a Dask executor without a reachable scheduler.

    Raises:
        CrsAetError: dask.distributed is missing, no address is given, or no scheduler
            answers at it within :data:`DASK_CONNECT_TIMEOUT`.
    """
    try:
        from distributed import Client
    except ImportError:
        raise CrsAetError(
            "--executor dask needs dask.distributed: pip install 'crs-aet[dask]'"
        ) from None
    if not address:
        raise CrsAetError("--executor dask needs --address tcp://HOST:PORT of a scheduler")
    try:
        with Client(address, timeout=DASK_CONNECT_TIMEOUT):
            pass
    except (OSError, TimeoutError, ValueError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CrsAetError(
            f"--address {address}: no Dask scheduler answered within "
            f"{DASK_CONNECT_TIMEOUT} ({reason}); start one (`dask scheduler`) or check "
            "the address"
        ) from None


def seeds_for(runs: int, first: int = 0) -> list[int]:
    """The evaluated seeds ``first .. first + runs - 1`` (tune on 1000 and up)."""
    return list(range(first, first + runs))


def expand(
    study: str,
    scenario: Scenario,
    methods: Iterable[tuple[str, MethodConfig]],
    seeds: Iterable[int],
) -> list[RunSpec]:
    """Every (method, seed) of one scenario, seeds outermost so partial studies stay balanced."""
    ms = list(methods)
    return [RunSpec(study, scenario, label, m, s) for s in seeds for label, m in ms]
