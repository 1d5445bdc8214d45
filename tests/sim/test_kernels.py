"""The engine's compiled kernels give the values of their numpy references, bit for bit."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from crsaet.belief.comms import Exchange, delivery_matrix
from crsaet.belief.maps import BeliefMaps
from crsaet.config import CommsConfig, RelayKind
from crsaet.scenarios import resolve
from crsaet.sim import kernels
from crsaet.sim.engine import Mission
from crsaet.sim.kernels import fuse
from crsaet.sim.methods import get_method
from crsaet.sim.metrics import separation_stats
from crsaet.world.sensor import Observation, Readings, split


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


@pytest.mark.parametrize("relay", list(RelayKind))
@pytest.mark.parametrize("seed", range(6))
def test_fusion_over_the_delivery_matrix_fuses_as_the_received_lists(
    seed: int, relay: RelayKind
) -> None:
    # a step's readings (some UAVs inactive, footprints overlapping, one empty) delivered
    # over a lossy graph: the pairs read off the matrix give the reference's maps
    rng = np.random.default_rng(seed)
    n, n_cells = int(rng.integers(2, 9)), 900
    active = rng.random(n) < 0.8
    active[int(rng.integers(n))] = True
    ids = np.flatnonzero(active)
    counts = rng.integers(0, 120, ids.size)
    counts[0] = 0
    cells = np.concatenate([rng.choice(n_cells, c, replace=False) for c in counts])
    sensed = Readings(
        ids.astype(np.int64),
        cells.astype(np.int64),
        rng.random(cells.size) < 0.3,
        counts.astype(np.int64),
        (np.cumsum(counts) - counts).astype(np.int64),
    )
    links = np.triu(rng.random((n, n)) < 0.5, 1)
    links = (links | links.T) & active[:, None] & active[None, :]
    config = CommsConfig(relay=relay, loss_rate=0.3)
    reach = delivery_matrix(links, active, config, rng)
    received = Exchange(n, config).route(split(sensed, 4), reach, active, 4)
    assert sum(len(r) for r in received) > ids.size  # neighbours' observations cross
    prob = rng.uniform(0.0, 1.0, (n, n_cells))
    ref, mine = (BeliefMaps(prob.copy(), np.ones((n, n_cells))) for _ in range(2))
    ref.fuse(received, active, 0.8, 0.2, 0.98)
    kernels.fuse_sensed(mine, sensed, reach, active, 0.8, 0.2, 0.98)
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
    m = Mission(resolve("scenario3"), get_method("sweep"), seed, record=False, kernels=False)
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


@pytest.mark.parametrize("seed", range(6))
def test_the_first_read_kernel_finds_the_cells_read_as_the_engine(seed: int) -> None:
    rng = np.random.default_rng(seed)
    m = Mission(resolve("scenario3"), get_method("sweep"), seed, record=False, kernels=False)
    w, grid = m.world, m.grid
    nt = w.targets.position.shape[0]
    w.targets.position[:] = rng.uniform(-100.0, 7000.0, (nt, 2))  # some off the area
    w.targets.active[:] = rng.random(nt) < 0.8
    m.first_read_steps = [None if rng.random() < 0.7 else 3 for _ in range(nt)]
    cells = grid.cell_at(w.targets.position)
    # half the targets' cells (clamped ones included), repeated, among others
    read = np.concatenate([cells[::2], cells[::4], rng.integers(0, grid.n_cells, 50)])
    before = list(m.first_read_steps)
    m._note_first_reads(read, 7)
    ref = list(m.first_read_steps)
    assert ref != before or not any(s is None for s in before)  # the case reads some
    m.first_read_steps, m.kernels = before, True
    m._note_first_reads(read, 7)
    assert m.first_read_steps == ref
    assert not m._read_now.any()  # the scratch mask is clear again


def test_a_mission_and_an_episode_run_on_the_layouts_the_loaders_load() -> None:
    """Every kernel's loader makes its first calls on the layouts the engine passes: a
    mission and an env episode (zones, separation rounds, fusion) add no signature to any
    dispatcher, so none is compiled (or loaded) inside a step. (A first call on a view of
    one row, which numba takes as contiguous, once left the engine's strided views to be
    compiled in a mission's first step.)"""
    from crsaet.belief import comms, reports
    from crsaet.belief import kernels as belief_kernels
    from crsaet.env import parallel_env
    from crsaet.geometry import lookup
    from crsaet.geometry.compiled import step_kernel
    from crsaet.planning import compiled_round
    from crsaet.planning import round_kernels as rk
    from crsaet.world import flight_kernel as fk
    from crsaet.world.sensor import footprint_kernel
    from crsaet.world.world import flight_kernel

    loaders = (
        step_kernel, flight_kernel, rk.paths_kernel, rk.zone_kernels, rk.opening_kernels,
        rk.round_kernel, rk.margins_kernel, comms.graph_kernel, kernels.load,
        reports.bump_kernel, reports.bumps_kernel,
    )  # fmt: skip
    for load in loaders:
        load()
    dispatchers: list[Any] = [
        lookup.poses, fk.fly, compiled_round.guard_paths, compiled_round.zone_near,
        compiled_round.step_clearance, compiled_round.circle_clearance,
        compiled_round.round_links, compiled_round.unhindered, compiled_round.primed_round,
        belief_kernels.graph, kernels.reads_kernel(), kernels.detection_kernel(),
        kernels.fusion_kernel(), kernels.separation_kernel(), belief_kernels.bump_values,
        belief_kernels.apply_bumps, footprint_kernel(),
    ]  # fmt: skip
    before = [len(d.signatures) for d in dispatchers]
    sc = resolve("scenario2")  # two zones
    Mission(sc, get_method("crs-aet+"), 2, max_steps=12).run()
    env = parallel_env(sc, max_steps=12)
    env.reset(seed=1)
    while env.agents:
        env.step({a: np.full(1, 0.4) for a in env.agents})
    assert [len(d.signatures) for d in dispatchers] == before
