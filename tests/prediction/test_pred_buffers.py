"""The recycled prediction output: taken only from memory nobody holds, same results."""

from __future__ import annotations

import numpy as np
import pytest

from crsaet.prediction.buffers import BufferPool, empty
from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method


def test_reclaim_keeps_only_memory_nobody_else_holds() -> None:
    pool = BufferPool()
    a = np.zeros((4, 6))
    assert not pool.reclaim(a.reshape(2, 12), held=0)  # `a` still holds the memory
    view = a[1:]
    assert not pool.reclaim(a, held=1)  # a live view
    del view
    assert pool.reclaim(a, held=1)
    b = np.ones((3, 8))
    v = b.reshape(24)
    del b
    assert pool.reclaim(v, held=1)  # the owner is held by the view alone
    with pool.active():
        c = empty((2, 12))
    assert np.shares_memory(c, v) and pool.reused == 1


def test_take_drops_an_array_of_another_size() -> None:
    pool = BufferPool()
    pool.give(np.zeros(10))
    with pool.active():
        assert empty((3, 3)).size == 9
        assert pool.reused == 0
        pool.give(np.zeros(9))
        assert empty((3, 3), np.int64).dtype == np.int64  # another type: fresh
    assert pool.reused == 0
    with pytest.raises(ValueError, match="own their memory"):
        pool.give(np.zeros(10)[2:])


def _run(steps: int, hold: bool) -> tuple[Mission, list[tuple[np.ndarray, np.ndarray]]]:
    """A mission of ``steps`` steps; with ``hold``, every step's maps and a copy of them."""
    m = Mission(resolve("scenario2"), get_method("crs-aet+"), 3, record=False, max_steps=steps)
    held: list[tuple[np.ndarray, np.ndarray]] = []

    def keep(_: object) -> None:
        if hold:
            held.append((m.beliefs.prob, m.beliefs.prob.copy()))

    m.run(keep)
    return m, held


def test_mission_recycles_and_never_writes_a_held_map() -> None:
    free, _ = _run(12, hold=False)
    assert free._buffers.reused >= 10  # every step after the first writes dropped maps
    holding, held = _run(12, hold=True)
    for kept, copy in held:  # the maps a caller kept are never written again
        assert np.array_equal(kept, copy)
    assert holding._buffers.reused == 1  # only the initial maps, replaced before any was held
    assert np.array_equal(free.beliefs.prob, holding.beliefs.prob)
    assert np.array_equal(free.beliefs.unc, holding.beliefs.unc)
    assert free.result().deterministic_dict() == holding.result().deterministic_dict()
