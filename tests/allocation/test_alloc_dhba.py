"""DHBA baseline: one-hop distributed Hungarian assignment (SPEC §6)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment

from crsaet.allocation import Dhba
from crsaet.allocation.cases import counts_scenario as scenario
from crsaet.allocation.cases import make_knowledge as knowledge
from crsaet.allocation.cases import make_tracks as tracks
from crsaet.allocation.cases import random_case
from crsaet.allocation.utility import UtilityModel
from crsaet.config import AllocationConfig, DhbaConfig

seeds = st.integers(min_value=0, max_value=2**32 - 1)


def global_hungarian(u: np.ndarray, n_max: int, rho: float) -> np.ndarray:
    """Reference: one assignment over the whole fleet, the k-th copy of each target worth
    rho (1 - k / n_max) more (Eq. 31's load term)."""
    n, t = u.shape
    value = (u[:, :, None] + rho * (1 - np.arange(n_max) / n_max)).reshape(n, t * n_max)
    rows, cols = linear_sum_assignment(value, maximize=True)
    out = np.full(n, -1)
    out[rows] = cols // n_max
    return out


@settings(max_examples=200, deadline=None)
@given(seed=seeds, n=st.integers(1, 9), t=st.integers(1, 7), n_max=st.integers(1, 3))
def test_complete_graph_equals_the_global_hungarian_assignment(
    seed: int, n: int, t: int, n_max: int
) -> None:
    know, tr = random_case(np.random.default_rng(seed), n, t, comm_radius=None)
    cfg = AllocationConfig(kind="dhba", n_max=n_max)
    a = Dhba(cfg, scenario(n, t)).allocate(know, tr)
    base = UtilityModel.build(cfg, know, tr, math.pi / 4).base
    np.testing.assert_array_equal(a.target, global_hungarian(base, n_max, cfg.rho))
    assert (a.target >= 0).sum() == min(n, t * n_max)


def test_isolated_uavs_each_take_their_own_best_target() -> None:
    poses = np.array([[500.0, 500.0, 0.0], [5500.0, 5500.0, 0.0]])
    est = np.broadcast_to(np.array([[800.0, 500.0], [5000.0, 5500.0]]), (2, 2, 2)).copy()
    # without communication each UAV solves alone: both pick their nearest target
    alone = knowledge(poses, comm_radius=100.0, n_targets=2)
    a = Dhba(AllocationConfig(n_max=1), scenario(2, 2)).allocate(alone, tracks(est))
    assert a.target.tolist() == [0, 1]
    # UAV 1 estimates target 0 next to itself: alone it takes target 0 too (a conflict
    # that only the global view avoids)
    est[1, 0] = [5400.0, 5500.0]
    b = Dhba(AllocationConfig(n_max=1), scenario(2, 2)).allocate(alone, tracks(est))
    assert b.target.tolist() == [0, 0]


def test_neighbourhood_solution_is_kept_row_by_row() -> None:
    """A chain 0 - 1 - 2: UAV 0 and UAV 2 see different sub-problems."""
    poses = np.array([[0.0, 0.0, 0.0], [1500.0, 0.0, 0.0], [3000.0, 0.0, 0.0]])
    est = np.broadcast_to(np.array([[100.0, 0.0], [2900.0, 0.0]]), (3, 2, 2)).copy()
    know = knowledge(poses, comm_radius=2000.0, n_targets=2)
    a = Dhba(AllocationConfig(n_max=1), scenario(3, 2)).allocate(know, tracks(est))
    assert a.target[0] == 0 and a.target[2] == 1
    np.testing.assert_array_equal(a.goal[0], est[0, 0])


@settings(max_examples=150, deadline=None)
@given(
    seed=seeds,
    n=st.integers(1, 9),
    t=st.integers(1, 6),
    n_max=st.integers(1, 3),
    load=st.booleans(),
)
def test_inactive_uavs_and_invalid_tracks_never_assigned(
    seed: int, n: int, t: int, n_max: int, load: bool
) -> None:
    know, tr = random_case(np.random.default_rng(seed), n, t, p_inactive=0.3, p_invalid=0.3)
    cfg = AllocationConfig(n_max=n_max, dhba=DhbaConfig(load_term=load))
    a = Dhba(cfg, scenario(n, t)).allocate(know, tr)
    ok = a.target >= 0
    assert (a.target[~know.active] == -1).all()
    assert tr.valid[np.flatnonzero(ok), a.target[ok]].all()
    np.testing.assert_array_equal(a.goal[ok], tr.position[np.flatnonzero(ok), a.target[ok]])
    # every local problem respects n_max, so each UAV's own neighbourhood (itself and
    # the neighbours that solved the same problem) holds at most n_max per target
    # whenever the neighbourhood is a clique; on a complete graph this is global
    if know.neighbours[np.ix_(know.active, know.active)].sum() == know.active.sum() * (
        know.active.sum() - 1
    ):
        assert np.bincount(a.target[ok], minlength=t).max(initial=0) <= n_max
