"""Oracle reference and the empty allocator (SPEC §6)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from crsaet.allocation import Imraa, NoAllocation, Oracle, make_allocator, truth_tracks
from crsaet.allocation.cases import counts_scenario as scenario
from crsaet.allocation.cases import make_knowledge as knowledge
from crsaet.allocation.cases import random_case
from crsaet.config import AllocationConfig, AllocatorKind, Scenario

seeds = st.integers(min_value=0, max_value=2**32 - 1)


def test_truth_tracks_give_every_uav_the_visible_truth() -> None:
    pos = np.array([[100.0, 200.0], [300.0, 400.0], [500.0, 600.0]])
    tr = truth_tracks(
        pos,
        np.array([0.1, 0.2, 0.3]),
        np.array([8.0, 5.0, 0.0]),
        np.array([True, False, True]),
        n_uavs=4,
    )
    assert tr.position.shape == (4, 3, 2) and tr.valid.shape == (4, 3)
    np.testing.assert_array_equal(tr.position[:, 0], np.tile(pos[0], (4, 1)))
    assert np.isnan(tr.position[:, 1]).all() and not tr.valid[:, 1].any()
    np.testing.assert_array_equal(tr.heading[3], [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(tr.speed[0], [8.0, 5.0, 0.0])


@settings(max_examples=100, deadline=None)
@given(seed=seeds, n=st.integers(1, 8), t=st.integers(1, 6))
def test_oracle_reads_the_truth_only_through_the_passed_tracks(seed: int, n: int, t: int) -> None:
    rng = np.random.default_rng(seed)
    know, _ = random_case(rng, n, t, p_inactive=0.2)
    truth = rng.uniform(0, 6000, (t, 2))
    visible = rng.random(t) < 0.7
    tr = truth_tracks(truth, np.zeros(t), np.full(t, 8.0), visible, n)
    cfg = AllocationConfig(kind="oracle")
    a = Oracle(cfg, scenario(n, t)).allocate(know, tr)
    # two scenarios whose declared target positions differ give the same answer: the
    # oracle never looks at the scenario's targets, only at the tracks it is passed
    other = Scenario.model_validate(
        {
            "uavs": [{"position": [50.0, 50.0]}] * n,
            "targets": [
                {"position": [float(x), float(y)]} for x, y in rng.uniform(0, 6000, (t, 2))
            ],
        }
    )
    b = Oracle(cfg, other).allocate(know, tr)
    np.testing.assert_array_equal(a.target, b.target)
    # ... it is exactly IMRAA on those tracks
    np.testing.assert_array_equal(a.target, Imraa(cfg, scenario(n, t)).allocate(know, tr).target)
    ok = a.target >= 0
    np.testing.assert_array_equal(a.goal[ok], truth[a.target[ok]])
    assert visible[a.target[ok]].all()
    assert (a.target[~know.active] == -1).all()


def test_oracle_is_marked_as_a_reference() -> None:
    sc = scenario(2, 2)
    assert Oracle(AllocationConfig(), sc).reference is True
    assert Imraa(AllocationConfig(), sc).reference is False


def test_no_allocation_assigns_nobody() -> None:
    know, tr = random_case(np.random.default_rng(0), 5, 3)
    a = NoAllocation(AllocationConfig(kind="none"), scenario(5, 3)).allocate(know, tr)
    assert (a.target == -1).all() and np.isnan(a.goal).all()
    assert a.utility.shape == (5, 3) and a.rounds == 0


def test_factory_builds_each_kind() -> None:
    sc = scenario(3, 2)
    names = {k: make_allocator(AllocationConfig(kind=k), sc).name for k in AllocatorKind}
    assert names == {
        AllocatorKind.NONE: "none",
        AllocatorKind.IMRAA: "imraa",
        AllocatorKind.DHBA: "dhba",
        AllocatorKind.ORACLE: "oracle",
    }
    know = knowledge(np.zeros((3, 3)), n_targets=2)
    for k in AllocatorKind:
        a = make_allocator(AllocationConfig(kind=k), sc).allocate(
            know,
            truth_tracks(
                np.array([[10.0, 0.0], [0.0, 10.0]]), np.zeros(2), np.zeros(2), np.ones(2, bool), 3
            ),
        )
        assert a.target.shape == (3,)
