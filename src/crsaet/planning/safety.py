"""The hard no-fly-zone guarantee shared by the planners (SPEC §7, beyond the paper).

A command is *viable* when the step it executes stays outside every zone's radius R_w and,
after it, the UAV can still hold a full-rate turn (left or right) for a whole circle without
entering a zone: that circle is a loop the UAV may fly forever, so from a viable state a safe
future always exists. The filter keeps a planner's command when it is viable, otherwise
takes the viable candidate closest to it; if no candidate is viable, it takes the one with
the largest clearance and reports the UAV as unsafe.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from crsaet.config import Scenario
from crsaet.world.uav import StepModel
from crsaet.world.zones import clearance, zone_arrays

CANDIDATES = 33
"""Admissible first commands examined when a command is not viable."""
SAMPLES = 8
"""Path samples per step in the clearance checks."""


class SafetyFilter:
    """Filters heading-change commands so executed paths never enter a zone."""

    def __init__(self, scenario: Scenario, step_model: StepModel | None = None) -> None:
        self.step_model = step_model or StepModel(
            scenario.step_distance, scenario.uav.min_turn_radius, scenario.uav.max_turn
        )
        self.max_turn = scenario.uav.max_turn
        self.centers, self.radius, _ = zone_arrays(scenario.no_fly_zones)
        self.n_escape = math.ceil(2.0 * math.pi / self.max_turn)
        self.reach = (self.n_escape + 1) * scenario.step_distance

    def margin(self, poses: NDArray[np.float64], commands: NDArray[np.float64]) -> NDArray[np.float64]:
        """Viability margin [m] of ``commands`` from ``poses`` (both ``(k, ...)``).

        The minimum of the executed step's clearance and the better of the two escape
        circles' clearance; positive means viable.
        """
        sm = self.step_model
        first = sm.paths(poses, commands, SAMPLES)
        step_clear = clearance(first[:, :, :2], self.centers, self.radius)
        best_escape = np.full(poses.shape[0], -np.inf)
        for sign in (-1.0, 1.0):
            pose = first[:, -1, :]
            worst = np.full(poses.shape[0], np.inf)
            turn = np.full(poses.shape[0], sign * self.max_turn)
            for _ in range(self.n_escape):
                seg = sm.paths(pose, turn, SAMPLES)
                worst = np.minimum(worst, clearance(seg[:, :, :2], self.centers, self.radius))
                pose = seg[:, -1, :]
            best_escape = np.maximum(best_escape, worst)
        return np.minimum(step_clear, best_escape)

    def filter(
        self,
        poses: NDArray[np.float64],
        desired: NDArray[np.float64],
        active: NDArray[np.bool_],
        score: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Make every active UAV's command viable.

        Args:
            poses: ``(n, 3)`` current poses.
            desired: ``(n,)`` planners' commands [rad].
            active: ``(n,)`` only active UAVs are filtered.
            score: optional ``(n, CANDIDATES)`` preference of each candidate of
                :meth:`candidates` (higher is better); default: closeness to ``desired``.

        Returns:
            The filtered commands and the ``(n,)`` mask of UAVs left with no viable command.
        """
        commands = np.clip(np.where(active, desired, 0.0), -self.max_turn, self.max_turn)
        unsafe = np.zeros(poses.shape[0], dtype=bool)
        if self.centers.shape[0] == 0:
            return commands, unsafe
        near = np.min(np.linalg.norm(poses[:, None, :2] - self.centers, axis=-1)
                      - self.radius, axis=1) <= self.reach
        check = np.flatnonzero(active & near)
        if check.size == 0:
            return commands, unsafe
        ok = self.margin(poses[check], commands[check]) > 0.0
        redo = check[~ok]
        if redo.size == 0:
            return commands, unsafe
        cand = self.candidates()
        k = cand.size
        margins = self.margin(np.repeat(poses[redo], k, axis=0), np.tile(cand, redo.size))
        margins = margins.reshape(redo.size, k)
        if score is None:
            pref = -np.abs(cand[None, :] - commands[redo, None])
        else:
            pref = score[redo]
        viable = margins > 0.0
        pick = np.where(viable.any(axis=1),
                        np.argmax(np.where(viable, pref, -np.inf), axis=1),
                        np.argmax(margins, axis=1))
        commands[redo] = cand[pick]
        unsafe[redo] = ~viable.any(axis=1)
        return commands, unsafe

    def candidates(self) -> NDArray[np.float64]:
        """The admissible first commands examined, ``(CANDIDATES,)`` [rad]."""
        return np.linspace(-self.max_turn, self.max_turn, CANDIDATES)
