"""The separation guarantee (planning/separation.py, planning/guarding.py).

Random fleets are thrown at each other in small closed-loop missions (head-on, crossing,
overtaking, converging on one target, near zones and borders, with message loss) under
every planner that flies UAVs; the executed paths, sampled every 7.8 m of flight, must keep
D_safe (and so D_safe / 2, the issue's bound) whenever the fleet starts on separated loiter
circles, which is the guarantee's precondition.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from crsaet.config import Scenario, scenario_from_dict
from crsaet.planning.guarding import guard_fleet
from crsaet.planning.safety import Kinematics
from crsaet.planning.separation import (
    SeparationGuard,
    initial_directions,
    segment_origin_distance,
)
from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method
from crsaet.world import world as world_module

SIZE = 3000.0
D_SAFE = 100.0


def scenario(
    uavs: list[tuple[float, float, float]],
    target: tuple[float, float],
    zones: list[tuple[float, float, float]] | None = None,
    loss: float = 0.0,
    steps: int = 20,
    **extra: Any,
) -> Scenario:
    data: dict[str, Any] = {
        "name": "separation-test",
        "max_steps": steps,
        "area": {"size": [SIZE, SIZE], "cells": [50, 50]},
        "uavs": [{"position": [x, y], "heading": h} for x, y, h in uavs],
        "targets": [{"position": list(target), "speed": 0.0}],
        "no_fly_zones": [
            {"center": [x, y], "radius": r, "margin": 150.0} for x, y, r in zones or []
        ],
        "comms": {"loss_rate": loss},
        # weak sensor: the target is not confirmed within the test, the UAVs keep converging
        "uav": {"detection_prob": 0.51, "false_alarm_prob": 0.49},
        **extra,
    }
    return scenario_from_dict(data)


def poses_around(
    rng: np.random.Generator, centre: NDArray[np.float64], spread: float, n: int
) -> NDArray[np.float64]:
    """``(n, 3)`` poses within ``spread`` [m] of ``centre`` (per axis), random headings."""
    return np.stack(
        [
            centre[0] + rng.uniform(-spread, spread, n),
            centre[1] + rng.uniform(-spread, spread, n),
            rng.uniform(-np.pi, np.pi, n),
        ],
        axis=-1,
    )


def guard_of(sc: Scenario) -> SeparationGuard:
    kin = Kinematics.build(sc, 16)
    return SeparationGuard(sc, kin.model, kin.loiter, 16)


def starts_separated(sc: Scenario) -> bool:
    """The precondition: the first committed circles are D_safe apart (and zone-viable)."""
    kin = Kinematics.build(sc, 16)
    g = SeparationGuard(sc, kin.model, kin.loiter, 16)
    poses = np.array([[u.position[0], u.position[1], u.heading] for u in sc.uavs])
    zc = kin.guard.circle_clearance(poses)
    d = initial_directions(kin.loiter, poses, np.ones(len(poses), bool), g.circle, g.distance, zc)
    cx, cy = kin.loiter.world_centers(poses[:, 0], poses[:, 1], poses[:, 2])
    c = np.stack([cx, cy], axis=-1)[d, np.arange(len(poses))]
    gap = np.linalg.norm(c[:, None] - c[None], axis=-1) + np.eye(len(poses)) * 1e9
    viable = zc[d, np.arange(len(poses))] >= 0.0
    return bool(gap.min() - 2.0 * g.circle - g.distance >= 0.0 and viable.all())


# Adversarial planners: every UAV is sent to the one target and nothing else pulls it away
# (no coverage reward, no soft repulsion C2), so only the guarantee keeps them apart.
ATTRACT: dict[str, Any] = {
    "allocation": {"kind": "imraa", "n_max": 5},
    "planner": {"weights": {"w1": 0.0, "w2": 0.0, "w4": 0.0, "w_assign": 1000.0}},
}
SMALL_SWARM = {"pso": {"particles": 8, "iterations": 10}}
METHODS = {
    "dcrto": get_method("dcrto", {**ATTRACT, "planner": {**ATTRACT["planner"], **SMALL_SWARM}}),
    "greedy": get_method("greedy", ATTRACT),
    "sweep": get_method("sweep"),
}


def fly(sc: Scenario, method: str, seed: int = 0, guard: bool = True) -> Any:
    m = METHODS[method]
    if not guard:
        m = m.with_overrides({"planner": {"safety": {"separation_guard": False}}})
    return Mission(sc, m, seed, record=False).run()


def assert_guaranteed(res: Any) -> None:
    assert res.min_separation_m is None or res.min_separation_m >= D_SAFE / 2
    # Stronger, from the precondition: no instant below D_safe, never outside the proof.
    assert res.separation_violations == 0
    assert res.separation_unsafe_steps == 0
    assert res.min_separation_m is None or res.min_separation_m >= D_SAFE
    assert res.nfz_entries == 0 and res.unsafe_steps == 0


def _pose(x: float, y: float, h: float) -> tuple[float, float, float]:
    return (x, y, math.remainder(h, 2 * math.pi))


# --------------------------------------------------------------------------- geometry
def test_segment_origin_distance_is_the_closest_point_of_the_segment() -> None:
    a = np.array([[-10.0, 5.0], [3.0, 4.0], [1.0, 1.0]])
    b = np.array([[10.0, 5.0], [6.0, 8.0], [1.0, 1.0]])
    assert segment_origin_distance(a, b) == pytest.approx([5.0, 5.0, math.sqrt(2.0)])


def test_metric_samples_the_paths_at_most_every_10_m() -> None:
    sc = scenario([(500.0, 500.0, 0.0)], (1500.0, 1500.0))
    assert sc.step_distance / world_module.PATH_SAMPLES <= 10.0


def test_ranges_follow_from_the_kinematics_and_cover_the_default_comm_radius() -> None:
    sc = scenario([(500.0, 500.0, 0.0)], (1500.0, 1500.0))
    g = guard_of(sc)
    # step 125 m + loiter centre 155 m + loiter radius 162 m (+1 m margin)
    assert g.reach == pytest.approx(125.0 + 155.2 + 162.1 + 1.0, abs=0.2)
    assert g.conflict_range == pytest.approx(2 * g.reach + D_SAFE + 1.0)
    assert g.notify_range == pytest.approx(g.conflict_range + 250.0)
    assert g.assumption_holds  # R_comm = 2000 m
    small = scenario([(500.0, 500.0, 0.0)], (1500.0, 1500.0), uav={"comm_radius": 900.0})
    assert not guard_of(small).assumption_holds


def test_head_on_plans_conflict_and_the_fallback_circles_do_not() -> None:
    # two UAVs 300 m apart flying at each other on one line
    sc = scenario([(1000.0, 1500.0, 0.0), (1300.0, 1500.0, math.pi)], (1150.0, 1500.0))
    g = guard_of(sc)
    poses = np.array([[1000.0, 1500.0, 0.0], [1300.0, 1500.0, math.pi]])
    nb = ~np.eye(2, dtype=bool)
    rnd = g.begin(poses, np.ones(2, bool), nb)
    straight = rnd.clearance(0, np.array([0.0]))
    assert straight[:, 0].max() < 0.0  # a straight step: both circles overlap the other's
    fallback = rnd.clearance(0, np.array([rnd.fallback_command(0)]))
    assert fallback[g.direction[0], 0] >= 0.0


def test_a_guard_reset_takes_the_first_circles_of_the_poses_it_begins_from() -> None:
    # a reset guard begun again: the circles of those poses, whether they are the poses it
    # began from before (remembered) or others (found again), never the ones before
    sc = resolve("scenario1")
    g = guard_of(sc)
    rng = np.random.default_rng(4)
    n = sc.n_uavs
    links = ~np.eye(n, dtype=bool)
    cases = []
    for _ in range(3):
        poses = np.column_stack(
            [rng.uniform(0.0, 900.0, (n, 2)), rng.uniform(-math.pi, math.pi, n)]
        )
        cases.append((poses, rng.random(n) < 0.8))
    for poses, active in [*cases, cases[0], cases[0], cases[2]]:
        g.reset()
        g.begin(poses, active, links)
        want = initial_directions(g.loiter, poses, active, g.circle, g.distance)
        assert g.direction is not None and np.array_equal(g.direction, want)
        g.direction[:] = 1 - g.direction  # commitments change; the remembered ones do not
    assert (
        len({tuple(initial_directions(g.loiter, p, a, g.circle, g.distance)) for p, a in cases}) > 1
    )


def test_a_plan_that_is_not_delivered_is_not_flown() -> None:
    sc = scenario([(1000.0, 1500.0, 0.0), (1000.0, 2200.0, 0.0)], (1300.0, 1500.0))
    kin = Kinematics.build(sc, 16)
    g = guard_of(sc)
    poses = np.array([[1000.0, 1500.0, 0.0], [1000.0, 2200.0, 0.0]])
    nb = ~np.eye(2, dtype=bool)
    lost = np.array([[True, False], [True, True]])  # UAV 0's message to UAV 1 is lost
    rnd = g.begin(poses, np.ones(2, bool), nb, lost)
    assert not rnd.can_commit(0) and rnd.can_commit(1)
    cands = np.linspace(-kin.max_turn, kin.max_turn, 61)
    dec = rnd.decide(0, kin.guard, cands, -np.abs(cands))  # prefers straight
    assert dec is not None
    assert cands[dec.index] == pytest.approx(rnd.fallback_command(0))


# --------------------------------------------------------------------------- missions
@st.composite
def encounter(draw: st.DrawFn) -> tuple[list[tuple[float, float, float]], tuple[float, float]]:
    """A random encounter around the area's centre."""
    kind = draw(st.sampled_from(["head-on", "crossing", "overtaking", "converging"]))
    c = SIZE / 2
    if kind == "head-on":
        half = draw(st.floats(250.0, 700.0))
        off = draw(st.floats(-150.0, 150.0))
        a = draw(st.floats(-math.pi, math.pi))
        ca, sa = math.cos(a), math.sin(a)
        uavs = [
            _pose(c - half * ca - off * sa, c - half * sa + off * ca, a),
            _pose(c + half * ca, c + half * sa, a + math.pi),
        ]
    elif kind == "crossing":
        r = draw(st.floats(400.0, 900.0))
        a = draw(st.floats(-math.pi, math.pi))
        b = a + draw(st.floats(0.6, 2.6))
        uavs = [
            _pose(c - r * math.cos(a), c - r * math.sin(a), a),
            _pose(c - r * math.cos(b), c - r * math.sin(b), b),
        ]
    elif kind == "overtaking":
        a = draw(st.floats(-math.pi, math.pi))
        gap = draw(st.floats(450.0, 800.0))
        lat = draw(st.floats(-300.0, 300.0))
        skew = draw(st.floats(-0.4, 0.4))
        ca, sa = math.cos(a), math.sin(a)
        uavs = [
            _pose(c, c, a),
            _pose(c - gap * ca - lat * sa, c - gap * sa + lat * ca, a + skew),
        ]
    else:
        n = draw(st.integers(3, 5))
        r = draw(st.floats(600.0, 1200.0))
        a0 = draw(st.floats(-math.pi, math.pi))
        uavs = []
        for k in range(n):
            a = a0 + 2 * math.pi * k / n + draw(st.floats(-0.2, 0.2))
            uavs.append(_pose(c + r * math.cos(a), c + r * math.sin(a), a + math.pi))
    return uavs, (c, c)


SETTINGS = settings(
    max_examples=12,
    deadline=None,
    suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow],
)


@pytest.mark.parametrize("method", ["dcrto", "greedy", "sweep"])
@SETTINGS
@given(enc=encounter(), seed=st.integers(0, 3))
def test_random_encounters_keep_the_separation(method: str, enc: Any, seed: int) -> None:
    uavs, target = enc
    sc = scenario(uavs, target)
    assume(starts_separated(sc))
    assert_guaranteed(fly(sc, method, seed))


@pytest.mark.parametrize("method", ["dcrto", "greedy"])
@SETTINGS
@given(enc=encounter(), loss=st.sampled_from([0.2, 0.5]), seed=st.integers(0, 3))
def test_encounters_with_message_loss_keep_the_separation(
    method: str, enc: Any, loss: float, seed: int
) -> None:
    uavs, target = enc
    sc = scenario(uavs, target, loss=loss)
    assume(starts_separated(sc))
    assert_guaranteed(fly(sc, method, seed))


@pytest.mark.parametrize("method", ["dcrto", "greedy"])
@SETTINGS
@given(
    enc=encounter(),
    zone_r=st.floats(150.0, 400.0),
    shift=st.tuples(st.floats(-300.0, 300.0), st.floats(-300.0, 300.0)),
    seed=st.integers(0, 3),
)
# Found by this test: UAV 0's committed circle cleared the zone by 0.04 m, less than the step
# check's chord allowance, so its own loiter step failed the zone rule (docs/planning.md).
@example(
    enc=(
        [
            (2402.244525200518, 1615.639341794613, -3.0141191157744505),
            (1781.0895835083115, 2365.104783634979, -1.8849555921538759),
            (680.3899319322537, 1894.5338730033004, -0.4486310307179586),
            (842.6068939822732, 871.3093409431266, 0.7630841557179586),
            (1924.9068485519442, 695.716585600166, 2.056830592153876),
        ],
        (1500.0, 1500.0),
    ),
    zone_r=334.0,
    shift=(0.0, 295.5),
    seed=1,
)
def test_encounters_at_a_zone_keep_both_rules(
    method: str, enc: Any, zone_r: float, shift: tuple[float, float], seed: int
) -> None:
    uavs, target = enc
    zone = (SIZE / 2 + shift[0], SIZE / 2 + shift[1], zone_r)
    clear = all(math.dist(u[:2], zone[:2]) > zone_r + 200.0 for u in uavs)
    assume(clear)
    sc = scenario(uavs, target, zones=[zone])
    assume(starts_separated(sc))
    assert_guaranteed(fly(sc, method, seed))


@pytest.mark.parametrize("method", ["dcrto", "greedy", "sweep"])
@SETTINGS
@given(
    corner=st.sampled_from([(0, 0), (1, 0), (0, 1), (1, 1)]),
    n=st.integers(2, 4),
    spread=st.floats(450.0, 700.0),
    seed=st.integers(0, 3),
)
def test_fleets_near_the_border_keep_the_separation(
    method: str, corner: tuple[int, int], n: int, spread: float, seed: int
) -> None:
    # UAVs in a row along one border near a corner, heading out of the area
    x0 = 300.0 if corner[0] == 0 else SIZE - 300.0
    y0 = 250.0 if corner[1] == 0 else SIZE - 250.0
    heading = -math.pi / 2 if corner[1] == 0 else math.pi / 2
    step = spread if corner[0] == 0 else -spread
    uavs = [(x0 + k * step, y0, heading) for k in range(n)]
    sc = scenario(uavs, (x0, y0 + (400.0 if corner[1] == 0 else -400.0)))
    assume(starts_separated(sc))
    assert_guaranteed(fly(sc, method, seed))


def test_a_failed_uav_drops_out_and_the_others_keep_the_separation() -> None:
    c = SIZE / 2
    uavs = [
        (c - 700.0, c, 0.0),
        (c + 700.0, c, math.pi),
        (c, c - 700.0, math.pi / 2),
    ]
    data = scenario(uavs, (c, c)).model_dump(mode="json", exclude_none=True)
    data["uavs"][0]["fails_at"] = 6
    sc = scenario_from_dict(data)
    res = fly(sc, "greedy")
    assert_guaranteed(res)


@pytest.mark.parametrize("method", ["dcrto", "greedy"])
def test_a_converging_fleet_collides_without_the_guarantee_and_not_with_it(method: str) -> None:
    c = SIZE / 2
    uavs = [(c - 500.0, c, 0.0), (c + 500.0, c + 20.0, math.pi), (c, c - 700.0, math.pi / 2)]
    sc = scenario(uavs, (c, c))
    assert starts_separated(sc)
    off = fly(sc, method, guard=False)
    assert off.min_separation_m is not None and off.min_separation_m < D_SAFE / 2
    assert off.separation_violations > 0
    on = fly(sc, method)
    assert_guaranteed(on)
    assert on.separation_interventions > 0


def test_the_guarantee_changes_a_mission_where_soft_c2_passes_a_few_metres() -> None:
    # scenario 1, seed 1005: with the paper's soft C2 alone two UAVs pass 6 m apart
    sc = resolve("scenario1").model_copy(update={"max_steps": 60})
    soft = Mission(
        sc,
        get_method("crs-aet+", {"planner": {"safety": {"separation_guard": False}}}),
        1005,
        record=False,
    ).run()
    hard = Mission(sc, get_method("crs-aet+"), 1005, record=False).run()
    assert soft.min_separation_m is not None and soft.min_separation_m < D_SAFE / 2
    assert soft.separation_violations > 0 and soft.separation_interventions == 0
    assert_guaranteed(hard)
    assert hard.separation_interventions > 0


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(1, 9),
    seed=st.integers(0, 2**31 - 1),
)
def test_a_fleets_committed_plans_are_the_paths_of_its_commands_sampled_alone(
    n: int, seed: int
) -> None:
    # The round samples the preferred commands in one batch and commits the rows its checks
    # sampled; each committed plan must be exactly the plan of its command computed alone.
    rng = np.random.default_rng(seed)
    poses = np.stack(
        [rng.uniform(500, 2500, n), rng.uniform(500, 2500, n), rng.uniform(-np.pi, np.pi, n)],
        axis=-1,
    )
    # the fleet's parameters and a zone; the round is opened at the random poses
    sc = scenario(
        [(500.0, 500.0, 0.0), (2500.0, 500.0, 0.0)], (1500.0, 1500.0), [(1500.0, 2800.0, 120.0)]
    )
    kin = Kinematics.build(sc, 16)
    g = guard_of(sc)
    active = rng.random(n) < 0.9
    rnd = g.begin(poses, active, ~np.eye(n, dtype=bool), None, kin.guard)
    uavs = np.flatnonzero(active)
    preferred = rng.uniform(-kin.max_turn, kin.max_turn, uavs.size)
    cands = np.linspace(-kin.max_turn, kin.max_turn, 9)
    choice = guard_fleet(
        rnd,
        kin.guard,
        uavs,
        preferred,
        np.zeros(uavs.size),
        cands,
        lambda r, c: -np.abs(c - preferred[r]),
    )
    assert g.direction is not None
    for r, i in enumerate(uavs.tolist()):
        path, centres = g.paths(poses[i : i + 1], choice.commands[r : r + 1])
        assert np.array_equal(rnd.step[i], path[0])
        assert np.array_equal(rnd.centre[i], centres[g.direction[i], 0])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(1, 8),
    spread=st.sampled_from([300.0, 800.0, 2000.0]),
    loss=st.sampled_from([0.0, 0.3]),
    seed=st.integers(0, 2**31 - 1),
)
def test_the_single_candidate_decision_equals_the_array_form(
    n: int, spread: float, loss: float, seed: int
) -> None:
    # decide() takes a scalar path for one candidate without a fallback; the array form
    # (any number of candidates) is the reference. Two rounds opened alike decide the
    # fleet in id order, one by each form, and must agree at every UAV and in every
    # committed plan (crowded fleets, a zone in reach, lost plan messages).
    rng = np.random.default_rng(seed)
    poses = poses_around(rng, rng.uniform(1000.0, 2000.0, 2), spread, n)
    sc = scenario(
        [(500.0, 500.0, 0.0), (2500.0, 500.0, 0.0)], (1500.0, 1500.0), [(1500.0, 1500.0, 150.0)]
    )
    kin = Kinematics.build(sc, 16)
    active = rng.random(n) < 0.9
    links = ~np.eye(n, dtype=bool) & (rng.random((n, n)) < 0.9)
    delivered = None if loss == 0.0 else rng.random((n, n)) >= loss
    fast_guard, ref_guard = guard_of(sc), guard_of(sc)
    fast = fast_guard.begin(poses, active, links, delivered, kin.guard)
    ref = ref_guard.begin(poses, active, links, delivered, kin.guard)
    uavs = np.flatnonzero(active)
    preferred = rng.uniform(-kin.max_turn, kin.max_turn, uavs.size)
    fast.prime(uavs, preferred)
    ref.prime(uavs, preferred)
    cands = np.linspace(-kin.max_turn, kin.max_turn, 9)
    if uavs.size:  # the fallback command itself, as a planner may prefer it
        preferred[0] = fast.fallback_command(int(uavs[0]))
    for r, i in enumerate(uavs.tolist()):
        one, value = preferred[r : r + 1], np.zeros(1)
        got = fast.decide(i, kin.guard, one, value, final=False)
        want = ref._decide_arrays(i, kin.guard, one, value, final=False)
        assert got == want
        if got is None:
            vals = -np.abs(cands - preferred[r])
            assert fast.decide(i, kin.guard, cands, vals) == ref.decide(i, kin.guard, cands, vals)
    assert np.array_equal(fast.step, ref.step)
    assert np.array_equal(fast.centre, ref.centre)
    assert np.array_equal(fast_guard.direction, ref_guard.direction)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(1, 9),
    spread=st.sampled_from([250.0, 500.0, 1500.0, 6000.0]),
    link=st.sampled_from([0.5, 1.0]),
    loss=st.sampled_from([0.0, 0.3]),
    seed=st.integers(0, 2**31 - 1),
    kernels=st.booleans(),
)
def test_the_fleet_round_equals_deciding_every_uav_in_id_order(
    n: int, spread: float, link: float, loss: float, seed: int, kernels: bool
) -> None:
    check_fleet_round(n, spread, link, loss, seed, kernels)


@pytest.mark.parametrize("spread", [250.0, 1500.0])
@pytest.mark.parametrize("offset", [0.0, 600.0])
def test_the_compiled_round_decides_crowded_fleets_with_lost_plans_as_numpy(
    offset: float, spread: float
) -> None:
    # the compiled round's rarer branches, in crowded fleets: plans that cannot be
    # delivered (only the held circle's fallback may pass), and steps or circles that fail
    # the zone rule (the fleet around the zone, or at its edge). At 250 m every preferred
    # command checked against a neighbour fails (the round goes back to Python); at 1500 m
    # a third pass in the compiled round: both must happen over the seeds.
    checked = [check_fleet_round(8, spread, 1.0, 0.3, s, True, offset) for s in range(16)]
    passed, failed = (sum(c[k] for c in checked) for k in (0, 1))
    assert failed > 0
    if spread > 250.0:
        assert passed > 0


def check_fleet_round(
    n: int,
    spread: float,
    link: float,
    loss: float,
    seed: int,
    kernels: bool,
    offset: float = 0.0,
) -> tuple[int, int]:
    # guard_fleet() commits the UAVs nothing can hinder in one go and decides the others'
    # preferred commands in one compiled call (kernels) or one by one; the reference, by
    # numpy, decides every UAV in id order. Choices, committed plans and circles must be
    # the same (sparse and crowded fleets, one-way links, lost plan messages, a zone, the
    # fallback command preferred).
    rng = np.random.default_rng(seed)
    poses = poses_around(rng, np.array([3000.0, 3000.0 + offset]), spread, n)
    sc = scenario(
        [(500.0, 500.0, 0.0), (2500.0, 500.0, 0.0)], (1500.0, 1500.0), [(3000.0, 3000.0, 200.0)]
    )
    kin = Kinematics.build(sc, 16)
    active = rng.random(n) < 0.9
    links = ~np.eye(n, dtype=bool) & (rng.random((n, n)) < link)
    delivered = None if loss == 0.0 else rng.random((n, n)) >= loss
    uavs = np.flatnonzero(active)
    preferred = rng.uniform(-kin.max_turn, kin.max_turn, uavs.size)
    cands = np.linspace(-kin.max_turn, kin.max_turn, 9)
    fleet_guard = SeparationGuard(sc, kin.model, kin.loiter, 16, kernels=kernels)
    ref_guard = SeparationGuard(sc, kin.model, kin.loiter, 16, kernels=False)
    fleet_guard.begin(poses, active, links, delivered, kin.guard)
    if uavs.size:  # a UAV that prefers its own fallback (a planner may)
        k = int(rng.integers(uavs.size))
        assert fleet_guard.direction is not None
        preferred[k] = kin.loiter.commands[fleet_guard.direction[uavs[k]]]

    def values_of(r: int, c: np.ndarray) -> np.ndarray:
        return np.asarray(-np.abs(c - preferred[r]))

    seen: dict[str, list[tuple[int, np.ndarray]]] = {"fleet": [], "ref": []}

    def logged(rnd: Any, key: str) -> Any:
        # every margin a UAV's check computes, to compare what each UAV saw of the others
        inner = rnd.margins

        def margins(i: int, commands: np.ndarray) -> Any:
            out = inner(i, commands)
            seen[key].append((i, out[0].copy()))
            return out

        rnd.margins = margins
        return rnd

    fleet_guard.reset()
    fleet = logged(fleet_guard.begin(poses, active, links, delivered, kin.guard), "fleet")
    choice = guard_fleet(fleet, kin.guard, uavs, preferred, np.zeros(uavs.size), cands, values_of)
    ref = logged(ref_guard.begin(poses, active, links, delivered, kin.guard), "ref")
    ref.prime(uavs, preferred.copy())
    passed = failed = 0  # preferred commands checked against a neighbour's plan
    for r, i in enumerate(uavs.tolist()):
        first = ref.decide(i, kin.guard, preferred[r : r + 1], np.zeros(1), final=False)
        if ref.near[i].any():
            passed += first is not None
            failed += first is None
        if first is None:
            dec = ref.decide(i, kin.guard, cands, values_of(r, cands))
            assert dec is not None
            assert choice.candidate[r] == dec.index
            assert choice.zone_unsafe[r] == dec.zone_unsafe
            assert choice.separation_unsafe[r] == dec.separation_unsafe
            clear, viable = kin.guard.assess(poses[i : i + 1], preferred[r : r + 1])
            passes_zones = clear[0] >= 0.0 and viable[0] >= 0.0
            assert choice.gave_way[r] == (choice.commands[r] != preferred[r] and passes_zones)
        else:
            assert choice.candidate[r] == -1 and not choice.gave_way[r]
        assert choice.commands[r] == (preferred[r] if first is not None else cands[dec.index])
    if not kernels:  # decided one by one: the same checks in the same order
        assert [i for i, _ in seen["fleet"]] == [i for i, _ in seen["ref"]]
        for (_, a), (_, b) in zip(seen["fleet"], seen["ref"], strict=True):
            assert np.array_equal(a, b)
    assert np.array_equal(fleet.step, ref.step)
    assert np.array_equal(fleet.centre, ref.centre)
    assert np.array_equal(fleet_guard.direction, ref_guard.direction)
    return passed, failed


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(2, 9),
    spread=st.sampled_from([150.0, 400.0, 1200.0]),
    m=st.sampled_from([1, 2, 9]),
    seed=st.integers(0, 2**31 - 1),
)
def test_the_compiled_margins_equal_numpys(n: int, spread: float, m: int, seed: int) -> None:
    # SeparationGuard(kernels=True) computes the plan margins by a compiled loop and the
    # step paths by the step model's kernels; numpy's array form is the reference: the
    # same bits for every UAV and candidate, against
    # committed plans that are fallbacks and plans committed this round, and the same
    # fleet round (choices, plans, circles).
    rng = np.random.default_rng(seed)
    poses = poses_around(rng, np.array([3000.0, 3000.0]), spread, n)
    sc = scenario([(500.0, 500.0, 0.0), (2500.0, 500.0, 0.0)], (1500.0, 1500.0))
    kin = Kinematics.build(sc, 16)
    active = rng.random(n) < 0.9
    links = ~np.eye(n, dtype=bool) & (rng.random((n, n)) < 0.8)
    kin_c = SeparationGuard(sc, kin.model, kin.loiter, 16, kernels=True)
    kin_n = SeparationGuard(sc, kin.model, kin.loiter, 16, kernels=False)
    assert kin_c._margins is not None and kin_n._margins is None
    fast = kin_c.begin(poses, active, links, None, kin.guard)
    ref = kin_n.begin(poses, active, links, None, kin.guard)
    for i in range(n):
        cands = rng.uniform(-kin.max_turn, kin.max_turn, m)
        a, b = fast.margins(i, cands), ref.margins(i, cands)
        for x, y in zip(a, b, strict=True):
            assert x.shape == y.shape
            assert np.array_equal(x.view(np.uint64), y.view(np.uint64))
        if active[i] and rng.random() < 0.5:  # later UAVs check against this plan
            c, d = float(cands[0]), int(rng.integers(2))
            fast.commit(i, c, d)
            ref.commit(i, c, d)
    uavs = np.flatnonzero(active)
    preferred = rng.uniform(-kin.max_turn, kin.max_turn, uavs.size)
    cands = np.linspace(-kin.max_turn, kin.max_turn, 9)

    def values_of(r: int, c: np.ndarray) -> np.ndarray:
        return np.asarray(-np.abs(c - preferred[r]))

    kin_c.reset()
    kin_n.reset()
    got = guard_fleet(
        kin_c.begin(poses, active, links, None, kin.guard),
        kin.guard, uavs, preferred, np.zeros(uavs.size), cands, values_of,
    )  # fmt: skip
    want = guard_fleet(
        kin_n.begin(poses, active, links, None, kin.guard),
        kin.guard, uavs, preferred, np.zeros(uavs.size), cands, values_of,
    )  # fmt: skip
    assert np.array_equal(got.commands, want.commands)
    assert np.array_equal(got.candidate, want.candidate)
    assert np.array_equal(got.gave_way, want.gave_way)
    assert np.array_equal(kin_c.direction, kin_n.direction)


def test_a_last_resort_equal_to_the_preferred_command_is_no_give_way() -> None:
    # Two UAVs 40 m apart: no plan of either is proven clear (the assumptions are broken),
    # so each takes its last resort. Asked for that very command, a UAV flies it unsafe,
    # but it did not give way: the separation-interventions metric must not count it.
    sc = scenario([(1000.0, 1000.0, 0.0), (1000.0, 1500.0, 0.0)], (2500.0, 2500.0))
    kin = Kinematics.build(sc, 16)
    g = guard_of(sc)
    poses = np.array([[1000.0, 1000.0, 0.0], [1000.0, 1040.0, 0.0]])
    cands = np.linspace(-kin.max_turn, kin.max_turn, 9)

    def fly(preferred: NDArray[np.float64]) -> Any:
        g.reset()
        rnd = g.begin(poses, np.ones(2, dtype=bool), ~np.eye(2, dtype=bool), None, kin.guard)
        return guard_fleet(
            rnd, kin.guard, np.arange(2), preferred, np.zeros(2), cands,
            lambda r, c: -np.abs(c - preferred[r]),
        )  # fmt: skip

    other = fly(np.array([0.0123, -0.0123]))  # commands that are not candidates
    assert other.separation_unsafe.all() and other.gave_way.all()
    last = other.commands.copy()
    own = fly(last)
    assert np.array_equal(own.commands, last) and own.separation_unsafe.all()
    assert not own.gave_way.any()


@pytest.mark.parametrize("lost", [False, True])
def test_a_uav_whose_held_plan_fails_and_whose_message_is_lost_flies_unsafe(
    lost: bool,
) -> None:
    # UAV 0 holds its left circle, whose loiter plan comes within D_safe of UAV 1's plan
    # 350 m north; its right circle is clear. Delivered, its new plan is proven separate and
    # known to UAV 1: a safe give-way. Lost, it may only keep the held plan, which fails:
    # whatever it flies instead, UAV 1 plans against the old one, so the step is unsafe.
    sc = scenario([(1000.0, 1500.0, 0.0), (1000.0, 1850.0, 0.0)], (2500.0, 2500.0))
    kin = Kinematics.build(sc, 16)
    g = guard_of(sc)
    poses = np.array([[1000.0, 1500.0, 0.0], [1000.0, 1850.0, 0.0]])
    delivered = np.array([[True, not lost], [True, True]])
    rnd = g.begin(poses, np.ones(2, bool), ~np.eye(2, dtype=bool), delivered, kin.guard)
    assert g.direction is not None and g.direction[0] == 0
    held = rnd.fallback_command(0)
    sep = rnd.clearance(0, np.array([held]))[:, 0]
    assert sep[0] < 0.0 <= sep[1]  # the held circle fails, the other passes
    assert rnd.can_commit(0) is not lost
    cands = np.linspace(-kin.max_turn, kin.max_turn, 9)
    assert np.isclose(cands, held, atol=1e-12).any()
    dec = rnd.decide(0, kin.guard, cands, -np.abs(cands - held))  # prefers its fallback
    assert dec is not None
    assert (dec.direction, bool(np.isclose(cands[dec.index], held))) != (0, True)
    assert dec.separation_unsafe is lost and not dec.zone_unsafe


@pytest.mark.parametrize("lost", [False, True])
def test_a_last_resort_its_neighbours_do_not_know_is_unsafe(lost: bool) -> None:
    # UAV 0 starts 5 m outside a zone's R_w of scenario 1, heading at its centre: no
    # candidate passes the zone rule, and its last resort (a full right turn onto its right
    # circle) is not its held plan (the left circle). UAV 1 flies clear of it. Delivered,
    # the plan is known and separate; lost, UAV 1 plans against the held one: unsafe.
    d = resolve("scenario1").model_dump()
    d["method"] = None
    poses = np.array([[1600.0, 3695.0, math.pi / 2], [2300.0, 3300.0, 0.0]])
    d["uavs"] = [{"position": p[:2].tolist(), "heading": float(p[2])} for p in poses]
    sc = Scenario.model_validate(d)
    kin = Kinematics.build(sc, 16)
    g = guard_of(sc)
    delivered = np.array([[True, not lost], [True, True]])
    rnd = g.begin(poses, np.ones(2, bool), ~np.eye(2, dtype=bool), delivered, kin.guard)
    assert g.direction is not None and g.direction[0] == 0 and rnd.near[0, 1]
    cands = np.linspace(-kin.max_turn, kin.max_turn, 9)
    dec = rnd.decide(0, kin.guard, cands, -np.abs(cands))
    assert dec is not None and dec.zone_unsafe
    assert dec.direction == 1 and cands[dec.index] == -kin.max_turn  # not the held plan
    assert rnd.clearance(0, cands[dec.index : dec.index + 1])[1, 0] > 0.0
    assert dec.separation_unsafe is lost
