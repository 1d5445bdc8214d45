"""Eq. 31 utility and Eq. 32-35 propagation (SPEC §6)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crsaet.allocation.cases import make_knowledge as knowledge
from crsaet.allocation.cases import make_tracks as tracks
from crsaet.allocation.cases import random_case
from crsaet.allocation.utility import (
    UtilityModel,
    eligibility,
    propagate,
    target_propagation_matrix,
    uav_propagation_matrix,
)
from crsaet.config import AllocationConfig, BearingConfig, TargetProximityConfig

seeds = st.integers(min_value=0, max_value=2**32 - 1)


def test_eq31_value_uses_each_uavs_own_estimate() -> None:
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    # the same target, estimated 1200 m away by UAV 0 and 3000 m away by UAV 1
    est = np.array([[[1200.0, 0.0]], [[0.0, 3000.0]]])
    know = knowledge(poses, neighbours=np.zeros((2, 2), bool), n_targets=1)
    model = UtilityModel.build(AllocationConfig(), know, tracks(est), math.pi / 4)
    u = model.raw(np.array([1]))
    for i, d in enumerate((1200.0, 3000.0)):
        x = d / 6000.0
        assert u[i, 0] == pytest.approx(0.4 * (1 - x) + 0.3 * x * x + 0.3 * (1 - 1 / 2))


def test_distance_ratio_is_clipped_at_d_max_by_default() -> None:
    poses = np.array([[0.0, 0.0, 0.0]])
    est = np.array([[[6000.0, 6000.0]]])  # 8485 m > d_max
    know = knowledge(poses, n_targets=1)
    zero = np.zeros(1, np.int64)
    clipped = UtilityModel.build(AllocationConfig(), know, tracks(est), 1.0).raw(zero)
    assert clipped[0, 0] == pytest.approx(0.3 + 0.3)  # x = 1
    raw = UtilityModel.build(AllocationConfig(clip_distance=False), know, tracks(est), 1.0).raw(
        zero
    )
    x = math.sqrt(2.0)
    assert raw[0, 0] == pytest.approx(0.4 * (1 - x) + 0.3 * x * x + 0.3)


@settings(max_examples=200, deadline=None)
@given(
    seed=seeds,
    n=st.integers(2, 9),
    t=st.integers(1, 7),
    mu=st.floats(0.01, 0.5),
    nu=st.floats(0.0, 0.5),
    graph=st.booleans(),
    delta=st.floats(0.01, 1.0),
)
def test_raising_a_neighbours_utility_lowers_mine(
    seed: int, n: int, t: int, mu: float, nu: float, graph: bool, delta: float
) -> None:
    """SPEC acceptance: raising neighbour i2's utility for j lowers UAV i's u~_ij."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(0.0, 1.0, (n, t))
    nb = rng.random((n, n)) < 0.5
    nb = (nb | nb.T) & ~np.eye(n, dtype=bool)
    i, i2 = rng.choice(n, 2, replace=False)
    nb[i, i2] = nb[i2, i] = True
    j = int(rng.integers(t))
    p_uav = uav_propagation_matrix(nb, np.ones(n, bool))
    est = rng.uniform(0, 6000, (n, t, 2))
    p_t = target_propagation_matrix(est, np.ones((n, t), bool), 1600.0) if graph else None
    before = propagate(u, p_uav, p_t, mu, nu)
    u2 = u.copy()
    u2[i2, j] += delta
    after = propagate(u2, p_uav, p_t, mu, nu)
    assert after[i, j] < before[i, j]
    assert after[i, j] == pytest.approx(before[i, j] - mu * delta / nb[i].sum())
    # only i2's own row moves otherwise, and only UAVs that hear i2 are affected
    unaffected = ~nb[:, i2]
    unaffected[i2] = False
    np.testing.assert_allclose(after[unaffected], before[unaffected])


def test_isolated_and_inactive_uavs_have_zero_propagation_rows() -> None:
    nb = np.zeros((4, 4), bool)
    nb[0, 1] = nb[1, 0] = nb[1, 2] = nb[2, 1] = True  # UAV 3 isolated
    nb[2, 3] = nb[3, 2] = False
    p = uav_propagation_matrix(nb, np.ones(4, bool))
    assert np.all(p[3] == 0.0) and np.all(p[:, 3] == 0.0)
    np.testing.assert_allclose(p.sum(axis=1), [1.0, 1.0, 1.0, 0.0])
    np.testing.assert_allclose(p[1], [0.5, 0.0, 0.5, 0.0])
    # UAV 0 fails: UAV 1's only remaining neighbour is 2, and 0's row is zero
    p2 = uav_propagation_matrix(nb, np.array([False, True, True, True]))
    np.testing.assert_allclose(p2[1], [0.0, 0.0, 1.0, 0.0])
    assert np.all(p2[0] == 0.0)
    # an isolated UAV's propagated utility is its own utility scaled by (1 + nu)
    u = np.random.default_rng(0).uniform(size=(4, 3))
    out = propagate(u, p, None, mu=0.2, nu=0.1)
    np.testing.assert_allclose(out[3], 1.1 * u[3])


def test_target_graph_is_row_normalised_on_each_uavs_own_estimates() -> None:
    est = np.array(
        [
            [[0.0, 0.0], [1000.0, 0.0], [5000.0, 0.0]],  # UAV 0: targets 0 and 1 are close
            [[0.0, 0.0], [4000.0, 0.0], [5000.0, 0.0]],  # UAV 1: targets 1 and 2 are close
        ]
    )
    p = target_propagation_matrix(est, np.ones((2, 3), bool), 1600.0)
    np.testing.assert_allclose(p.sum(axis=2), 1.0)
    np.testing.assert_allclose(p[0], np.array([[0.5, 0.5, 0], [0.5, 0.5, 0], [0, 0, 1]]))
    np.testing.assert_allclose(p[1], np.array([[1, 0, 0], [0, 0.5, 0.5], [0, 0.5, 0.5]]))
    # a tiny radius recovers P_target = I; ineligible targets get zero rows
    elig = np.array([[True, True, False], [True, True, True]])
    q = target_propagation_matrix(est, elig, 1e-6)
    np.testing.assert_allclose(q[1], np.eye(3))
    np.testing.assert_allclose(q[0], np.diag([1.0, 1.0, 0.0]))


@settings(max_examples=100, deadline=None)
@given(seed=seeds, n=st.integers(1, 8), t=st.integers(1, 6))
def test_nan_only_where_not_eligible(seed: int, n: int, t: int) -> None:
    rng = np.random.default_rng(seed)
    know, tr = random_case(rng, n, t, p_inactive=0.3, p_invalid=0.3)
    cfg = AllocationConfig(target_proximity=TargetProximityConfig(enabled=bool(seed % 2)))
    model = UtilityModel.build(cfg, know, tr, math.pi / 4)
    load = rng.integers(0, 3, t)
    for m in (model.raw(load), model.propagated(load)):
        np.testing.assert_array_equal(np.isfinite(m), model.eligible)
    assert not model.eligible[~know.active].any()
    assert not model.eligible[~tr.valid].any()


def test_bearing_limit_excludes_targets_behind_only_when_enabled() -> None:
    poses = np.array([[3000.0, 3000.0, 0.0]])  # heading +x
    est = np.array([[[4000.0, 3000.0], [2000.0, 3000.0], [3500.0, 3500.0]]])
    know = knowledge(poses, n_targets=3)
    tr = tracks(est)
    assert eligibility(know, tr).tolist() == [[True, True, True]]
    assert eligibility(know, tr, math.pi / 4).tolist() == [[True, False, True]]
    assert eligibility(know, tr, math.pi / 8).tolist() == [[True, False, False]]
    cfg = AllocationConfig(bearing=BearingConfig(limit=True))
    m = UtilityModel.build(cfg, know, tr, max_turn=math.pi / 4)
    assert m.eligible.tolist() == [[True, False, True]]
    m2 = UtilityModel.build(
        AllocationConfig(bearing=BearingConfig(limit=True, angle=0.1)), know, tr, math.pi / 4
    )
    assert m2.eligible.tolist() == [[True, False, False]]
