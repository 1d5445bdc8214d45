"""Parallel-track (lawnmower) sweep: the search pattern of search-and-rescue practice.

A reference that uses no probability map. The area is split into north-south lanes of
width ``w = 2 R_s (1 - overlap)`` (``overlap`` = ``planner.sweep.overlap``, 10 % by
default, so adjacent footprints overlap by ``2 R_s overlap``); when there are fewer such
lanes than UAVs, the area is split into one lane per UAV instead (narrower lanes, more
overlap), so no UAV idles. Lanes are dealt to the active UAVs in contiguous blocks, blocks
matched to UAVs by a Hungarian assignment on the distance to the block's nearest entry
point. Each UAV flies its block boustrophedon (up one lane, across, down the next) and
restarts the pattern in reverse when it is done. When a UAV fails, the lanes are dealt again
among the survivors from their current positions.

Steering is pure pursuit of a carrot point ``lookahead`` ahead on the current leg; the
command is the heading error clamped to ``[-dpsi_max, dpsi_max]``, so every executed step is
a Dubins-feasible step of :class:`~crsaet.world.uav.StepModel`. Lane ends sit one turning
diameter inside the border. After a (re)deal each UAV first flies to its block's entry
point, so a lane is always swept from one end to the other. No-fly zones and the separation
guarantee are kept through :mod:`crsaet.planning.safety`: every UAV broadcasts its committed
plan (this step, then a loiter circle) like the map-based planners do, and lower ids have
right of way, so a UAV whose pursuit command would come too close circles instead.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from crsaet.config import PlannerConfig, Scenario
from crsaet.geometry.angles import wrap
from crsaet.planning.guarding import guard_fleet, plan_delivery
from crsaet.planning.problem import PlanningContext, PlanningResult, Stopwatch
from crsaet.planning.safety import Kinematics, guard_commands
from crsaet.planning.separation import SeparationGuard

LOOKAHEAD_STEPS = 2.0
"""Carrot distance, in steps of d."""


def lane_centres(width: float, sensor_radius: float, overlap: float, n_uavs: int) -> list[float]:
    """x of each lane's centreline [m].

    Example:
        >>> [round(x) for x in lane_centres(6000.0, 800.0, 0.1, 3)]
        [600, 1800, 3000, 4200, 5400]
        >>> len(lane_centres(6000.0, 800.0, 0.1, 7))
        7
    """
    w = 2.0 * sensor_radius * (1.0 - overlap)
    n = max(math.ceil(width / w), n_uavs, 1)
    return [(i + 0.5) * width / n for i in range(n)]


class Sweep:
    """The ``sweep`` planner."""

    name = "sweep"

    def __init__(self, config: PlannerConfig, scenario: Scenario) -> None:
        self.config = config
        self.scenario = scenario
        kin = Kinematics.build(scenario, config.safety.samples)
        self.guard = kin.guard
        self.max_turn = kin.max_turn
        self.candidates = np.linspace(-self.max_turn, self.max_turn, config.safety.candidates)
        self.separation = (
            SeparationGuard(scenario, kin.model, kin.loiter, config.safety.samples)
            if config.safety.separation_guard
            else None
        )
        d = scenario.step_distance
        turn_radius = d / scenario.uav.max_turn
        ly = scenario.area.size[1]
        self.y_ends = (min(2.0 * turn_radius, ly / 2), max(ly - 2.0 * turn_radius, ly / 2))
        self.lanes = lane_centres(
            scenario.area.size[0], scenario.uav.sensor_radius, config.sweep.overlap, scenario.n_uavs
        )
        self.lookahead = LOOKAHEAD_STEPS * d
        self.capture = d
        self._active: NDArray[np.bool_] | None = None
        self._routes: list[list[NDArray[np.float64]]] = []
        self._leg = np.zeros(scenario.n_uavs, dtype=np.int64)
        self._approach: list[NDArray[np.float64] | None] = [None] * scenario.n_uavs

    # ------------------------------------------------------------------ routes
    def _deal(self, poses: NDArray[np.float64], active: NDArray[np.bool_]) -> None:
        """Deal lane blocks to the active UAVs and build each one's waypoint loop."""
        ids = np.flatnonzero(active)
        self._active = active.copy()
        if ids.size == 0:
            return
        blocks = np.array_split(np.arange(len(self.lanes)), max(len(ids), 1))
        y0, y1 = self.y_ends
        entries = []
        for b in blocks:
            xs = [self.lanes[b[0]], self.lanes[b[-1]]]
            entries.append([(x, y) for x in xs for y in (y0, y1)])
        cost = np.array(
            [[min(math.dist(poses[i, :2], e) for e in ent) for ent in entries] for i in ids]
        )
        rows, cols = linear_sum_assignment(cost)
        self._routes = [[] for _ in range(self.scenario.n_uavs)]
        for r, c in zip(rows, cols, strict=True):
            i = ids[r]
            block = list(blocks[c])
            ent = entries[c]
            best = int(np.argmin([math.dist(poses[i, :2], e) for e in ent]))
            if best >= 2:
                block.reverse()
            start_low = ent[best][1] == y0
            route: list[NDArray[np.float64]] = []
            low = start_low
            for lane in block:
                x = self.lanes[lane]
                a, b_ = (y0, y1) if low else (y1, y0)
                route += [np.array([x, a]), np.array([x, b_])]
                low = not low
            # restart in reverse: fly the block back the way it came
            back = []
            for lane in reversed(block):
                x = self.lanes[lane]
                a, b_ = (y0, y1) if low else (y1, y0)
                back += [np.array([x, a]), np.array([x, b_])]
                low = not low
            self._routes[i] = route + back
            self._leg[i] = 1
            self._approach[i] = poses[i, :2].copy()  # fly to the block's entry first

    def _carrot(self, i: int, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        route = self._routes[i]
        n = len(route)
        start = self._approach[i]
        if start is not None:
            ab = route[0] - start
            length = float(np.hypot(*ab))
            s = float(np.dot(xy - start, ab)) / length if length > 1e-9 else length
            if math.dist(xy, route[0]) > self.capture and s < length:
                return start + ab / length * min(max(s, 0.0) + self.lookahead, length)
            self._approach[i] = None
        for _ in range(n):
            a, b = route[(self._leg[i] - 1) % n], route[self._leg[i] % n]
            ab = b - a
            length = float(np.hypot(*ab))
            if length < 1e-9:
                self._leg[i] += 1
                continue
            u = ab / length
            s = float(np.dot(xy - a, u))
            if length - s <= self.capture:
                self._leg[i] += 1
                continue
            return a + u * min(max(s, 0.0) + self.lookahead, length)
        return route[self._leg[i] % n]

    # ------------------------------------------------------------------ protocol
    def plan(self, ctx: PlanningContext, rng: np.random.Generator) -> PlanningResult:
        """This step's commands: pure pursuit along the lanes, then the guarantees."""
        clock = Stopwatch()
        know = ctx.knowledge
        if self._active is None or not np.array_equal(self._active, know.active):
            self._deal(know.poses, know.active)
        n = know.n_uavs
        desired = np.zeros(n)
        for i in np.flatnonzero(know.active).tolist():
            c = self._carrot(i, know.poses[i, :2])
            bearing = math.atan2(c[1] - know.poses[i, 1], c[0] - know.poses[i, 0])
            desired[i] = float(wrap(bearing - know.poses[i, 2]))
        desired = np.clip(desired, -self.max_turn, self.max_turn)
        clock.lap("solve")
        commands = np.zeros(n)
        unsafe = np.zeros(n, dtype=bool)
        sep_unsafe = np.zeros(n, dtype=bool)
        gave_way = np.zeros(n, dtype=bool)
        act = np.flatnonzero(know.active)
        if self.separation is None:
            commands[act], unsafe[act] = guard_commands(
                self.guard, know.poses[act], desired[act], self.candidates
            )
        else:
            delivered = plan_delivery(self.scenario, n, rng)
            rnd = self.separation.begin(
                know.poses, know.active, know.neighbours, delivered, self.guard
            )
            choice = guard_fleet(
                rnd,
                self.guard,
                act,
                desired[act],
                np.zeros(act.size),
                self.candidates,
                lambda r, c: -np.abs(c - desired[act[r]]),
            )
            commands[act] = choice.commands
            unsafe[act] = choice.zone_unsafe
            sep_unsafe[act] = choice.separation_unsafe
            gave_way[act] = choice.gave_way
        clock.lap("guard")
        return PlanningResult.from_commands(
            commands,
            timings=clock.laps,
            unsafe=unsafe,
            separation_unsafe=sep_unsafe,
            gave_way=gave_way,
        )
