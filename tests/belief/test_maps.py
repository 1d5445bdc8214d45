"""Bayes update (Eq. 7), uncertainty decay (Eq. 9), reports and observation exchange."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crsaet.belief.comms import Exchange, delivery_matrix, neighbour_graph
from crsaet.belief.maps import P_MAX, P_MIN, BeliefMaps, bayes_update
from crsaet.belief.reports import Report, apply_report, report_bump
from crsaet.config import CommsConfig, RelayKind
from crsaet.geometry.grid import Grid
from crsaet.world.sensor import Observation

PD, PF = 0.8, 0.2


def direct(p: float, b: bool) -> float:
    """Eq. 7 as printed (no log-odds)."""
    if b:
        return PD * p / (PD * p + PF * (1 - p))
    return (1 - PD) * p / ((1 - PD) * p + (1 - PF) * (1 - p))


@settings(max_examples=200, deadline=None)
@given(
    p=st.floats(1e-6, 1 - 1e-6), b=st.booleans(), pd=st.floats(0.51, 0.99), pf=st.floats(0.01, 0.49)
)
def test_bayes_stays_in_open_interval_and_moves_the_right_way(
    p: float, b: bool, pd: float, pf: float
) -> None:
    q = float(bayes_update(np.array([p]), np.array([b]), pd, pf)[0])
    assert P_MIN <= q <= P_MAX
    if b:
        assert q >= p or q == P_MAX
    else:
        assert q <= p or q == P_MIN


@pytest.mark.parametrize("p", [0.01, 0.3, 0.5, 0.75, 0.97])
def test_log_odds_equals_printed_formula(p: float) -> None:
    for b in (True, False):
        q = float(bayes_update(np.array([p]), np.array([b]), PD, PF)[0])
        assert q == pytest.approx(direct(p, b), rel=1e-9)


def test_two_detections_confirm_from_one_half() -> None:
    p = np.array([0.5])
    p = bayes_update(p, np.array([True]), PD, PF)
    assert p[0] < 0.9
    p = bayes_update(p, np.array([True]), PD, PF)
    assert p[0] >= 0.9


def obs(uav: int, cells: list[int], readings: list[bool]) -> Observation:
    return Observation(uav, 0, np.array(cells), np.array(readings))


def test_fuse_applies_each_observation_once_and_decays_uncertainty() -> None:
    maps = BeliefMaps.uniform(2, 4, 0.5)
    received = [[obs(0, [0, 1], [True, False]), obs(1, [1, 2], [False, False])], []]
    maps.fuse(received, np.array([True, True]), PD, PF, 0.02)
    assert maps.prob[0, 0] == pytest.approx(direct(0.5, True))
    assert maps.prob[0, 1] == pytest.approx(direct(direct(0.5, False), False))
    assert maps.prob[0, 2] == pytest.approx(direct(0.5, False))
    assert maps.prob[0, 3] == 0.5
    np.testing.assert_allclose(maps.unc[0], [0.02, 0.02, 0.02, 0.98])
    np.testing.assert_allclose(maps.prob[1], 0.5)  # UAV 1 received nothing
    np.testing.assert_allclose(maps.unc[1], 0.98)


def fuse_per_uav(
    maps: BeliefMaps,
    received: list[list[Observation]],
    active: np.ndarray,
    eta: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Reference: one UAV at a time, the readings' log-likelihood ratios summed over a
    full-map bincount in the order received, Eq. 7 in log-odds on the touched cells."""
    l1 = np.log(PD) - np.log(PF)
    l0 = np.log1p(-PD) - np.log1p(-PF)
    prob, unc = maps.prob.copy(), maps.unc.copy()
    m = prob.shape[1]
    for i in np.flatnonzero(active):
        obs_i = received[i]
        cells = np.concatenate([o.cells for o in obs_i] + [np.zeros(0, dtype=np.int64)])
        llr = np.concatenate([np.where(o.readings, l1, l0) for o in obs_i] + [np.zeros(0)])
        delta = np.bincount(cells, weights=llr, minlength=m)
        touched = np.bincount(cells, minlength=m) > 0
        p = np.clip(prob[i, touched], P_MIN, P_MAX)
        lo = np.log(p) - np.log1p(-p) + delta[touched]
        prob[i, touched] = np.clip(0.5 * (1.0 + np.tanh(0.5 * lo)), P_MIN, P_MAX)
        seen = unc[i, touched] * eta
        unc[i] *= 1.0 - eta
        unc[i, touched] = seen
    return prob, unc


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 6), m=st.integers(1, 40))
def test_fuse_of_the_fleet_equals_the_per_uav_update_bit_for_bit(seed: int, n: int, m: int) -> None:
    # fuse() gathers every (UAV, cell) reading of the fleet in one pass; observations shared
    # by several receivers, repeated, empty or received twice must update exactly as the
    # per-UAV reference does.
    rng = np.random.default_rng(seed)
    maps = BeliefMaps(rng.uniform(0.0, 1.0, (n, m)), rng.uniform(0.0, 1.0, (n, m)))
    pool = []
    for u in range(n):
        k = int(rng.integers(0, m + 1))
        cells = np.sort(rng.choice(m, size=k, replace=False)).astype(np.int64)
        pool.append(Observation(u, 0, cells, rng.random(k) < 0.3))
    received = [
        [pool[j] for j in rng.integers(0, n, int(rng.integers(0, 2 * n + 1)))] for _ in range(n)
    ]
    active = rng.random(n) < 0.8
    want = fuse_per_uav(maps, received, active, 0.02)
    maps.fuse(received, active, PD, PF, 0.02)
    assert np.array_equal(maps.prob, want[0])
    assert np.array_equal(maps.unc, want[1])


def test_inactive_uav_maps_are_frozen() -> None:
    maps = BeliefMaps.uniform(2, 3, 0.5)
    maps.fuse([[obs(0, [0], [True])], [obs(0, [0], [True])]], np.array([True, False]), PD, PF, 0.02)
    np.testing.assert_allclose(maps.prob[1], 0.5)
    np.testing.assert_allclose(maps.unc[1], 1.0)


def test_report_bump_peaks_at_three_quarters() -> None:
    g = Grid((6000.0, 6000.0), (100, 100))
    rep = Report(0, 0, (3030.0, 3030.0), 0.0, 8.0)
    p = apply_report(np.full(g.n_cells, 0.5), report_bump(rep, g, 600.0, 0.5))
    assert p.max() == pytest.approx(0.75)
    assert int(np.argmax(p)) == int(g.cell_at([3030.0, 3030.0]))
    assert p.min() >= 0.5


@pytest.mark.parametrize("kernel", [False, True])
def test_neighbour_graph_respects_range_and_failures(kernel: bool) -> None:
    xy = np.array([[0.0, 0.0], [2000.0, 0.0], [3000.0, 0.0], [0.0, 100.0]])
    adj = neighbour_graph(xy, np.array([True, True, True, False]), 2000.0, kernel=kernel)
    assert adj[0, 1] and adj[1, 0] and adj[1, 2] and not adj[0, 2]  # exactly R: linked
    assert not adj[:, 3].any() and not adj[3].any() and not adj.diagonal().any()


@pytest.mark.parametrize("seed", range(5))
def test_the_compiled_neighbour_graph_is_numpys(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 30))
    poses = rng.uniform(0.0, 5000.0, (n, 3)).round(-2)  # on a lattice: ties at the radius
    poses[rng.random(n) < 0.1, 0] = np.nan
    active = rng.random(n) < 0.8
    for xy in (poses[:, :2], np.ascontiguousarray(poses[:, :2])):
        ref = neighbour_graph(xy, active, 1500.0)
        assert np.array_equal(neighbour_graph(xy, active, 1500.0, kernel=True), ref)


def test_one_hop_versus_multi_hop_delivery() -> None:
    nbrs = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], bool)
    act = np.ones(3, bool)
    rng = np.random.default_rng(0)
    one = delivery_matrix(nbrs, act, CommsConfig(), rng)
    multi = delivery_matrix(nbrs, act, CommsConfig(relay=RelayKind.MULTI_HOP), rng)
    assert not one[0, 2] and one[0, 1] and one.diagonal().all()
    assert multi.all()


def test_latency_delays_neighbour_observations_only() -> None:
    ex = Exchange(2, CommsConfig(latency=2))
    nbrs = np.array([[0, 1], [1, 0]], bool)
    act = np.ones(2, bool)
    rng = np.random.default_rng(0)
    o0 = [obs(0, [0], [True]), obs(1, [1], [True])]
    r0 = ex.deliver(o0, nbrs, act, 0, rng)
    assert [o.uav for o in r0[0]] == [0] and [o.uav for o in r0[1]] == [1]
    r1 = ex.deliver([], nbrs, act, 1, rng)
    assert r1 == [[], []]
    r2 = ex.deliver([], nbrs, act, 2, rng)
    assert [o.uav for o in r2[0]] == [1] and [o.uav for o in r2[1]] == [0]


def test_loss_rate_drops_about_that_fraction() -> None:
    nbrs = ~np.eye(20, dtype=bool)
    m = delivery_matrix(
        nbrs, np.ones(20, bool), CommsConfig(loss_rate=0.3), np.random.default_rng(1)
    )
    off = m[~np.eye(20, dtype=bool)]
    assert off.mean() == pytest.approx(0.7, abs=0.05)
    assert m.diagonal().all()
