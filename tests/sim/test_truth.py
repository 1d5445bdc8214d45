"""The truth-fed tracker of the oracle reference, and the empty allocator (SPEC §6)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crsaet.allocation import Imraa, NoAllocation, make_allocator
from crsaet.allocation.cases import counts_scenario as scenario
from crsaet.allocation.cases import make_knowledge as knowledge
from crsaet.allocation.cases import random_case
from crsaet.belief.tracks import Tracks
from crsaet.config import AllocationConfig, AllocatorKind, MethodConfig, TrackSource
from crsaet.errors import MethodError
from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission
from crsaet.sim.methods import build_stages, get_method
from crsaet.sim.truth import BeliefTracks, TruthTracker, truth_tracks
from crsaet.world.world import World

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
def test_imraa_on_truth_tracks_pursues_visible_true_positions(seed: int, n: int, t: int) -> None:
    rng = np.random.default_rng(seed)
    know, _ = random_case(rng, n, t, p_inactive=0.2)
    truth = rng.uniform(0, 6000, (t, 2))
    visible = rng.random(t) < 0.7
    tr = truth_tracks(truth, np.zeros(t), np.full(t, 8.0), visible, n)
    a = Imraa(AllocationConfig(), scenario(n, t)).allocate(know, tr)
    ok = a.target >= 0
    np.testing.assert_array_equal(a.goal[ok], truth[a.target[ok]])
    assert visible[a.target[ok]].all()
    assert (a.target[~know.active] == -1).all()


def test_the_truth_fed_tracker_reads_the_world_at_each_call() -> None:
    sc = resolve("scenario1")
    world = World(sc)
    know = knowledge(np.zeros((sc.n_uavs, 3)), n_targets=sc.n_targets)
    feed = TruthTracker(world)
    world.targets.active[:] = True
    believed = Tracks.empty(sc.n_uavs, sc.n_targets)
    assert BeliefTracks().tracks(believed, know) is believed
    first = feed.tracks(believed, know)
    np.testing.assert_array_equal(first.position[0], world.targets.position)
    world.targets.position[0] += 100.0
    world.detected[1] = True
    second = feed.tracks(first, know)
    np.testing.assert_array_equal(second.position[2, 0], world.targets.position[0])
    assert not second.valid[:, 1].any() and second.valid[:, 0].all()


def test_only_the_method_that_chooses_truth_gets_the_truth_fed_tracker() -> None:
    sc = resolve("scenario1")
    world = World(sc)
    oracle = build_stages(get_method("oracle"), sc, world)
    assert isinstance(oracle.allocation_tracks, TruthTracker)
    assert oracle.allocator.name == "imraa"
    for name in ("crs-aet+", "dhba", "sweep"):
        assert isinstance(build_stages(get_method(name), sc, world).allocation_tracks, BeliefTracks)


def test_the_oracle_is_a_reference_that_allocates_on_the_truth() -> None:
    m = get_method("oracle")
    assert m.reference and m.allocation.tracks is TrackSource.TRUTH
    assert m.allocation.kind is AllocatorKind.IMRAA
    res = Mission(resolve("scenario1"), m, 0, record=False, max_steps=3).run()
    assert res.reference


def test_truth_without_reference_and_the_old_oracle_kind_are_errors() -> None:
    with pytest.raises(ValueError, match="only a reference method"):
        MethodConfig.model_validate({"allocation": {"tracks": "truth"}})
    with pytest.raises(MethodError, match="no longer an allocator kind"):
        get_method("crs-aet", {"allocation": {"kind": "oracle"}})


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
