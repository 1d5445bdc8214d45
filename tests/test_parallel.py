"""The thread budget of a mission and the split of its batches (crsaet.parallel)."""

from __future__ import annotations

import itertools
import multiprocessing as mp
import signal
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest

from crsaet import parallel
from crsaet.errors import CrsAetError


@pytest.fixture(autouse=True)
def _budget(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    monkeypatch.delenv(parallel.THREADS_ENV, raising=False)
    parallel.set_threads(None)
    yield
    parallel.set_threads(None)


@pytest.mark.parametrize("n", [0, 1, 2, 3, 7, 200])
@pytest.mark.parametrize("budget", [1, 2, 3, 8])
def test_spans_cover_the_batch_once_in_order(n: int, budget: int) -> None:
    parallel.set_threads(budget)
    got = parallel.spans(n, parallel.MIN_CELLS)
    assert len(got) == max(min(budget, n), 1)
    assert got[0][0] == 0 and got[-1][1] == n
    assert all(a[1] == b[0] for a, b in itertools.pairwise(got))
    sizes = [b - a for a, b in got]
    assert max(sizes) - min(sizes) <= 1  # balanced


def test_a_small_batch_stays_in_one_range() -> None:
    parallel.set_threads(4)
    assert parallel.spans(4, parallel.MIN_CELLS // 4 - 1) == [(0, 4)]
    assert len(parallel.spans(4, parallel.MIN_CELLS // 4)) == 4


@pytest.mark.parametrize("budget", [1, 2, 3])
def test_cell_spans_keep_each_map_in_one_range(budget: int) -> None:
    parallel.set_threads(budget)
    rng = np.random.default_rng(budget)
    cells = parallel.MIN_CELLS // 4
    n_maps = 7
    idx = np.sort(rng.choice(n_maps * cells, 5000, replace=False))
    idx = idx[idx // cells != 3]  # a map without cells
    got = parallel.cell_spans(idx, n_maps, cells)
    assert len(got) == budget
    assert got[0][0] == 0 and got[-1][1] == idx.size
    assert all(a[1] == b[0] for a, b in itertools.pairwise(got))
    owner = [set((idx[a:b] // cells).tolist()) for a, b in got]
    assert all(not (x & y) for x, y in itertools.combinations(owner, 2))


def test_the_budget_comes_from_the_environment_or_the_cores(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(parallel, "usable_cores", lambda: 6)
    assert parallel.threads() == 6
    assert parallel.threads_per_job(1) == 6
    assert parallel.threads_per_job(4) == 1
    assert parallel.threads_per_job(2) == 3
    assert parallel.threads_per_job(12) == 1
    monkeypatch.setenv(parallel.THREADS_ENV, " 5 ")
    assert parallel.threads() == 5
    assert parallel.threads_per_job(4) == 5  # the user's choice is every worker's
    parallel.set_threads(2)
    assert parallel.threads() == 2


@pytest.mark.parametrize("raw", ["0", "-2", "two", "1.5", " "])
def test_a_bad_thread_count_is_refused_with_its_name(
    raw: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(parallel.THREADS_ENV, raw)
    if not raw.strip():
        assert parallel.threads() >= 1  # blank: unset
        return
    with pytest.raises(CrsAetError, match=rf"\$CRSAET_THREADS='{raw}'.*whole number >= 1"):
        parallel.threads()
    with pytest.raises(ValueError, match=">= 1"):
        parallel.set_threads(0)


def test_run_returns_in_order_and_uses_other_threads() -> None:
    seen: list[str] = []

    def part(a: int, b: int) -> tuple[int, int]:
        seen.append(threading.current_thread().name)
        return a, b

    ranges = [(0, 2), (2, 5), (5, 6)]
    assert parallel.run(part, ranges) == ranges
    assert seen.count(threading.current_thread().name) == 1  # the first range, here
    assert parallel.run(part, [(0, 3)]) == [(0, 3)]
    assert parallel.run(part, []) == []


def test_run_waits_for_every_part_before_raising() -> None:
    done = threading.Event()

    def part(a: int, b: int) -> None:
        if a == 0:
            raise KeyError("first")
        time.sleep(0.2)
        done.set()

    with pytest.raises(KeyError, match="first"):
        parallel.run(part, [(0, 1), (1, 2)])
    assert done.is_set()  # nothing still writes after the error reaches the caller

    def later(a: int, b: int) -> None:
        if a == 1:
            raise ValueError("second")

    with pytest.raises(ValueError, match="second"):
        parallel.run(later, [(0, 1), (1, 2)])


@pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="needs signal.setitimer")
def test_run_waits_for_every_part_through_a_ctrl_c_during_the_wait() -> None:
    """A Ctrl-C that arrives while the caller waits for the other threads reaches it only
    once they are done: a caller that catches it finds no array still being written."""
    done = threading.Event()

    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    def part(a: int, b: int) -> None:
        if a == 0:
            signal.setitimer(signal.ITIMER_REAL, 0.05)  # fires while the caller waits
            return
        time.sleep(0.4)
        done.set()

    previous = signal.signal(signal.SIGALRM, stop)
    try:
        with pytest.raises(KeyboardInterrupt):
            parallel.run(part, [(0, 1), (1, 2)])
        assert done.is_set()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="needs signal.setitimer")
def test_a_second_ctrl_c_during_the_wait_is_raised_at_once() -> None:
    """A stuck thread must not make the process unstoppable: the second stop escapes."""
    done = threading.Event()

    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    def part(a: int, b: int) -> None:
        if a == 0:
            signal.setitimer(signal.ITIMER_REAL, 0.05, 0.05)  # a stop every 50 ms
            return
        time.sleep(1.0)
        done.set()

    previous = signal.signal(signal.SIGALRM, stop)
    try:
        t0 = time.perf_counter()
        with pytest.raises(KeyboardInterrupt):
            parallel.run(part, [(0, 1), (1, 2)])
        assert not done.is_set() and time.perf_counter() - t0 < 0.9
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        assert done.wait(2.0)  # the thread ends before the next test


def test_each_map_equals_the_whole_array_function() -> None:
    parallel.set_threads(3)
    rng = np.random.default_rng(0)
    a = rng.uniform(-1.0, 2.0, (5, parallel.MIN_CELLS // 4))
    b = rng.uniform(-1.0, 2.0, a.shape)
    want_clip, want_max = np.clip(a, 0.0, 1.0), np.maximum(a, b)
    got = a.copy()
    assert parallel.each_map(np.clip, got, 0.0, 1.0) is got
    assert np.array_equal(got, want_clip)
    got = a.copy()
    parallel.each_map(np.maximum, got, b)
    assert np.array_equal(got, want_max)
    assert parallel.each_map(np.clip, np.zeros((0, 3)), 0.0, 1.0).shape == (0, 3)


def _split_in_child(q: mp.Queue[object]) -> None:
    q.put(parallel.run(lambda a, b: b - a, [(0, 1), (1, 3)]))


def test_a_forked_child_gets_threads_of_its_own() -> None:
    parallel.run(lambda a, b: None, [(0, 1), (1, 2)])  # the parent's pool exists
    ctx = mp.get_context("fork")
    q: mp.Queue[object] = ctx.Queue()
    child = ctx.Process(target=_split_in_child, args=(q,))
    child.start()
    child.join(timeout=30)
    alive = child.is_alive()
    if alive:
        child.kill()
    assert not alive, "the forked child hung on its parent's threads"
    assert q.get(timeout=5) == [1, 2]


def test_a_split_inside_a_part_runs_there_instead_of_waiting_for_itself() -> None:
    parallel.set_threads(2)

    def inner(a: int, b: int) -> str:
        return threading.current_thread().name

    def outer(a: int, b: int) -> list[str]:
        return parallel.run(inner, [(0, 1), (1, 2)])

    done: list[list[list[str]]] = []
    t = threading.Thread(target=lambda: done.append(parallel.run(outer, [(0, 1), (1, 2)])))
    t.start()
    t.join(timeout=20)
    assert not t.is_alive(), "a nested split waited for itself"
    _, second = done[0]
    assert len(set(second)) == 1  # the pool's part ran its inner ranges in its own thread


def test_callers_in_several_threads_share_a_growing_pool() -> None:
    errors: list[BaseException] = []

    def caller(width: int) -> None:
        try:
            for _ in range(300):
                parallel._pool = None if width == 2 else parallel._pool  # force regrowth
                assert parallel.run(lambda a, b: b - a, [(0, 1)] * width) == [1] * width
        except BaseException as exc:  # reported below
            errors.append(exc)

    threads_ = [threading.Thread(target=caller, args=(w,)) for w in (2, 3, 4, 2)]
    for t in threads_:
        t.start()
    for t in threads_:
        t.join(timeout=60)
    assert not errors, errors
