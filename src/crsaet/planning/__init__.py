"""Planning stage: DC-RTO (distributed MPC solved by particle swarm), greedy and sweep.

Planners are registered by name in :data:`~crsaet.planning.base.PLANNERS`; the built-in
ones import their module on first use.
"""

from __future__ import annotations

from crsaet.config import PlannerConfig, PlannerKind, Scenario
from crsaet.planning.base import PLANNERS, Planner, PlannerFactory
from crsaet.planning.problem import PlanningContext, PlanningProblem, PlanningResult


@PLANNERS.register(PlannerKind.DCRTO)
def _dcrto(config: PlannerConfig, scenario: Scenario) -> Planner:
    from crsaet.planning.dmpc import DcRto

    return DcRto(config, scenario)


@PLANNERS.register(PlannerKind.GREEDY)
def _greedy(config: PlannerConfig, scenario: Scenario) -> Planner:
    from crsaet.planning.greedy import Greedy

    return Greedy(config, scenario)


@PLANNERS.register(PlannerKind.SWEEP)
def _sweep(config: PlannerConfig, scenario: Scenario) -> Planner:
    from crsaet.planning.sweep import Sweep

    return Sweep(config, scenario)


def make_planner(config: PlannerConfig, scenario: Scenario) -> Planner:
    """The planner registered under ``config.kind``, built for ``scenario``."""
    return PLANNERS.get(config.kind)(config, scenario)


__all__ = [
    "PLANNERS",
    "Planner",
    "PlannerFactory",
    "PlanningContext",
    "PlanningProblem",
    "PlanningResult",
    "make_planner",
]
