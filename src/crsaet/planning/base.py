"""The planning stage protocol (SPEC §7).

A planner turns what each UAV knows (a :class:`~crsaet.planning.problem.PlanningContext`:
its prior maps, uncertainty, assignment) into a
:class:`~crsaet.planning.problem.PlanningResult` holding one heading-change command per UAV
for this step. Planners may keep state between steps (their last plans, a sweep's lane
progress).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from crsaet.config import PlannerConfig, Scenario
from crsaet.planning.motion import StepMotion
from crsaet.planning.problem import PlanningContext, PlanningResult
from crsaet.planning.safety import Kinematics
from crsaet.planning.separation import SeparationGuard
from crsaet.registry import Registry


class Planner(Protocol):
    """Chooses heading-change commands for the whole fleet."""

    name: str

    def plan(self, ctx: PlanningContext, rng: np.random.Generator) -> PlanningResult:
        """Return this step's commands (first element of each UAV's horizon)."""
        ...


PlannerFactory = Callable[[PlannerConfig, Scenario], Planner]
"""Builds a planner from the method's planner parameters and the (redacted) scenario."""

PLANNERS: Registry[PlannerFactory] = Registry("crsaet.planners", "planner")
"""Planners by name (``planner.kind``); entry-point group ``crsaet.planners``."""


class GuardedPlanner:
    """Base of the map-based planners: configuration, scenario and the fleet's kinematics.

    Sets ``config``, ``scenario``, ``model``, ``motion``, ``loiter``, ``guard``,
    ``separation`` (the separation guarantee, None when ``planner.safety.separation_guard`` is off)
    and ``max_turn`` (the largest command the step model flies, which may be below dpsi_max:
    the planners search only commands the UAV can actually fly).
    """

    def __init__(
        self, config: PlannerConfig, scenario: Scenario, step_model: StepMotion | None = None
    ) -> None:
        self.config = config
        self.scenario = scenario
        kin = Kinematics.build(scenario, config.safety.samples, step_model)
        self.model = kin.model
        self.motion = kin.motion
        self.loiter = kin.loiter
        self.guard = kin.guard
        self.max_turn = kin.max_turn
        self.separation = (
            SeparationGuard(scenario, kin.model, kin.loiter, config.safety.samples)
            if config.safety.separation_guard
            else None
        )
