"""IMRAA auction (Eq. 36-37, Algorithm 1; SPEC §6)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment

from crsaet.allocation import Imraa
from crsaet.allocation.cases import counts_scenario as scenario
from crsaet.allocation.cases import make_knowledge as knowledge
from crsaet.allocation.cases import make_tracks as tracks
from crsaet.allocation.cases import random_case
from crsaet.allocation.utility import UtilityModel
from crsaet.config import (
    AllocationConfig,
    AuctionConfig,
    BearingConfig,
    TargetProximityConfig,
)
from crsaet.errors import InvariantError

seeds = st.integers(min_value=0, max_value=2**32 - 1)

configs = st.builds(
    AllocationConfig,
    n_max=st.integers(1, 3),
    mu=st.floats(0.0, 0.5),
    nu=st.floats(0.0, 0.5),
    target_proximity=st.builds(TargetProximityConfig, enabled=st.booleans()),
    bearing=st.builds(BearingConfig, limit=st.booleans()),
    auction=st.builds(AuctionConfig, fill_first=st.booleans(), max_rounds=st.integers(1, 100)),
)


@settings(max_examples=300, deadline=None)
@given(
    seed=seeds,
    n=st.integers(1, 10),
    t=st.integers(1, 8),
    cfg=configs,
    p_inactive=st.sampled_from([0.0, 0.3]),
    p_invalid=st.sampled_from([0.0, 0.3]),
)
def test_capacity_validity_and_goals(
    seed: int, n: int, t: int, cfg: AllocationConfig, p_inactive: float, p_invalid: float
) -> None:
    rng = np.random.default_rng(seed)
    know, tr = random_case(rng, n, t, p_inactive=p_inactive, p_invalid=p_invalid)
    a = Imraa(cfg, scenario(n, t)).allocate(know, tr)
    assigned = a.target >= 0
    # capacity n_max is never exceeded
    assert np.bincount(a.target[assigned], minlength=t).max(initial=0) <= cfg.n_max
    # inactive UAVs and invalid tracks are never assigned
    assert (a.target[~know.active] == -1).all()
    assert tr.valid[np.flatnonzero(assigned), a.target[assigned]].all()
    # the goal is the UAV's own estimate of its target; NaN when unassigned
    np.testing.assert_array_equal(
        a.goal[assigned], tr.position[np.flatnonzero(assigned), a.target[assigned]]
    )
    assert np.isnan(a.goal[~assigned]).all()
    assert 0 <= a.rounds <= cfg.auction.max_rounds
    assert a.utility.shape == a.propagated.shape == (n, t)


@settings(max_examples=300, deadline=None)
@given(
    seed=seeds,
    t=st.integers(1, 7),
    extra=st.integers(0, 5),
    n_max=st.integers(1, 3),
    mu=st.floats(0.0, 0.5),
    nu=st.floats(0.0, 0.5),
    graph=st.booleans(),
)
def test_every_target_gets_a_uav_when_uavs_outnumber_targets(
    seed: int, t: int, extra: int, n_max: int, mu: float, nu: float, graph: bool
) -> None:
    n = t + extra
    know, tr = random_case(np.random.default_rng(seed), n, t)
    cfg = AllocationConfig(
        n_max=n_max, mu=mu, nu=nu, target_proximity=TargetProximityConfig(enabled=graph)
    )
    a = Imraa(cfg, scenario(n, t)).allocate(know, tr)
    counts = np.bincount(a.target[a.target >= 0], minlength=t)
    assert (counts >= 1).all()
    # and every UAV that could still fit somewhere is assigned
    assert (a.target >= 0).sum() == min(n, t * n_max)


def test_literal_capacity_can_leave_a_target_uncovered() -> None:
    """Why ``fill_first`` is the default: with capacity n_max from the first round two
    UAVs near target 0 both take it, and target 1 is left alone."""
    poses = np.array([[1000.0, 1000.0, 0.0], [1100.0, 1000.0, 0.0]])
    est = np.broadcast_to(np.array([[1200.0, 1000.0], [4000.0, 1000.0]]), (2, 2, 2)).copy()
    know = knowledge(poses, neighbours=np.zeros((2, 2), bool), n_targets=2)
    literal = Imraa(
        AllocationConfig(auction=AuctionConfig(fill_first=False), mu=0.0), scenario(2, 2)
    )
    assert literal.allocate(know, tracks(est)).target.tolist() == [0, 0]
    filled = Imraa(AllocationConfig(mu=0.0), scenario(2, 2)).allocate(know, tracks(est))
    assert sorted(filled.target.tolist()) == [0, 1]
    assert filled.target.tolist() == [1, 0]  # UAV 1 is nearer and wins target 0


def total_utility(u: np.ndarray, target: np.ndarray) -> float:
    ok = target >= 0
    return float(u[np.flatnonzero(ok), target[ok]].sum())


def test_imraa_is_within_5_percent_of_the_hungarian_optimum() -> None:
    """mu = nu = 0, n_max = 1, as many UAVs as targets (python-control style bound)."""
    rng = np.random.default_rng(20260301)
    cfg = AllocationConfig(mu=0.0, nu=0.0, n_max=1)
    gaps = []
    for _ in range(500):
        n = int(rng.integers(2, 11))
        know, tr = random_case(rng, n, n)
        a = Imraa(cfg, scenario(n, n)).allocate(know, tr)
        u = UtilityModel.build(cfg, know, tr, math.pi / 4).raw(np.zeros(n, np.int64))
        rows, cols = linear_sum_assignment(u, maximize=True)
        best = float(u[rows, cols].sum())
        assert (a.target >= 0).all()
        gaps.append((best - total_utility(u, a.target)) / best)
    assert min(gaps) >= -1e-12  # never better than the optimum
    assert max(gaps) < 0.05
    assert np.mean(gaps) < 0.01


def test_negative_bids_still_assign_unless_a_minimum_bid_is_set() -> None:
    know, tr = random_case(np.random.default_rng(3), 7, 6)
    a = Imraa(AllocationConfig(), scenario(7, 6)).allocate(know, tr)
    assert np.nanmax(a.propagated) - 0.8 < 0.0  # every bid is negative at price 0.8
    assert (a.target >= 0).all()
    none = Imraa(AllocationConfig(auction=AuctionConfig(min_bid=0.0)), scenario(7, 6)).allocate(
        know, tr
    )
    assert (none.target == -1).all()
    # the uniform price shifts bids but changes no choice
    cheap = Imraa(AllocationConfig(auction=AuctionConfig(price=0.0)), scenario(7, 6)).allocate(
        know, tr
    )
    np.testing.assert_array_equal(cheap.target, a.target)


def test_a_neighbours_interest_pushes_a_uav_to_another_target() -> None:
    """Propagation in action: UAV 1 likes target 0 slightly more than target 1, but its
    neighbour UAV 0 wants target 0 badly; with mu it turns to target 1 at once."""
    poses = np.array([[1000.0, 1000.0, 0.0], [1500.0, 1000.0, 0.0]])
    est = np.broadcast_to(np.array([[1100.0, 1000.0], [2300.0, 1000.0]]), (2, 2, 2)).copy()
    know = knowledge(poses, n_targets=2)
    cfg = AllocationConfig(n_max=2, auction=AuctionConfig(fill_first=False))
    plain = Imraa(cfg.model_copy(update={"mu": 0.0}), scenario(2, 2)).allocate(know, tracks(est))
    assert plain.target.tolist() == [0, 0]
    pushed = Imraa(cfg.model_copy(update={"mu": 0.5}), scenario(2, 2)).allocate(know, tracks(est))
    assert pushed.target.tolist() == [0, 1]
    assert pushed.rounds == 1


def test_max_rounds_caps_the_auction() -> None:
    know, tr = random_case(np.random.default_rng(4), 7, 6)
    one = Imraa(AllocationConfig(auction=AuctionConfig(max_rounds=1)), scenario(7, 6)).allocate(
        know, tr
    )
    assert one.rounds == 1
    assert 1 <= (one.target >= 0).sum() < 7
    full = Imraa(AllocationConfig(), scenario(7, 6)).allocate(know, tr)
    assert full.rounds > 1 and (full.target >= 0).all()


def test_no_valid_track_or_no_active_uav_assigns_nobody() -> None:
    know, tr = random_case(np.random.default_rng(5), 4, 3, p_invalid=1.0)
    assert (Imraa(AllocationConfig(), scenario(4, 3)).allocate(know, tr).target == -1).all()
    know2, tr2 = random_case(np.random.default_rng(5), 4, 3, p_inactive=1.0)
    a = Imraa(AllocationConfig(), scenario(4, 3)).allocate(know2, tr2)
    assert (a.target == -1).all() and a.rounds == 0


def test_mismatched_shapes_fail_early() -> None:
    know, tr = random_case(np.random.default_rng(6), 4, 3)
    with pytest.raises(InvariantError, match="3 targets"):
        Imraa(AllocationConfig(), scenario(4, 5)).allocate(know, tr)
    _, tr5 = random_case(np.random.default_rng(6), 5, 3)
    with pytest.raises(InvariantError, match="for 4 UAVs"):
        Imraa(AllocationConfig(), scenario(4, 3)).allocate(know, tr5)


@settings(max_examples=100, deadline=None)
@given(
    seed=seeds,
    n=st.integers(2, 9),
    t=st.integers(1, 6),
    mu=st.floats(0.0, 0.5),
    nu=st.floats(0.0, 0.5),
)
def test_with_identity_target_graph_nu_only_rescales_mu(
    seed: int, n: int, t: int, mu: float, nu: float
) -> None:
    """U~ = (1 + nu)(U - mu / (1 + nu) P U): with a uniform price no bid order changes."""
    know, tr = random_case(np.random.default_rng(seed), n, t)
    a = Imraa(AllocationConfig(mu=mu, nu=nu), scenario(n, t)).allocate(know, tr)
    b = Imraa(AllocationConfig(mu=mu / (1 + nu), nu=0.0), scenario(n, t)).allocate(know, tr)
    np.testing.assert_array_equal(a.target, b.target)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 8), t=st.integers(1, 6), seed=st.integers(0, 10**6))
def test_heard_scope_equals_the_global_auction_when_everyone_hears_everyone(
    n: int, t: int, seed: int
) -> None:
    know, tr = random_case(np.random.default_rng(seed), n, t, p_inactive=0.2, comm_radius=None)
    glob = Imraa(AllocationConfig(), scenario(n, t))
    heard = Imraa(AllocationConfig(auction=AuctionConfig(scope="heard")), scenario(n, t))
    for _ in range(2):  # and again with the claims heard at the first step
        assert heard.allocate(know, tr).target.tolist() == glob.allocate(know, tr).target.tolist()


def test_heard_scope_assumes_no_bid_beyond_radio_range_and_ages_claims() -> None:
    cfg = AllocationConfig(n_max=1, auction=AuctionConfig(scope="heard", memory=2))
    est = np.array([[[1000.0, 1000.0]], [[1000.0, 1000.0]]])
    near = np.array([[900.0, 1000.0, 0.0], [1100.0, 1000.0, 0.0]])
    far = np.array([[900.0, 1000.0, 0.0], [3000.0, 1000.0, 0.0]])

    def at(step: int, poses: np.ndarray) -> list[int]:
        k = knowledge(poses, comm_radius=500.0, n_targets=1)
        k = type(k)(step, k.poses, k.active, k.neighbours, found=k.found)
        return imraa.allocate(k, tracks(est)).target.tolist()

    # out of range from the start: nothing says the other's bid arrives, both take it
    imraa = Imraa(cfg, scenario(2, 1))
    assert at(0, far) == [0, 0]
    # in range: one target, capacity one, the nearer bidder wins (tie: lower index)
    imraa = Imraa(cfg, scenario(2, 1))
    assert at(0, near) == [0, -1]
    assert at(1, near) == [0, -1]
    # apart: UAV 1 respects the claim it heard at step 1 for auction.memory = 2 steps
    assert at(2, far) == [0, -1]
    assert at(3, far) == [0, -1]
    assert at(4, far) == [0, 0]  # then the claim is stale and ages out
