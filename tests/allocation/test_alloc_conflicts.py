"""The assignment-conflict metric (Fig. 16; docs/allocation.md)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from crsaet.allocation import Assignment, Dhba, Imraa, conflict_terms, count_conflicts
from crsaet.allocation.cases import counts_scenario as scenario
from crsaet.allocation.cases import make_knowledge as knowledge
from crsaet.allocation.cases import random_case
from crsaet.config import AllocationConfig

seeds = st.integers(min_value=0, max_value=2**32 - 1)


def assignment(target: list[int]) -> Assignment:
    t = np.array(target, dtype=np.int64)
    return Assignment(t, np.zeros((t.size, 2)))


def chain(n: int) -> np.ndarray:
    nb = np.zeros((n, n), bool)
    for i in range(n - 1):
        nb[i, i + 1] = nb[i + 1, i] = True
    return nb


def test_counts_neighbour_pairs_and_over_capacity() -> None:
    know = knowledge(np.zeros((4, 3)), neighbours=chain(4), n_targets=3)
    # 0-1 neighbours on target 0: one pair; 2 and 3 on different targets: none
    assert count_conflicts(assignment([0, 0, 1, 2]), know, 2) == 1
    # 0 and 2 share target 0 but are out of range of each other: no conflict
    assert count_conflicts(assignment([0, 1, 0, 2]), know, 2) == 0
    # all four on target 0 (n_max 2): 2 over capacity + 3 chain pairs
    terms = conflict_terms(assignment([0, 0, 0, 0]), know, 2)
    assert (terms.over_capacity, terms.neighbour_pairs, terms.total) == (2, 3, 5)
    # unassigned UAVs never conflict
    assert count_conflicts(assignment([-1, -1, -1, -1]), know, 1) == 0


def test_inactive_uavs_are_ignored() -> None:
    full = np.ones((3, 3), bool) & ~np.eye(3, dtype=bool)
    know = knowledge(
        np.zeros((3, 3)), active=np.array([True, True, False]), neighbours=full, n_targets=1
    )
    # the failed UAV's stale row (target 0) counts for nothing
    assert count_conflicts(assignment([0, -1, 0]), know, 1) == 0
    assert count_conflicts(assignment([0, 0, 0]), know, 1) == 2  # 1 over + 1 pair


@settings(max_examples=100, deadline=None)
@given(seed=seeds, n=st.integers(1, 9), t=st.integers(1, 6))
def test_imraa_never_overfills_dhba_may(seed: int, n: int, t: int) -> None:
    know, tr = random_case(np.random.default_rng(seed), n, t)
    a = Imraa(AllocationConfig(), scenario(n, t)).allocate(know, tr)
    assert conflict_terms(a, know, 2).over_capacity == 0
    d = Dhba(AllocationConfig(), scenario(n, t)).allocate(know, tr)
    assert conflict_terms(d, know, 2).total >= 0


def test_uav_propagation_reduces_conflicts_on_average() -> None:
    """The metric responds to mu, which is what Fig. 16 maps."""
    rng = np.random.default_rng(7)
    cases = [random_case(rng, 7, 4) for _ in range(200)]

    def mean_conflicts(mu: float) -> float:
        al = Imraa(AllocationConfig(mu=mu, nu=0.0), scenario(7, 4))
        return float(np.mean([count_conflicts(al.allocate(k, tr), k, 2) for k, tr in cases]))

    assert mean_conflicts(0.5) < mean_conflicts(0.2) < mean_conflicts(0.0)
