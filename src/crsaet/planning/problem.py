"""One step of planning as a problem and a result (SPEC §7, Eq. 18).

The planning stage works on three objects, in the way python-control pairs
``OptimalControlProblem`` with ``OptimalControlResult``:

- :class:`PlanningContext`: what the engine hands the stage at step k (knowledge, each
  UAV's maps, the assignment).
- :class:`PlanningProblem`: Eq. 18 for the UAVs that plan this step, built once per step
  by :func:`build_problem`: their poses, maps and goals, the neighbours' predicted
  positions, the zones, the weights and the horizon.
  :class:`~crsaet.planning.objective.PlanningObjective` evaluates it on batches of
  candidate horizons.
- :class:`PlanningResult`: what a planner returns: the commands, the planned horizon, the
  value and per-term values (:class:`ObjectiveTerms`) of the chosen plan, the objective
  evaluations spent, timings, and the flags of the safety guarantees.

DC-RTO and greedy build their problem and their result here, so they share them without
importing each other; the sweep, which has no objective, returns a result too.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.assignment import Assignment
from crsaet.belief.knowledge import Knowledge
from crsaet.config import PlannerConfig, Scenario
from crsaet.config.method import PlannerWeights, RepulsionConfig
from crsaet.geometry.grid import Grid
from crsaet.planning.motion import Loiter, PlanningMotion
from crsaet.world.zones import zone_arrays

F64 = NDArray[np.float64]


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
    prob: F64
    unc: F64
    assignment: Assignment


@dataclass(frozen=True, eq=False)
class PlanningProblem:
    """Eq. 18 for the UAVs that plan at one step (built by :func:`build_problem`).

    Attributes:
        uavs: ``(u,)`` fleet indices of the planning UAVs (their rows of ``prob``, ``unc``).
        poses: ``(u, 3)`` their current poses.
        prob, unc: ``(n_uav, M)`` every UAV's prior and uncertainty maps; only the rows
            ``uavs`` are read.
        goals: ``(u, 2)`` assigned goals [m], NaN for none.
        horizon: P.
        others: ``(P + 1, n_uav, 2)`` predicted positions of every UAV (row 0: now); the
            planner chooses the prediction (DC-RTO: the shifted last plans; greedy:
            straight flight).
        pairs: ``(u, n_uav)`` True where planning UAV i must consider UAV j in C2 (active
            neighbours on the communication graph).
        zone_centers: ``(Z, 2)``; zone_cost_radius: ``(Z,)`` R_all = R_w + R_m [m].
        weights: the term weights; repulsion: the C2 parameters.
        safe_distance: D_safe [m]; confirm_threshold: delta_p; sensor_radius: R_s [m].
        grid: the search grid; size: the area (L_x, L_y) [m].
        motion: the whole-horizon motion model; loiter: the terminal loiter circles of the
            border cost (None: no terminal term).
    """

    uavs: NDArray[np.intp]
    poses: F64
    prob: F64
    unc: F64
    goals: F64
    horizon: int
    others: F64
    pairs: NDArray[np.bool_]
    zone_centers: F64
    zone_cost_radius: F64
    weights: PlannerWeights
    repulsion: RepulsionConfig
    safe_distance: float
    confirm_threshold: float
    sensor_radius: float
    grid: Grid
    size: tuple[float, float]
    motion: PlanningMotion
    loiter: Loiter | None

    @property
    def n_fleet(self) -> int:
        """Number of UAVs in the fleet (rows of the maps)."""
        return int(self.prob.shape[0])


def build_problem(
    config: PlannerConfig,
    scenario: Scenario,
    motion: PlanningMotion,
    loiter: Loiter | None,
    ctx: PlanningContext,
    uavs: NDArray[np.intp],
    horizon: int,
    others: F64,
) -> PlanningProblem:
    """The planning problem of the UAVs ``uavs`` at this step.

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
    return PlanningProblem(
        uavs=uavs,
        poses=know.poses[uavs],
        prob=ctx.prob,
        unc=ctx.unc,
        goals=ctx.assignment.goal[uavs],
        horizon=horizon,
        others=others[: horizon + 1],
        pairs=pairs,
        zone_centers=centers,
        zone_cost_radius=cost_radius,
        weights=config.weights,
        repulsion=config.repulsion,
        safe_distance=scenario.uav.safe_distance,
        confirm_threshold=scenario.uav.confirm_threshold,
        sensor_radius=scenario.uav.sensor_radius,
        grid=scenario.grid,
        size=scenario.area.size,
        motion=motion,
        loiter=loiter,
    )


@dataclass(frozen=True, eq=False)
class ObjectiveTerms:
    """Every term of Eq. 18, each ``(n_uav, n_candidates)`` for a batch of candidates or
    ``(n_fleet,)`` for a result's chosen plans (NaN for the UAVs that did not plan).

    ``total = w1 target + w2 information - w3 turn - w4 collision - w5 zone
    - w_border border + w_assign assignment``.
    """

    target: F64
    information: F64
    turn: F64
    collision: F64
    zone: F64
    border: F64
    assignment: F64
    total: F64


@dataclass(frozen=True, eq=False)
class PlanningResult:
    """A planner's output for one step.

    Attributes:
        commands: ``(n_uav,)`` heading change dpsi [rad] to execute now, in
            [-dpsi_max, dpsi_max] (0 for inactive UAVs).
        horizon: ``(n_uav, P)`` the full planned sequence (``commands == horizon[:, 0]``);
            P = 1 for planners without a horizon.
        value: ``(n_uav,)`` objective value of the chosen plan as the planner ranked it
            (NaN if not applicable).
        terms_of: computes :attr:`terms` when it is first read (diagnostics that no
            mission reads: a step does not pay for them); None without an objective.
        evaluations: objective evaluations spent this step.
        timings: wall-clock time of the planner's phases [ms] (``problem``, ``solve``,
            ``guard``); diagnostics only, never part of a mission's result.
        unsafe: ``(n_uav,)`` bool: no candidate kept the UAV out of every no-fly zone's
            radius; the safest turn was taken.
        separation_unsafe: ``(n_uav,)`` bool: the separation guarantee found no plan proven
            clear of the neighbours' plans, or flew one they do not know (its assumptions
            were broken).
        gave_way: ``(n_uav,)`` bool: the separation guarantee replaced the planner's
            preferred command.
    """

    commands: F64
    horizon: F64
    value: F64
    terms_of: Callable[[], ObjectiveTerms] | None = field(default=None, repr=False)
    evaluations: int = 0
    timings: Mapping[str, float] = field(default_factory=dict)
    unsafe: NDArray[np.bool_] | None = None
    separation_unsafe: NDArray[np.bool_] | None = None
    gave_way: NDArray[np.bool_] | None = None

    @cached_property
    def terms(self) -> ObjectiveTerms | None:
        """Every term of the chosen plans, ``(n_uav,)`` each (None without an objective, or
        when no UAV planned); computed on first reading, from the step's objective."""
        return None if self.terms_of is None else self.terms_of()

    @classmethod
    def from_commands(
        cls,
        commands: F64,
        *,
        timings: Mapping[str, float] | None = None,
        unsafe: NDArray[np.bool_] | None = None,
        separation_unsafe: NDArray[np.bool_] | None = None,
        gave_way: NDArray[np.bool_] | None = None,
    ) -> PlanningResult:
        """The result of a planner without horizon or objective: P = 1, value NaN.

        Example:
            >>> r = PlanningResult.from_commands(np.array([0.1, 0.0]))
            >>> r.horizon.shape, bool(np.isnan(r.value).all()), r.evaluations
            ((2, 1), True, 0)
        """
        c = np.asarray(commands, dtype=np.float64)
        return cls(
            c,
            c[:, None].copy(),
            np.full(c.shape[0], np.nan),
            timings={} if timings is None else timings,
            unsafe=unsafe,
            separation_unsafe=separation_unsafe,
            gave_way=gave_way,
        )


class Stopwatch:
    """Laps of a planner's phases in milliseconds, for :attr:`PlanningResult.timings`."""

    def __init__(self) -> None:
        self.laps: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        """Record the time since the previous lap (or the start) under ``name``."""
        t = time.perf_counter()
        self.laps[name] = self.laps.get(name, 0.0) + (t - self._t) * 1e3
        self._t = t
