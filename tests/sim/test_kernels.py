"""The engine's compiled kernels give the values of their numpy references, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from crsaet.belief.maps import BeliefMaps
from crsaet.scenarios import resolve
from crsaet.sim import kernels
from crsaet.sim.engine import Mission
from crsaet.sim.kernels import fuse
from crsaet.sim.methods import get_method
from crsaet.sim.metrics import separation_stats
from crsaet.world.sensor import Observation


def case(seed: int, n_cells: int) -> tuple[BeliefMaps, list[list[Observation]], np.ndarray]:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 8))
    prob = rng.uniform(0.0, 1.0, (n, n_cells))
    prob[:, :3] = [0.0, 1.0, 1e-7]  # clamped values
    unc = rng.uniform(0.0, 1.0, (n, n_cells))
    maps = BeliefMaps(prob, unc)
    obs = []
    for u in range(n):
        size = int(rng.integers(0, min(n_cells, 300)))
        start = int(rng.integers(0, n_cells - size + 1))
        # a footprint-like block of cells, or cells spread over the map
        cells = (
            np.arange(start, start + size)
            if rng.random() < 0.6
            else np.sort(rng.choice(n_cells, size, replace=False))
        )
        obs.append(Observation(u, 0, cells.astype(np.int64), rng.random(size) < 0.3))
    received: list[list[Observation]] = []
    for i in range(n):
        got = [o for o in obs if o.uav == i or rng.random() < 0.5]
        if got and rng.random() < 0.3:
            got.append(got[0])  # a late copy of one it already has (latency)
        received.append(got)
    active = rng.random(n) < 0.8
    return maps, received, active


@pytest.mark.parametrize("n_cells", [5, 400, 10_000, 300_000])
@pytest.mark.parametrize("seed", range(6))
def test_the_kernel_fuses_as_the_reference(seed: int, n_cells: int) -> None:
    ref, received, active = case(seed, n_cells)
    mine = BeliefMaps(ref.prob.copy(), ref.unc.copy())
    ref.fuse(received, active, 0.8, 0.2, 0.98)
    fuse(mine, received, active, 0.8, 0.2, 0.98)
    assert np.array_equal(mine.prob, ref.prob)
    assert np.array_equal(mine.unc, ref.unc)


def test_the_kernel_fuses_a_non_contiguous_map_and_nothing_received() -> None:
    ref, received, active = case(3, 2000)
    ref.prob = np.asfortranarray(ref.prob)
    mine = BeliefMaps(ref.prob.copy(order="F"), ref.unc.copy())
    empty: list[list[Observation]] = [[] for _ in received]
    for rec in (received, empty):
        ref.fuse(rec, active, 0.9, 0.05, 0.5)
        fuse(mine, rec, active, 0.9, 0.05, 0.5)
        assert np.array_equal(mine.prob, ref.prob)
        assert np.array_equal(mine.unc, ref.unc)


@pytest.mark.parametrize("seed", range(8))
def test_the_separation_kernel_measures_as_the_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 12))
    paths = np.cumsum(rng.normal(0.0, 40.0, (n, 17, 3)), axis=1)
    paths[:, :, :2] += rng.uniform(0.0, 600.0, (n, 1, 2))
    if seed % 2:
        paths[1] = paths[0]  # a pair at distance 0
    flew = np.sort(rng.choice(n, int(rng.integers(2, n + 1)), replace=False))
    ref = separation_stats(paths[flew][:, :, :2], 100.0)
    got = kernels.separation_stats(paths, flew, 100.0)
    assert got.min_distance == ref.min_distance
    assert got.below == ref.below
    assert np.array_equal(got.closest, ref.closest)


@pytest.mark.parametrize("seed", range(6))
def test_the_detection_kernel_confirms_as_the_engine(seed: int) -> None:
    rng = np.random.default_rng(seed)
    m = Mission(resolve("scenario3"), get_method("sweep"), seed, record=False)
    w = m.world
    nt = w.targets.position.shape[0]
    w.targets.position[:] = rng.uniform(-100.0, 7000.0, (nt, 2))  # some off the area
    w.targets.active[:] = rng.random(nt) < 0.8
    w.detected[:] = rng.random(nt) < 0.2
    w.uav_active[:] = rng.random(w.uav_active.size) < 0.7
    w.uav_active[int(rng.integers(w.uav_active.size))] = True
    m.beliefs.prob = rng.uniform(0.0, 1.0, m.beliefs.prob.shape)
    cells = m.grid.cell_at(w.targets.position)
    m.beliefs.prob[np.flatnonzero(w.uav_active)[0], cells[::2]] = 0.9  # at the threshold
    ref = m._detection_check()
    m.kernels = True
    got = m._detection_check()
    assert got.dtype == ref.dtype and np.array_equal(got, ref)
