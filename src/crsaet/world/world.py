"""The ground truth of one mission: UAVs, targets, zones.

The world is the only holder of the targets' true state. The engine reads it for sensing,
for the detection check and for metrics; the stages never see it. The one exception is the
truth-fed tracker that a reference method (the ``oracle``) chooses (:mod:`crsaet.sim.truth`),
marked as a reference in every output.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.config import Scenario
from crsaet.world.events import StepEvents
from crsaet.world.replay import Segment, scenario_segments, step_replayed
from crsaet.world.sensor import Observation, Readings, sense, split
from crsaet.world.targets import TargetState, step_targets
from crsaet.world.uav import shared_step_model
from crsaet.world.zones import clearance, zone_arrays

PATH_SAMPLES = 16
"""Pieces per step of each executed path (for the zone check, separation and plots):
125 m / 16 = 7.8 m of flight between samples, within the 10 m the separation metric needs."""


@dataclass(frozen=True)
class WorldStep:
    """What one step of the ground truth produced (:meth:`World.step`)."""

    paths: NDArray[np.float64]
    """``(n_uav, PATH_SAMPLES + 1, 3)`` sampled executed paths (inactive UAVs hold)."""
    flew: NDArray[np.bool_]
    """``(n_uav,)`` the UAVs that were active, and flew, this step."""
    nfz_entries: int
    """Number of UAVs whose path entered a zone's radius R_w."""
    observations: list[Observation]
    """The sensor readings at the new poses, one per active UAV."""
    sensed: Readings
    """The same readings as one batch (the observations are views of its arrays)."""


@functools.cache
def flight_kernel() -> tuple[Callable[..., Any], NDArray[np.int64]] | None:
    """:func:`crsaet.world.flight_kernel.fly`, the compiled :meth:`World.move_uavs`, and
    its table of numpy's loops (numba is imported, and the kernel loaded or compiled, on
    first use); None without numpy's loops."""
    from crsaet.geometry.compiled import first_call_table, with_loops
    from crsaet.world.flight_kernel import LOOPS, fly

    kernel = with_loops(fly, LOOPS)
    if kernel is not None:  # the first call loads (or compiles) the machine code now
        pieces, t3 = first_call_table()
        none = np.zeros(1, dtype=bool)
        fly(np.zeros((1, 3)), np.zeros(1), none, *pieces, t3, t3, np.zeros((1, 2)),
            np.zeros(1), np.empty((1, 1, 3)), none.copy(), kernel[1])  # fmt: skip
    return kernel


class World:
    """Ground-truth state and its step functions."""

    def __init__(self, scenario: Scenario, *, kernels: bool = True) -> None:
        self.scenario = scenario
        self.kernels = kernels
        """Fly the UAVs, sense and move the targets by the compiled kernels (the step
        model's table look-up, ``sense``'s footprints, ``step_targets``' moves): the same
        values."""
        self.grid = scenario.grid
        self.step_model = shared_step_model(
            scenario.step_distance, scenario.uav.min_turn_radius, scenario.uav.max_turn
        )
        self.uav_poses = np.array(
            [[u.position[0], u.position[1], u.heading] for u in scenario.uavs], dtype=np.float64
        )
        self.uav_active = np.ones(scenario.n_uavs, dtype=bool)
        self.targets = TargetState(
            position=np.array([t.position for t in scenario.targets], dtype=np.float64),
            heading=np.array([t.heading for t in scenario.targets], dtype=np.float64),
            speed=np.array([t.speed for t in scenario.targets], dtype=np.float64),
            active=np.zeros(scenario.n_targets, dtype=bool),
            sense_radius=np.array([t.sense_radius for t in scenario.targets]),
        )
        self.detected = np.zeros(scenario.n_targets, dtype=bool)
        self.zone_centers, self.zone_radius, _ = zone_arrays(scenario.no_fly_zones)
        self.entered = np.zeros(scenario.n_uavs, dtype=bool)
        """UAVs whose last executed path entered a zone's radius R_w."""
        self.replay: list[Segment] | None = (
            scenario_segments(scenario) if scenario.target_model.replay is not None else None
        )
        self.replayed = np.zeros(scenario.n_targets, dtype=np.int64)

    def apply_events(self, events: StepEvents) -> None:
        """Fail UAVs and activate targets due at this step."""
        for i in events.failures:
            self.uav_active[i] = False
        for j in events.appearances:
            self.targets.active[j] = True

    def step(
        self,
        commands: NDArray[np.float64],
        step: int,
        target_rng: np.random.Generator,
        sensing_rng: np.random.Generator,
    ) -> WorldStep:
        """One step of the ground truth: the UAVs fly, the targets move, the sensors read.

        Args:
            commands: ``(n_uav,)`` heading changes [rad] (clamped by the step model).
            step: the step k (stamped on the observations).
            target_rng: the targets' random stream (routine walk, evasion).
            sensing_rng: the sensors' random stream (misses, false alarms).
        """
        flew = self.uav_active.copy()
        paths, entries = self.move_uavs(commands)
        self.move_targets(target_rng)
        fleet = self.scenario.uav
        ids = np.flatnonzero(self.uav_active)
        sensed = sense(
            self.grid,
            self.uav_poses[ids, :2],
            ids,
            self.target_cells(),
            fleet.sensor_radius,
            fleet.detection_prob,
            fleet.false_alarm_prob,
            sensing_rng,
            kernel=self.kernels,
        )
        return WorldStep(paths, flew, entries, split(sensed, step), sensed)

    def move_uavs(self, commands: NDArray[np.float64]) -> tuple[NDArray[np.float64], int]:
        """Fly every active UAV one step with its heading-change command.

        Returns:
            The sampled executed paths ``(n_uav, PATH_SAMPLES + 1, 3)`` (inactive UAVs hold
            their pose) and the number of UAVs whose path entered a zone's radius R_w.
        """
        active = self.uav_active
        kernel = flight_kernel() if self.kernels else None
        if kernel is not None:  # compiled, the same paths and entries
            fly, table = kernel
            pieces, node, slope = self.step_model.path_lookup(PATH_SAMPLES)
            n = active.size
            paths = np.empty((n, PATH_SAMPLES + 1, 3))
            entered = np.empty(n, dtype=bool)
            q = np.ascontiguousarray(self.uav_poses, dtype=np.float64)
            a = np.ascontiguousarray(commands, dtype=np.float64)
            args = (*pieces, node, slope, self.zone_centers, self.zone_radius, paths, entered)
            if fly(q, a, active, *args, table):
                self.uav_poses = paths[:, -1, :].copy()
                self.entered = entered
                return paths, int(np.count_nonzero(entered))
        paths = np.repeat(self.uav_poses[:, None, :], PATH_SAMPLES + 1, axis=1)
        if active.any():
            paths[active] = self.step_model.paths(
                self.uav_poses[active], commands[active], PATH_SAMPLES, kernel=self.kernels
            )
        self.uav_poses = paths[:, -1, :].copy()
        self.entered = np.zeros(active.size, dtype=bool)
        if self.zone_centers.shape[0] and active.any():
            clear = clearance(paths[active][:, :, :2], self.zone_centers, self.zone_radius)
            self.entered[active] = clear < 0.0
        return paths, int(np.count_nonzero(self.entered))

    def move_targets(self, rng: np.random.Generator) -> None:
        """Advance the targets (routine, replayed or evasion, from the UAVs' new positions)."""
        sc = self.scenario
        if self.replay is not None:
            self.targets, _ = step_replayed(
                self.targets,
                self.uav_poses[self.uav_active, :2],
                sc.target_model,
                self.replay,
                self.replayed,
                sc.uav.sensor_radius,
                sc.step_seconds,
                sc.area.size,
                rng,
            )
            return
        self.targets, _ = step_targets(
            self.targets,
            self.uav_poses[self.uav_active, :2],
            sc.target_model,
            sc.uav.sensor_radius,
            sc.step_seconds,
            sc.area.size,
            rng,
            kernel=self.kernels,
        )

    def mark_detected(self, found: NDArray[np.bool_]) -> None:
        """Detected targets stop for the rest of the mission."""
        self.detected |= found
        self.targets.speed[self.detected] = 0.0

    def target_cells(self) -> NDArray[np.int64]:
        """Cells holding an active target."""
        grid = self.grid
        return grid.cell_at(self.targets.position[self.targets.active])
