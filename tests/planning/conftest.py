"""Fixtures of the planning tests: the world's step model, small missions, contexts.

The helpers are handed out as fixtures (the test suite runs in importlib mode, where test
modules cannot import each other).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from crsaet.belief.assignment import Assignment
from crsaet.belief.knowledge import Knowledge
from crsaet.config import Scenario, scenario_from_dict
from crsaet.planning.problem import PlanningContext
from crsaet.world.uav import StepModel

D, R_MIN, MAX_TURN = 125.0, 80.0, math.pi / 4


@pytest.fixture(scope="session")
def model() -> StepModel:
    """The world's step model with the paper's fleet parameters."""
    return StepModel(step_distance=D, min_turn_radius=R_MIN, max_turn=MAX_TURN)


def _make_scenario(
    uavs: list[tuple[float, float, float]],
    zones: list[tuple[float, float, float]] | None = None,
    size: tuple[float, float] = (6000.0, 6000.0),
    cells: tuple[int, int] = (100, 100),
    **extra: Any,
) -> Scenario:
    """A scenario with the given UAV poses (x, y, heading) and zones (x, y, R_w)."""
    data: dict[str, Any] = {
        "area": {"size": list(size), "cells": list(cells)},
        "uavs": [{"position": [x, y], "heading": h} for x, y, h in uavs],
        "targets": [{"position": [size[0] / 2, size[1] / 2]}],
        "no_fly_zones": [
            {"center": [x, y], "radius": r, "margin": 150.0} for x, y, r in zones or []
        ],
        **extra,
    }
    return scenario_from_dict(data)


def _make_context(
    scenario: Scenario,
    poses: NDArray[np.float64],
    prob: NDArray[np.float64] | None = None,
    unc: NDArray[np.float64] | None = None,
    goals: NDArray[np.float64] | None = None,
    neighbours: NDArray[np.bool_] | None = None,
    active: NDArray[np.bool_] | None = None,
) -> PlanningContext:
    """A planning context; maps may be given as one ``(M,)`` map shared by every UAV."""
    n = poses.shape[0]
    m = scenario.grid.n_cells
    p = np.full((n, m), 0.5) if prob is None else np.broadcast_to(prob, (n, m)).copy()
    c = np.ones((n, m)) if unc is None else np.broadcast_to(unc, (n, m)).copy()
    know = Knowledge(
        step=0,
        poses=np.asarray(poses, dtype=np.float64),
        active=np.ones(n, dtype=bool) if active is None else active,
        neighbours=np.zeros((n, n), dtype=bool) if neighbours is None else neighbours,
    )
    assignment = Assignment.unassigned(n)
    if goals is not None:
        assignment = Assignment(target=np.zeros(n, dtype=np.int64), goal=goals)
    return PlanningContext(know, p, c, assignment)


@pytest.fixture(scope="session")
def make_scenario() -> Callable[..., Scenario]:
    """Factory: ``make_scenario(uavs, zones=None, size=..., cells=..., **extra)``."""
    return _make_scenario


@pytest.fixture(scope="session")
def make_context() -> Callable[..., PlanningContext]:
    """Factory: ``make_context(scenario, poses, prob, unc, goals, neighbours, active)``."""
    return _make_context
