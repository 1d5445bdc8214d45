"""The planning stage protocol (SPEC §7).

A planner turns what each UAV knows (its prior maps, uncertainty, assignment, neighbours'
last plans) into one heading-change command per UAV for this step. Planners may keep state
between steps (their last plans, a sweep's lane progress).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.assignment import Assignment
from crsaet.belief.knowledge import Knowledge
from crsaet.config import PlannerConfig, Scenario
from crsaet.planning.motion import StepMotion
from crsaet.planning.safety import Kinematics
from crsaet.planning.separation import SeparationGuard
from crsaet.registry import Registry


@dataclass(frozen=True)
class PlanningContext:
    """Everything a planner may read at step k (no ground truth of the targets).

    Attributes:
        knowledge: poses, activity, communication graph, reports.
        prob: ``(n_uav, M)`` each UAV's prior map for this step (after prediction).
        unc: ``(n_uav, M)`` each UAV's uncertainty map.
        assignment: this step's allocation.
    """

    knowledge: Knowledge
    prob: NDArray[np.float64]
    unc: NDArray[np.float64]
    assignment: Assignment


@dataclass(frozen=True)
class Plan:
    """A planner's output for one step.

    Attributes:
        commands: ``(n_uav,)`` heading change dpsi [rad] to execute now, in
            [-dpsi_max, dpsi_max] (0 for inactive UAVs).
        horizon: ``(n_uav, P)`` the full planned sequence (``commands == horizon[:, 0]``);
            P = 1 for planners without a horizon.
        value: ``(n_uav,)`` objective value of the chosen plan (NaN if not applicable).
        evaluations: objective evaluations spent this step.
        unsafe: ``(n_uav,)`` bool: no candidate kept the UAV out of every no-fly zone's
            radius; the safest turn was taken.
        separation_unsafe: ``(n_uav,)`` bool: the separation guarantee found no plan proven
            clear of the neighbours' plans (its assumptions were broken).
        gave_way: ``(n_uav,)`` bool: the separation guarantee replaced the planner's
            preferred command.
    """

    commands: NDArray[np.float64]
    horizon: NDArray[np.float64]
    value: NDArray[np.float64]
    evaluations: int = 0
    unsafe: NDArray[np.bool_] | None = None
    separation_unsafe: NDArray[np.bool_] | None = None
    gave_way: NDArray[np.bool_] | None = None


class Planner(Protocol):
    """Chooses heading-change commands for the whole fleet."""

    name: str

    def plan(self, ctx: PlanningContext, rng: np.random.Generator) -> Plan:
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
