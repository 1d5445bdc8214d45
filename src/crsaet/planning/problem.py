"""The planning problem of one step, shared by DC-RTO and greedy (SPEC §7, Eq. 18).

:func:`build_objective` turns a step's :class:`~crsaet.planning.base.PlanningContext` (each
UAV's own maps and goal, the communication graph) and the scenario (grid, fleet, zones)
into the :class:`~crsaet.planning.objective.PlanningObjective` the planners maximise, so
the two planners share it without importing each other.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crsaet.config import PlannerConfig, Scenario
from crsaet.planning.base import PlanningContext
from crsaet.planning.motion import Loiter, PlanningMotion
from crsaet.planning.objective import PlanningObjective, Weights
from crsaet.world.zones import zone_arrays

F64 = NDArray[np.float64]


def build_objective(
    config: PlannerConfig,
    scenario: Scenario,
    motion: PlanningMotion,
    loiter: Loiter,
    ctx: PlanningContext,
    uavs: NDArray[np.intp],
    horizon: int,
    others: F64,
) -> PlanningObjective:
    """Eq. 18 for the planning UAVs ``uavs`` at this step.

    Args:
        config: weights and C2 parameters.
        scenario: grid, fleet and zones.
        motion: whole-horizon motion model; loiter: the fleet's loiter circles.
        ctx: this step's planning context (each UAV's own maps and goal).
        uavs: ``(u,)`` indices of the planning UAVs.
        horizon: P.
        others: ``(>= P + 1, n, 2)`` predicted positions of every UAV (row 0: now).
    """
    know = ctx.knowledge
    n = know.n_uavs
    pairs = know.neighbours[uavs] & know.active[None, :]
    pairs &= np.arange(n)[None, :] != uavs[:, None]
    centers, _, cost_radius = zone_arrays(scenario.no_fly_zones)
    w = config.weights
    return PlanningObjective(
        motion=motion,
        grid=scenario.grid,
        size=scenario.area.size,
        weights=Weights(w.w1, w.w2, w.w3, w.w4, w.w5, w.w_border, w.w_assign),
        poses=know.poses[uavs],
        prob=ctx.prob,
        unc=ctx.unc,
        map_rows=uavs,
        confirm_threshold=scenario.uav.confirm_threshold,
        sensor_radius=scenario.uav.sensor_radius,
        horizon=horizon,
        goals=ctx.assignment.goal[uavs],
        others=others[: horizon + 1],
        pairs=pairs,
        safe_distance=scenario.uav.safe_distance,
        repulsion_gain=config.repulsion.gain,
        repulsion_decay=config.repulsion.decay,
        repulsion_sector=config.repulsion.sector,
        zone_centers=centers,
        zone_cost_radius=cost_radius,
        loiter=loiter,
    )
