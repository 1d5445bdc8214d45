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


def _run(
    hold: bool, pool: bool, monkeypatch: pytest.MonkeyPatch, method: str
) -> tuple[Mission, list[np.ndarray]]:
    """34 steps of scenario2 (a UAV fails at step 30), recorded; with ``hold``, every step's
    maps as the caller sees them; ``pool`` False: the engine never reclaims."""
    with monkeypatch.context() as mp:
        if not pool:
            mp.setattr(BufferPool, "reclaim", lambda self, a, held: False)
        m = Mission(resolve("scenario2"), get_method(method), 3, record=True, max_steps=34)
        held: list[np.ndarray] = []
        m.run((lambda _: held.append(m.beliefs.prob)) if hold else None)
    return m, held


@pytest.mark.parametrize("method", ["crs-aet+", "crs-aet-learned+", "gp-baseline+"])
def test_mission_recycles_and_never_writes_a_held_map(
    monkeypatch: pytest.MonkeyPatch, method: str
) -> None:
    free, _ = _run(False, True, monkeypatch, method)
    fresh, _ = _run(False, False, monkeypatch, method)
    assert free._buffers.reused >= 25  # the steps with every UAV active write dropped maps
    assert fresh._buffers.reused == 0
    assert free.result().deterministic_dict() == fresh.result().deterministic_dict()
    assert np.array_equal(free.beliefs.prob, fresh.beliefs.prob)
    assert np.array_equal(free.beliefs.unc, fresh.beliefs.unc)
    # maps a caller holds are never reused: they hold what they hold without the pool
    # (the engine still updates the current maps in place, the failure step included)
    holding, held = _run(True, True, monkeypatch, method)
    _, held_fresh = _run(True, False, monkeypatch, method)
    assert holding._buffers.reused == 1  # only the initial maps, replaced before any was held
    assert len(held) == len(held_fresh) == 34
    for kept, ref in zip(held, held_fresh, strict=True):
        assert np.array_equal(kept, ref)
