"""The step's planning problem and the planners' result (crsaet.planning.problem)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest

from crsaet.config import PlannerConfig, PsoConfig, Scenario
from crsaet.planning.dmpc import DcRto
from crsaet.planning.greedy import Greedy
from crsaet.planning.problem import ObjectiveTerms, PlanningContext, build_problem
from crsaet.planning.sweep import Sweep
from crsaet.world.uav import StepModel

MakeScenario = Callable[..., Scenario]
MakeContext = Callable[..., PlanningContext]
FAST = PlannerConfig(pso=PsoConfig(particles=8, iterations=12))

# Two UAVs close together near a zone, one inactive, one with a goal: every term can act.
POSES = np.array(
    [[1000.0, 1000.0, 0.0], [1150.0, 1000.0, 3.0], [4000.0, 4000.0, 1.0], [300.0, 5600.0, 1.5]]
)
ACTIVE = np.array([True, True, False, True])


def _context(
    make_scenario: MakeScenario, make_context: MakeContext
) -> tuple[Scenario, PlanningContext]:
    sc = make_scenario([tuple(p) for p in POSES], zones=[(1300.0, 1500.0, 200.0)])
    g = sc.grid.centers
    prob = 0.3 + 0.6 * np.exp(-((g[:, 0] - 1600.0) ** 2 + (g[:, 1] - 1200.0) ** 2) / 5e5)
    goals = np.full((4, 2), np.nan)
    goals[3] = (2000.0, 4000.0)
    ctx = make_context(
        sc, POSES, prob, goals=goals, neighbours=~np.eye(4, dtype=bool), active=ACTIVE
    )
    return sc, ctx


def test_build_problem_selects_the_planning_uavs(
    model: StepModel, make_scenario: MakeScenario, make_context: MakeContext
) -> None:
    sc, ctx = _context(make_scenario, make_context)
    planner = DcRto(FAST, sc, model)
    uavs = np.flatnonzero(ACTIVE)
    others = planner.predictions(POSES)
    pb = build_problem(FAST, sc, planner.motion, planner.loiter, ctx, uavs, 1, others)
    np.testing.assert_array_equal(pb.poses, POSES[uavs])
    assert pb.others.shape == (2, 4, 2) and pb.n_fleet == 4 and pb.horizon == 1
    # C2 pairs: active neighbours only, never oneself.
    expected = np.array([[0, 1, 0, 1], [1, 0, 0, 1], [1, 1, 0, 0]], dtype=bool)
    np.testing.assert_array_equal(pb.pairs, expected)
    assert np.isnan(pb.goals[:2]).all() and pb.goals[2].tolist() == [2000.0, 4000.0]
    assert pb.zone_centers.shape == (1, 2) and pb.zone_cost_radius[0] == 350.0


@pytest.mark.parametrize("kind", ["dcrto", "greedy"])
def test_result_terms_recompose_the_chosen_value(
    kind: str, model: StepModel, make_scenario: MakeScenario, make_context: MakeContext
) -> None:
    """The per-term values of the chosen plan (computed term by term, J_T and J_F on their
    own unions) add up, with the weights, to the value the planner ranked the plan by."""
    sc, ctx = _context(make_scenario, make_context)
    planner = DcRto(FAST, sc, model) if kind == "dcrto" else Greedy(FAST, sc, model)
    res = planner.plan(ctx, np.random.default_rng(3))
    terms = res.terms
    assert isinstance(terms, ObjectiveTerms)
    act = np.flatnonzero(ACTIVE)
    for f in dataclasses.fields(ObjectiveTerms):
        v = getattr(terms, f.name)
        assert v.shape == (4,) and np.isnan(v[2]) and np.isfinite(v[act]).all(), f.name
    w = FAST.weights
    total = (
        w.w1 * terms.target
        + w.w2 * terms.information
        - w.w3 * terms.turn
        - w.w4 * terms.collision
        - w.w5 * terms.zone
        - w.w_border * terms.border
        + w.w_assign * terms.assignment
    )
    np.testing.assert_allclose(total[act], terms.total[act], rtol=1e-12)
    np.testing.assert_allclose(terms.total[act], res.value[act], rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(terms.turn[act], np.abs(res.horizon[act]).sum(axis=1))
    assert terms.assignment[3] != 0.0 and terms.assignment[0] == 0.0  # only UAV 3 has a goal
    assert terms.target[act].min() > 0.0
    assert res.evaluations > 0 and set(res.timings) >= {"problem", "solve", "guard"}
    assert min(res.timings.values()) >= 0.0


def test_sweep_result_has_no_objective(
    make_scenario: MakeScenario, make_context: MakeContext
) -> None:
    sc, ctx = _context(make_scenario, make_context)
    res = Sweep(FAST, sc).plan(ctx, np.random.default_rng(0))
    assert res.terms is None and res.evaluations == 0 and np.isnan(res.value).all()
    np.testing.assert_array_equal(res.horizon[:, 0], res.commands)
    assert res.commands[2] == 0.0 and set(res.timings) == {"solve", "guard"}
