"""Greedy one-step planner: stays in the area, never enters a zone, follows probability."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from crsaet.config import PlannerConfig, Scenario
from crsaet.planning.greedy import Greedy
from crsaet.planning.problem import PlanningContext
from crsaet.world.uav import StepModel
from crsaet.world.zones import clearance

MakeScenario = Callable[..., Scenario]
MakeContext = Callable[..., PlanningContext]
GREEDY = PlannerConfig(kind="greedy")


def fly(
    planner: Greedy,
    ctx_for: Callable[[np.ndarray], PlanningContext],
    pose: np.ndarray,
    model: StepModel,
    steps: int,
) -> tuple[np.ndarray, bool]:
    """Fly one UAV; return every sampled path point ``(steps * 17, 2)`` and any unsafe flag."""
    points, flagged = [], False
    for _ in range(steps):
        plan = planner.plan(ctx_for(pose[None]), np.random.default_rng(0))
        path = model.paths(pose[None], plan.commands[:1], 16)[0]
        points.append(path[:, :2])
        assert plan.unsafe is not None
        flagged |= bool(plan.unsafe[0])
        pose = path[-1]
    return np.concatenate(points), flagged


@pytest.mark.parametrize("flat", [0.5, 0.0])
@pytest.mark.parametrize(
    "start",
    [
        (300.0, 300.0, -3 * math.pi / 4),
        (3000.0, 150.0, -1.5),
        (5750.0, 3000.0, 0.0),
        (2000.0, 5700.0, 1.2),
    ],
)
def test_border_cost_keeps_a_uav_in_the_area_for_100_steps(
    flat: float,
    start: tuple[float, float, float],
    model: StepModel,
    make_scenario: MakeScenario,
    make_context: MakeContext,
) -> None:
    # A flat map (and an empty one, where only the border cost steers), never updated: the
    # UAV starts near the border flying out of the area (close, but still able to turn back:
    # from 100 m at the border, heading straight out, no command would keep it inside).
    sc = make_scenario([start])
    prob = np.full(sc.grid.n_cells, flat)
    planner = Greedy(GREEDY, sc, model)
    pts, _ = fly(planner, lambda p: make_context(sc, p, prob), np.array(start), model, 100)
    assert pts[:, 0].min() >= 0.0 and pts[:, 0].max() <= 6000.0
    assert pts[:, 1].min() >= 0.0 and pts[:, 1].max() <= 6000.0


def test_greedy_turns_towards_probability(
    model: StepModel, make_scenario: MakeScenario, make_context: MakeContext
) -> None:
    sc = make_scenario([(3000.0, 3000.0, 0.0)])
    g = sc.grid.centers
    for side, sign in ((3600.0, 1.0), (2400.0, -1.0)):  # blob to the left / to the right
        prob = 0.2 + 0.6 * np.exp(-((g[:, 0] - 3400) ** 2 + (g[:, 1] - side) ** 2) / 2e5)
        plan = Greedy(GREEDY, sc, model).plan(
            make_context(sc, np.array([[3000.0, 3000.0, 0.0]]), prob), np.random.default_rng(0)
        )
        assert np.sign(plan.commands[0]) == sign
        assert plan.horizon.shape == (1, 1) and np.isfinite(plan.value[0])


@pytest.mark.parametrize("gap", [120.0, 300.0, 700.0])
def test_greedy_never_enters_a_zone(
    gap: float, model: StepModel, make_scenario: MakeScenario, make_context: MakeContext
) -> None:
    zone = (3000.0, 3000.0, 300.0)
    start = (3000.0 - 300.0 - gap, 3000.0, 0.0)
    sc = make_scenario([start], zones=[zone])
    g = sc.grid.centers
    prob = 0.3 + 0.55 * np.exp(-((g[:, 0] - 3200) ** 2 + (g[:, 1] - 3000) ** 2) / (2 * 500**2))
    for w5 in (1e5, 0.0):
        planner = Greedy(GREEDY.model_copy(update={"w5": w5}), sc, model)
        pts, flagged = fly(planner, lambda p: make_context(sc, p, prob), np.array(start), model, 60)
        assert clearance(pts[None], np.array([zone[:2]]), np.array([zone[2]]))[0] >= 0.0
        assert not flagged
