"""The hard no-fly-zone and separation guarantees shared by every planner (beyond the paper).

A command passes when the executed step's path never enters a zone radius R_w and, from the
pose it reaches, the UAV can still hold a full-rate loiter circle clear of every zone (so a
safe future always exists). :class:`ZoneGuard` checks commands; :func:`choose_safe` picks,
per UAV, the best candidate under that rule: the best value among the candidates that pass;
else the most viable candidate with a safe step; else the largest clearance, reported as
unsafe. From a pose that passed, the loiter command itself passes again, so once a UAV is in
a safe state it never needs the last resort. :func:`guard_commands` applies the rule to a
planner that only has a preferred command (the sweep, with the guarantee off).

The separation guarantee (:class:`~crsaet.planning.separation.SeparationGuard`,
:class:`~crsaet.planning.separation.SeparationRound`,
:func:`~crsaet.planning.guarding.guard_fleet`) applies the zone rule and keeps every UAV's
committed plan (the step, then a loiter circle) D_safe from its neighbours' committed plans,
deciding in id order; docs/planning.md states what it guarantees and under which
assumptions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crsaet.config import Scenario
from crsaet.geometry.loiter import chord_sagitta, circle_zone_clearance, zone_circle_slack
from crsaet.planning.motion import Loiter, PlanningMotion, StepMotion
from crsaet.planning.objective import segment_distances
from crsaet.planning.round_kernels import zone_kernels
from crsaet.world.zones import zone_arrays

F64 = NDArray[np.float64]


def default_step_model(scenario: Scenario) -> StepMotion:
    """The world's step model for a scenario (SPEC §2)."""
    from crsaet.world.uav import shared_step_model

    return shared_step_model(
        scenario.step_distance, scenario.uav.min_turn_radius, scenario.uav.max_turn
    )


_VIEWS: dict[int, tuple[StepMotion, PlanningMotion, Loiter]] = {}


def model_views(model: StepMotion) -> tuple[PlanningMotion, Loiter]:
    """The planning view and the loiter circles of a step model, built once per model
    object (both are read-only functions of the model; a mission or env reset reuses them).
    """
    hit = _VIEWS.get(id(model))
    if hit is None or hit[0] is not model:  # the model is held, so its id is not reused
        if len(_VIEWS) >= 32:
            _VIEWS.clear()
        hit = (model, PlanningMotion(model), Loiter.from_model(model))
        _VIEWS[id(model)] = hit
    return hit[1], hit[2]


@dataclass(frozen=True)
class Kinematics:
    """What every planner flies with: the step model, its planning view, the loiter
    circles and the zone guard built on them."""

    model: StepMotion
    motion: PlanningMotion
    loiter: Loiter
    guard: ZoneGuard

    @classmethod
    def build(
        cls, scenario: Scenario, samples: int, step_model: StepMotion | None = None
    ) -> Kinematics:
        """For ``scenario`` (``samples`` path pieces per step in the zone check)."""
        model = step_model if step_model is not None else default_step_model(scenario)
        motion, loiter = model_views(model)
        return cls(model, motion, loiter, ZoneGuard(scenario, model, loiter, samples))

    @property
    def max_turn(self) -> float:
        """The largest command [rad] the step model flies (may be below dpsi_max)."""
        return float(self.model.max_turn)


class ZoneGuard:
    """Checks executed steps against the no-fly zones (the hard guarantee).

    Args:
        scenario: zones and fleet parameters.
        model: the world's step model (its exact path samples are checked).
        loiter: the full-rate loiter circles of the fleet.
        samples: path pieces per step.
        kernels: sample the steps by the step model's compiled look-up (the default) or
            by numpy: the same values.

    The step's path is checked on ``samples + 1`` exact samples joined by chords; a path of
    curvature <= 1/R_min leaves a chord of length s by at most ``s^2 / (8 R_min)``, which is
    subtracted from the clearance, so a non-negative clearance is a proof, not a sample.
    """

    def __init__(
        self,
        scenario: Scenario,
        model: StepMotion,
        loiter: Loiter,
        samples: int = 16,
        *,
        kernels: bool = True,
    ) -> None:
        self.model = model
        self.kernels = bool(kernels)
        self.loiter = loiter
        self.samples = int(samples)
        self.centers, self.radius, _ = zone_arrays(scenario.no_fly_zones)
        d, r_min = scenario.step_distance, scenario.uav.min_turn_radius
        self.sagitta = chord_sagitta(d, self.samples, r_min)
        self.circle_slack = zone_circle_slack(d, self.samples, r_min)
        """Subtracted from the circle clearance: the circle's own step then passes."""
        centre_offset = float(np.max(np.hypot(*loiter.centers.T)))
        # Beyond this distance from every zone, any command passes both checks.
        self.horizon = scenario.step_distance + centre_offset + loiter.radius + self.sagitta + 1.0

    @property
    def active(self) -> bool:
        """True when the scenario has zones."""
        return bool(self.centers.shape[0])

    def near(self, poses: F64) -> NDArray[np.bool_]:
        """UAVs ``(k,)`` close enough to a zone to need the check."""
        if not self.active:
            return np.zeros(poses.shape[0], dtype=bool)
        kernel = zone_kernels() if self.kernels else None
        if kernel is not None:  # compiled with numpy's hypot: the same flags
            out = np.empty(poses.shape[0], dtype=bool)
            q = np.ascontiguousarray(poses, dtype=np.float64)
            kernel.near(q, self.centers, self.radius, self.horizon, out, kernel.table)
            return out
        d = np.hypot(poses[:, None, 0] - self.centers[:, 0], poses[:, None, 1] - self.centers[:, 1])
        return np.asarray((d - self.radius).min(axis=1) <= self.horizon)

    def step_clearance(self, poses: F64, commands: F64) -> tuple[F64, F64]:
        """Clearance [m] of the executed steps and the poses they reach.

        Args:
            poses: ``(k, 3)`` start poses; commands: ``(k,)`` [rad].

        Returns:
            ``(k,)`` guaranteed clearance ``min |path - O_f| - R_w`` (negative: the step may
            enter a zone; +inf without zones) and the ``(k, 3)`` end poses.
        """
        path = np.asarray(self.model.paths(poses, commands, self.samples, kernel=self.kernels))
        end = path[:, -1, :]
        if not self.active:
            return np.full(poses.shape[0], np.inf), end
        kernel = zone_kernels() if self.kernels else None
        if kernel is not None and path.ndim == 3 and path.flags.c_contiguous:  # the same
            out = np.empty(path.shape[0])
            kernel.step_clearance(path, self.centers, self.radius, self.sagitta, out)
            return out, end
        x = path[:, :, 0].T
        y = path[:, :, 1].T
        d = segment_distances(x, y, self.centers) - self.radius[:, None, None]
        return np.asarray(d.min(axis=(0, 1)) - self.sagitta), end

    def circle_clearance(self, poses: F64) -> F64:
        """How far [m] each of the two loiter circles from each pose stays outside every zone.

        Args:
            poses: ``(k, 3)``.

        Returns:
            ``(2, k)`` for the circles of ``Loiter.commands`` (left, right); non-negative
            means the UAV can circle there forever, every loiter step passing
            :meth:`step_clearance` (the chord allowances ``circle_slack`` are subtracted;
            +inf without zones).
        """
        kernel = zone_kernels() if self.kernels else None
        if kernel is not None and self.active and poses.ndim == 2:  # compiled, the same
            out = np.empty((2, poses.shape[0]))
            q = poses if poses.dtype == np.float64 else poses.astype(np.float64)
            args = (self.centers, self.radius, self.circle_slack, out, kernel.table)
            kernel.circle_clearance(q, self.loiter.centers, self.loiter.radius, *args)
            return out
        return circle_zone_clearance(
            self.loiter, poses, self.centers, self.radius, self.circle_slack
        )

    def viability(self, poses: F64) -> F64:
        """How far [m] the better loiter circle from each pose stays outside every zone.

        Args:
            poses: ``(k, 3)``.

        Returns:
            ``(k,)``; non-negative means the UAV can circle there forever (+inf without
            zones).
        """
        return np.asarray(self.circle_clearance(poses).max(axis=0))

    def assess(self, poses: F64, commands: F64) -> tuple[F64, F64]:
        """Step clearance and viability after the step, both ``(k,)`` [m]."""
        clear, end = self.step_clearance(poses, commands)
        return clear, self.viability(end)


def choose_safe(
    values: F64, clearance: F64, viability: F64
) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
    """Pick one candidate per UAV under the no-fly-zone rule.

    Args:
        values: ``(u, m)`` objective of each candidate (higher is better).
        clearance: ``(u, m)`` step clearance [m]; viability: ``(u, m)`` [m].

    Returns:
        ``(u,)`` indices and ``(u,)`` unsafe flags. Per UAV: the best value among the
        candidates with a safe step and a safe future; else the most viable candidate with
        a safe step; else the largest clearance, flagged unsafe.
    """
    safe = clearance >= 0.0
    good = safe & (viability >= 0.0)
    by_value = np.argmax(np.where(good, values, -np.inf), axis=1)
    by_future = np.argmax(np.where(safe, viability, -np.inf), axis=1)
    by_clear = np.argmax(clearance, axis=1)
    pick = np.where(good.any(axis=1), by_value, np.where(safe.any(axis=1), by_future, by_clear))
    return pick.astype(np.intp), np.asarray(~safe.any(axis=1))


def guard_commands(
    guard: ZoneGuard, poses: F64, desired: F64, candidates: F64
) -> tuple[F64, NDArray[np.bool_]]:
    """Replace commands that fail the rule by the passing candidate closest to them.

    Args:
        guard: the zone check.
        poses: ``(k, 3)``; desired: ``(k,)`` preferred commands [rad].
        candidates: ``(m,)`` admissible commands examined for the UAVs that fail.

    Returns:
        The commands and the ``(k,)`` unsafe flags.
    """
    commands = desired.copy()
    unsafe = np.zeros(poses.shape[0], dtype=bool)
    near = np.flatnonzero(guard.near(poses))
    if near.size == 0:
        return commands, unsafe
    clear, viab = guard.assess(poses[near], desired[near])
    bad = near[(clear < 0.0) | (viab < 0.0)]
    if bad.size == 0:
        return commands, unsafe
    m = candidates.size
    clear, viab = guard.assess(np.repeat(poses[bad], m, axis=0), np.tile(candidates, bad.size))
    values = -np.abs(candidates[None, :] - desired[bad, None])
    pick, flag = choose_safe(values, clear.reshape(bad.size, m), viab.reshape(bad.size, m))
    commands[bad] = candidates[pick]
    unsafe[bad] = flag
    return commands, unsafe
