"""Planning stage: DC-RTO (distributed MPC solved by particle swarm), greedy and sweep."""

from __future__ import annotations

from crsaet.config import PlannerConfig, PlannerKind, Scenario
from crsaet.planning.base import Plan, Planner, PlanningContext


def make_planner(config: PlannerConfig, scenario: Scenario) -> Planner:
    """The planner a configuration names."""
    if config.kind is PlannerKind.DCRTO:
        from crsaet.planning.dmpc import DcRto

        return DcRto(config, scenario)
    if config.kind is PlannerKind.GREEDY:
        from crsaet.planning.greedy import Greedy

        return Greedy(config, scenario)
    from crsaet.planning.sweep import Sweep

    return Sweep(config, scenario)


__all__ = ["Plan", "Planner", "PlanningContext", "make_planner"]
