"""DC-RTO (SPEC §7): optimality against exhaustive search, the hard no-fly-zone guarantee,
warm starts, determinism."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from crsaet.config import PlannerConfig, PlannerWeights, PsoConfig, Scenario
from crsaet.geometry.angles import wrap
from crsaet.planning.dmpc import DcRto, turn_towards
from crsaet.planning.motion import Loiter, PlanningMotion
from crsaet.planning.objective import PlanningObjective
from crsaet.planning.problem import PlanningContext
from crsaet.planning.safety import ZoneGuard, choose_safe
from crsaet.world.uav import StepModel
from crsaet.world.zones import clearance

MakeScenario = Callable[..., Scenario]
MakeContext = Callable[..., PlanningContext]
FAST = PlannerConfig(pso=PsoConfig(particles=8, iterations=12))


def blob(
    sc: Scenario, center: tuple[float, float], sigma: float, peak: float, floor: float = 0.3
) -> np.ndarray:
    g = sc.grid.centers
    d2 = (g[:, 0] - center[0]) ** 2 + (g[:, 1] - center[1]) ** 2
    return floor + (peak - floor) * np.exp(-d2 / (2 * sigma**2))


def grid_search(planner: DcRto, ctx: PlanningContext, levels: int) -> tuple[float, float]:
    """Best and worst objective over a ``levels^P`` grid of heading sequences (UAV 0)."""
    u = np.linspace(-planner.max_turn, planner.max_turn, levels)
    seq = np.stack(np.meshgrid(*[u] * planner.horizon, indexing="ij"), -1).reshape(-1, 3)
    obj = PlanningObjective(planner.problem(ctx, np.array([0])))
    vals = obj(seq[None])[0]
    return float(vals.max()), float(vals.min())


@pytest.mark.parametrize("case", ["blob", "zone-and-goal", "border"])
def test_pso_matches_exhaustive_search(
    case: str, model: StepModel, make_scenario: MakeScenario, make_context: MakeContext
) -> None:
    pose = {
        "blob": (3000.0, 3000.0, 0.0),
        "zone-and-goal": (2000.0, 2000.0, 0.5),
        "border": (250.0, 3000.0, math.pi),
    }[case]
    zones = [(2500.0, 2350.0, 200.0)] if case == "zone-and-goal" else []
    sc = make_scenario([pose], zones=zones)
    prob = blob(sc, (3300.0, 3700.0), 300.0, 0.85)
    goals = np.array([[4000.0, 1000.0]]) if case == "zone-and-goal" else None
    ctx = make_context(sc, np.array([pose]), prob, goals=goals)
    planner = DcRto(PlannerConfig(), sc, model)
    plan = planner.plan(ctx, np.random.default_rng(0))
    best, worst = grid_search(planner, ctx, 25)
    # Within 1% of the objective, and within 1% of the spread between the best and worst
    # heading sequences of the grid (a much stricter test: the spread is ~10% of J).
    assert plan.value[0] >= best - 0.01 * abs(best)
    assert plan.value[0] >= best - 0.01 * (best - worst)


# --------------------------------------------------------------------------- zones
def fly(
    planner: object,
    ctx_for: Callable[[np.ndarray], PlanningContext],
    pose: np.ndarray,
    model: StepModel,
    zones: list[tuple[float, float, float]],
    steps: int,
    seed: int = 0,
) -> tuple[float, bool]:
    """Fly one UAV ``steps`` steps; return the smallest clearance and whether any step was
    flagged unsafe."""
    rng = np.random.default_rng(seed)
    centers = np.array([z[:2] for z in zones])
    radius = np.array([z[2] for z in zones])
    worst, flagged = np.inf, False
    for _ in range(steps):
        plan = planner.plan(ctx_for(pose[None]), rng)  # type: ignore[attr-defined]
        path = model.paths(pose[None], plan.commands[:1], 16)
        worst = min(worst, float(clearance(path[:, :, :2], centers, radius)[0]))
        flagged |= bool(plan.unsafe[0])
        pose = path[0, -1]
    return worst, flagged


@pytest.mark.parametrize("gap", [120.0, 200.0, 400.0, 900.0])
@pytest.mark.parametrize("bearing", [0.0, 0.3, -0.6])
@pytest.mark.parametrize("w5", [1e5, 0.0])
def test_a_uav_heading_straight_at_a_zone_never_enters(
    gap: float,
    bearing: float,
    w5: float,
    model: StepModel,
    make_scenario: MakeScenario,
    make_context: MakeContext,
) -> None:
    # The map lures the UAV into the zone: high probability inside and behind it. With
    # w5 = 0 the soft cost C3 is off and only the hard guarantee keeps the UAV out.
    zone = (3000.0, 3000.0, 300.0)
    dist = zone[2] + gap
    start = np.array(
        [3000.0 - dist * math.cos(bearing), 3000.0 - dist * math.sin(bearing), bearing]
    )
    sc = make_scenario([tuple(start)], zones=[zone])
    prob = blob(sc, (3300.0, 3000.0), 500.0, 0.85)
    planner = DcRto(PlannerConfig(weights=PlannerWeights(w5=w5)), sc, model)
    worst, flagged = fly(planner, lambda p: make_context(sc, p, prob), start, model, [zone], 20)
    assert worst >= 0.0
    assert not flagged
    if w5 == 0.0:
        assert worst < 150.0  # the lure brought it close: the guard did the work


def test_the_corridor_between_two_zones_is_never_entered(
    model: StepModel, make_scenario: MakeScenario, make_context: MakeContext
) -> None:
    zones = [(3000.0, 2600.0, 300.0), (3000.0, 3400.0, 300.0)]  # 200 m corridor
    start = np.array([2000.0, 3000.0, 0.0])
    sc = make_scenario([tuple(start)], zones=zones)
    prob = blob(sc, (3600.0, 3000.0), 400.0, 0.85)
    for w5 in (1e5, 0.0):
        planner = DcRto(PlannerConfig(weights=PlannerWeights(w5=w5)), sc, model)
        worst, flagged = fly(planner, lambda p: make_context(sc, p, prob), start, model, zones, 25)
        assert worst >= 0.0 and not flagged


def test_random_viable_starts_near_zones_never_enter(
    model: StepModel, make_scenario: MakeScenario, make_context: MakeContext
) -> None:
    zones = [(2000.0, 2000.0, 300.0), (2700.0, 2100.0, 250.0)]
    rng = np.random.default_rng(11)
    loiter = Loiter.from_model(model)
    sc0 = make_scenario([(100.0, 100.0, 0.0)], zones=zones)
    guard = ZoneGuard(sc0, model, loiter)
    prob = blob(sc0, (2350.0, 2050.0), 600.0, 0.85)
    tried = 0
    while tried < 12:
        pose = np.array([*rng.uniform(1300.0, 3400.0, 2), rng.uniform(-np.pi, np.pi)])
        if guard.viability(pose[None])[0] < 0.0:
            continue  # the guarantee starts from a state with a safe future
        tried += 1
        sc = make_scenario([tuple(pose)], zones=zones)
        planner = DcRto(FAST.model_copy(update={"w5": 0.0}), sc, model)  # the guard alone
        worst, flagged = fly(
            planner, lambda p, sc=sc: make_context(sc, p, prob), pose, model, zones, 15, seed=tried
        )
        assert worst >= 0.0 and not flagged


def test_guard_clearance_is_conservative(model: StepModel, make_scenario: MakeScenario) -> None:
    sc = make_scenario([(100.0, 100.0, 0.0)], zones=[(1000.0, 1000.0, 300.0)])
    guard = ZoneGuard(sc, model, Loiter.from_model(model), samples=16)
    rng = np.random.default_rng(2)
    poses = np.column_stack([rng.uniform(500, 1500, (400, 2)), rng.uniform(-np.pi, np.pi, 400)])
    cmds = rng.uniform(-model.max_turn, model.max_turn, 400)
    clear, _ = guard.step_clearance(poses, cmds)
    fine = model.paths(poses, cmds, 512)
    true = clearance(fine[:, :, :2], guard.centers, guard.radius)
    assert np.all(clear <= true + 1e-9)  # never optimistic ...
    assert np.all(clear >= true - 2 * guard.sagitta - 1e-6)  # ... and only ~0.2 m pessimistic


@pytest.mark.parametrize("samples", [16, 7, 40])
def test_a_viable_circle_s_own_loiter_step_passes_the_zone_rule(
    model: StepModel, make_scenario: MakeScenario, samples: int
) -> None:
    # The zone rule's fallback (docs/planning.md): from a pose whose loiter circle passes the
    # circle check, the loiter command must pass the step check and keep the circle viable.
    # Zones are placed just beyond a circle, facing the sample of its step furthest from
    # the centre, with clearances of up to 1.2 m (the chord allowances the proof must cover).
    loiter = Loiter.from_model(model)
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(60):
        pose = np.array([[*rng.uniform(1000.0, 2000.0, 2), rng.uniform(-np.pi, np.pi)]])
        k = int(rng.integers(2))
        cx, cy = loiter.world_centers(pose[:, 0], pose[:, 1], pose[:, 2])
        centre = np.array([cx[k, 0], cy[k, 0]])
        path = model.paths(pose, loiter.commands[k : k + 1], samples)[0, :, :2]
        far = path[int(np.argmax(np.hypot(*(path - centre).T)))] - centre
        r_w = float(rng.uniform(150.0, 400.0))
        gap = loiter.radius + r_w + float(rng.uniform(0.0, 1.2))
        zone = centre + gap * far / np.hypot(*far)
        sc = make_scenario([(100.0, 100.0, 0.0)], zones=[(zone[0], zone[1], r_w)])
        guard = ZoneGuard(sc, model, loiter, samples)
        if guard.circle_clearance(pose)[k, 0] < 0.0:
            continue
        checked += 1
        clear, end = guard.step_clearance(pose, loiter.commands[k : k + 1])
        assert clear[0] >= 0.0
        assert guard.circle_clearance(end)[k, 0] >= 0.0
    assert checked >= 20


def test_choose_safe_tiers() -> None:
    values = np.array([[5.0, 9.0, 1.0], [5.0, 9.0, 1.0], [5.0, 9.0, 1.0]])
    clear = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, 2.0], [-3.0, -1.0, -2.0]])
    viab = np.array([[1.0, -1.0, 1.0], [-5.0, 3.0, -1.0], [1.0, 1.0, 1.0]])
    pick, unsafe = choose_safe(values, clear, viab)
    # Row 0: best value among safe and viable. Row 1: none viable with a safe step ->
    # the most viable safe step. Row 2: no safe step -> largest clearance, flagged.
    assert pick.tolist() == [0, 2, 1]
    assert unsafe.tolist() == [False, False, True]


# --------------------------------------------------------------------------- DMPC plumbing
def test_same_seed_same_plan(
    model: StepModel, make_scenario: MakeScenario, make_context: MakeContext
) -> None:
    poses = np.array([[1000.0, 1000.0, 0.3], [1500.0, 1100.0, 2.0], [4000.0, 4000.0, -1.0]])
    sc = make_scenario([tuple(p) for p in poses], zones=[(1400.0, 1600.0, 200.0)])
    prob = blob(sc, (2000.0, 2000.0), 600.0, 0.8)
    nbrs = ~np.eye(3, dtype=bool)
    ctx = make_context(sc, poses, prob, neighbours=nbrs)
    a = DcRto(PlannerConfig(), sc, model).plan(ctx, np.random.default_rng(42))
    b = DcRto(PlannerConfig(), sc, model).plan(ctx, np.random.default_rng(42))
    c = DcRto(PlannerConfig(), sc, model).plan(ctx, np.random.default_rng(43))
    np.testing.assert_array_equal(a.horizon, b.horizon)
    np.testing.assert_array_equal(a.value, b.value)
    assert not np.array_equal(a.horizon, c.horizon)


def test_plan_shapes_inactive_uavs_and_warm_start(
    model: StepModel, make_scenario: MakeScenario, make_context: MakeContext
) -> None:
    poses = np.array([[1000.0, 1000.0, 0.0], [3000.0, 3000.0, 1.0], [5000.0, 1000.0, 2.0]])
    sc = make_scenario([tuple(p) for p in poses])
    active = np.array([True, False, True])
    ctx = make_context(sc, poses, active=active)
    planner = DcRto(FAST, sc, model)
    plan = planner.plan(ctx, np.random.default_rng(0))
    assert plan.commands.shape == (3,) and plan.horizon.shape == (3, 3)
    assert plan.unsafe is not None
    assert plan.commands[1] == 0.0 and np.isnan(plan.value[1]) and not plan.unsafe[1]
    np.testing.assert_array_equal(plan.commands, plan.horizon[:, 0])
    assert np.all(np.abs(plan.horizon) <= model.max_turn)
    assert plan.evaluations == 2 * FAST.pso.particles * FAST.pso.iterations
    # The plan is kept and shifted by one step for the next step's warm start and for the
    # neighbours' predicted trajectories.
    shifted = planner.shifted_plans()
    np.testing.assert_array_equal(shifted[:, :2], plan.horizon[:, 1:])
    assert np.all(shifted[:, 2] == 0.0)
    pred = planner.predictions(poses)
    np.testing.assert_allclose(pred[1], model.advance(poses, shifted[:, 0])[:, :2], atol=1e-3)
    np.testing.assert_array_equal(pred[0], poses[:, :2])


def test_turn_towards_closes_the_bearing(model: StepModel) -> None:
    motion = PlanningMotion(model)
    cands = np.linspace(-model.max_turn, model.max_turn, 61)
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    goals = np.array([[-2000.0, 100.0], [0.0, -3000.0], [np.nan, np.nan]])
    seq = turn_towards(motion, cands, poses, goals, 3)
    assert np.isnan(seq[2]).all()
    assert seq[0, 0] > 0.0 and seq[1, 0] < 0.0  # turn left / right towards the goal
    states = motion.rollout(poses[:2], seq[:2, None, :])[:, 0]
    for i in range(2):
        err = [
            abs(float(wrap(math.atan2(goals[i, 1] - s[1], goals[i, 0] - s[0]) - s[2])))
            for s in states[i]
        ]
        assert err[0] > err[1] > err[2]
