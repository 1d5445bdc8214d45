"""Parallel work: process pools that stop at once when interrupted, and threads in a mission.

**Process pools.** Workers ignore Ctrl-C (the terminal sends it to the whole process group)
and leave SIGTERM at its default, so only the parent reacts: it cancels what has not started
and terminates the workers, instead of waiting for every submitted task or printing one
traceback per worker.

**Threads in a mission.** The prediction's kernels (the stencil, the directional correction,
the neighbour mean, the DG fields) compute each map of a batch from that map alone, and
release the GIL; on a large batch they split the maps into contiguous runs
(:func:`spans`) and run them on threads (:func:`run`). Each map then sees the same
operations in the same order as in one call, so the values are the same bit for bit with any
number of threads. The budget (:func:`threads`) is ``$CRSAET_THREADS`` (``crsaet
--threads``) when set, else the cores this process may run on; a study's worker processes
share the cores (:func:`threads_per_job`), and a Dask task takes one unless its worker's
environment sets ``$CRSAET_THREADS``. Batches under :data:`MIN_CELLS` cells stay in the
calling thread: handing work to a thread costs tens of microseconds, more than scenario 1's
whole prediction gains.
"""

from __future__ import annotations

import itertools
import os
import signal
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from crsaet.errors import CrsAetError

T = TypeVar("T")

THREADS_ENV = "CRSAET_THREADS"
"""Environment variable: threads per mission (a whole number >= 1)."""
MIN_CELLS = 1 << 20
"""Batches of fewer cells (maps x cells per map) run in the calling thread."""

_threads: int | None = None  # set_threads(); None: $CRSAET_THREADS, else the usable cores
_pool: tuple[ThreadPoolExecutor, int] | None = None  # the threads of run(), and how many
_pool_lock = threading.Lock()
_here = threading.local()  # .pooled: this thread is one of the pool's


def ignore_interrupts() -> None:
    """Pool initializer: the worker leaves SIGINT to its parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def start_worker(threads: int) -> None:
    """Study pool initializer: :func:`ignore_interrupts` and a budget of ``threads``."""
    ignore_interrupts()
    set_threads(threads)


def stop_now(pool: ProcessPoolExecutor) -> None:
    """Cancel the pool's pending tasks and terminate its workers without waiting for them.

    Then wait (up to 10 s) for the pool's manager thread, which notices the dead workers and
    closes its wake-up pipe: if the interpreter exits while it is closing it, the executor's
    exit hook writes to the closing pipe and prints an ``OSError`` traceback (Python 3.11).
    """
    processes = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        proc.terminate()
    if manager is not None:
        manager.join(timeout=10.0)


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the system has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - no affinity on this system
        return os.cpu_count() or 1


def parse_threads(text: str, what: str) -> int:
    """A thread count from ``text``; a :class:`CrsAetError` naming ``what`` otherwise.

    Example:
        >>> parse_threads("2", "--threads")
        2
    """
    try:
        n = int(text.strip())
    except ValueError:
        n = 0
    if n < 1:
        raise CrsAetError(f"{what}={text!r}: the threads per mission must be a whole number >= 1")
    return n


def threads() -> int:
    """The threads a mission's kernels may use (module docstring)."""
    if _threads is not None:
        return _threads
    return _from_environment() or usable_cores()


def set_threads(n: int | None) -> None:
    """Set this process's budget (None: back to ``$CRSAET_THREADS`` or the usable cores)."""
    global _threads
    if n is not None and n < 1:
        raise ValueError(f"threads must be >= 1, got {n}")
    _threads = n


def threads_per_job(jobs: int) -> int:
    """Each of ``jobs`` worker processes' budget: ``$CRSAET_THREADS``, else a share of the
    usable cores (at least one)."""
    return _from_environment() or max(1, usable_cores() // max(1, jobs))


def _from_environment() -> int | None:
    """``$CRSAET_THREADS``, None when unset or blank."""
    raw = os.environ.get(THREADS_ENV, "")
    return parse_threads(raw, f"${THREADS_ENV}") if raw.strip() else None


def spans(n: int, cells: int, minimum: int | None = None) -> list[tuple[int, int]]:
    """Contiguous ranges ``(start, stop)`` covering ``range(n)``, one per thread to use.

    ``cells`` is the size of one item (a map); a batch under ``minimum`` cells (default
    :data:`MIN_CELLS`), a budget of one thread or a single item give one range.

    The first range, which :func:`run` takes in the calling thread while the others wait
    for theirs to start, is the largest.

    Example:
        >>> set_threads(2); spans(5, MIN_CELLS), spans(5, 10); set_threads(None)
        ([(0, 3), (3, 5)], [(0, 5)])
    """
    k = min(threads(), n) if n * cells >= (MIN_CELLS if minimum is None else minimum) else 1
    k = max(k, 1)
    edges = [-(-n * i // k) for i in range(k + 1)]  # the larger ranges first
    return list(itertools.pairwise(edges))


def cell_spans(idx: NDArray[np.int64], n_maps: int, cells: int) -> list[tuple[int, int]]:
    """:func:`spans` of ``n_maps`` maps of ``cells`` cells, as ranges of the sorted flat
    indices ``idx`` into the batch (each range holds the indices of whole maps).

    Example:
        >>> set_threads(2)
        >>> m = MIN_CELLS // 2  # cells per map: 4 maps make two ranges of 2
        >>> cell_spans(np.array([0, 5, m + 1, 2 * m + 3, 3 * m]), 4, m)
        [(0, 3), (3, 5)]
        >>> set_threads(None)
    """
    ranges = spans(n_maps, cells)
    if len(ranges) == 1:
        return [(0, idx.size)]
    edges = np.searchsorted(idx, np.array([a for a, _ in ranges] + [n_maps]) * cells)
    return list(zip(edges[:-1].tolist(), edges[1:].tolist(), strict=True))


def run(fn: Callable[[int, int], T], ranges: Sequence[tuple[int, int]]) -> list[T]:
    """``[fn(start, stop) for start, stop in ranges]``, the ranges after the first on threads.

    Every call has finished when this returns or raises (the first error is raised), so no
    thread still writes to the caller's arrays. Called from one of these threads, it runs
    the ranges there, one after the other (a nested split would wait for itself).
    """
    if len(ranges) <= 1 or getattr(_here, "pooled", False):
        return [fn(*r) for r in ranges]
    pool = _executor(len(ranges) - 1)
    futures: list[Future[T]] = [pool.submit(fn, *r) for r in ranges[1:]]
    try:
        first = fn(*ranges[0])
    finally:
        _wait_all(futures)  # whatever the first did
    return [first, *(f.result() for f in futures)]


def _wait_all(futures: Sequence[Future[Any]]) -> None:
    """Wait until every future is done, also through a first Ctrl-C (re-raised after the
    wait): the threads write to the caller's arrays, and a caller that catches the stop and
    goes on must not find them still being written. A second stop is raised at once (a
    stuck thread must not make the process unstoppable)."""
    stop: KeyboardInterrupt | None = None
    for f in futures:
        while True:
            try:
                f.exception()
                break
            except KeyboardInterrupt as exc:
                if stop is not None:
                    raise
                stop = exc
    if stop is not None:
        raise stop


def each_map(
    ufunc: Callable[..., object], out: NDArray[Any], *args: NDArray[Any] | float
) -> NDArray[Any]:
    """``ufunc(out, *args, out=out)`` over a batch of maps (axis 0), split over the threads.

    An elementwise function gives the same values on any split; numpy releases the GIL in
    its loops. Array ``args`` must have ``out``'s shape.

    Example:
        >>> a = np.array([[0.2, 1.5], [-1.0, 0.4]])
        >>> each_map(np.clip, a, 0.0, 1.0).tolist()
        [[0.2, 1.0], [0.0, 0.4]]
    """

    def maps(a: int, b: int) -> None:
        part = [x[a:b] if isinstance(x, np.ndarray) else x for x in args]
        ufunc(out[a:b], *part, out=out[a:b])

    run(maps, spans(out.shape[0], out[0].size if out.shape[0] else 0))
    return out


def _executor(workers: int) -> ThreadPoolExecutor:
    """A pool of at least ``workers`` threads. A smaller one is replaced, not shut down: a
    caller that took it still submits to it, and its threads end once it is dropped."""
    global _pool
    with _pool_lock:
        if _pool is None or _pool[1] < workers:
            pool = ThreadPoolExecutor(workers, "crsaet", initializer=_mark_pooled)
            _pool = (pool, workers)
        return _pool[0]


def _mark_pooled() -> None:
    _here.pooled = True


def _forget_pool() -> None:
    """After a fork: the parent's threads (and any lock they held) do not exist in the child."""
    global _pool, _pool_lock
    _pool = None
    _pool_lock = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)
