"""The loiter circles of a step model and the fleet's first committed circles.

Repeating the full-rate command repeats one rigid motion in the UAV's frame, so the UAV
circles a fixed centre (:class:`Loiter`). The separation guarantee (docs/planning.md)
starts every UAV on one of its two circles, chosen in id order by :func:`start_circles`;
scenario validation (:func:`crsaet.config.start_problems`) and the guard
(:class:`crsaet.planning.separation.SeparationGuard`) both call it, so a scenario passes
validation exactly when the guard's own choice is separated. This module sits below the
configuration for that reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crsaet.geometry.compiled import Pieces
from crsaet.geometry.pose import compose

F64 = NDArray[np.float64]

SEPARATION_MARGIN = 1.0
"""Slack [m] added to every separation bound (table interpolation, rounding)."""

LOITER_SAMPLES = 64
"""Path pieces per step on which :meth:`Loiter.from_model` measures the loiter radius."""


class StepMotion(Protocol):
    """The part of :class:`crsaet.world.uav.StepModel` the planners use."""

    step_distance: float
    min_turn_radius: float
    max_turn: float

    @property
    def nodes(self) -> F64: ...

    def advance(self, poses: ArrayLike, dpsi: ArrayLike, *, kernel: bool = False) -> F64: ...

    def rollout(self, poses: ArrayLike, dpsi_seq: ArrayLike) -> F64: ...

    def paths(
        self, poses: ArrayLike, dpsi: ArrayLike, n: int = 16, *, kernel: bool = False
    ) -> F64: ...

    def uniform_table(self, nodes: int = 8193) -> F64: ...

    def path_lookup(self, n: int) -> tuple[Pieces, F64, F64]: ...


# --------------------------------------------------------------------------- motion
@dataclass(frozen=True)
class Loiter:
    """The full-rate turning circles a UAV can hold forever (the terminal safe set).

    Repeating the command ``+dpsi_max`` (or ``-dpsi_max``) repeats one rigid motion in the
    UAV's frame, so the UAV circles a fixed centre. If that circle is clear of a hazard, the
    UAV can stay clear forever from there. The centres are given in the UAV frame (x
    forward, y left).

    Attributes:
        commands: ``(2,)`` the two loiter commands ``(+dpsi_max, -dpsi_max)`` [rad].
        centers: ``(2, 2)`` loiter centres in the UAV frame [m].
        radius: largest distance [m] from a centre to the path flown around it.
    """

    commands: F64
    centers: F64
    radius: float

    @classmethod
    def from_model(cls, model: StepMotion, samples: int = LOITER_SAMPLES) -> Loiter:
        cmds = np.array([model.max_turn, -model.max_turn])
        centers = np.zeros((2, 2))
        radius = 0.0
        for k, cmd in enumerate(cmds):
            out = np.asarray(model.advance(np.zeros(3), cmd), dtype=np.float64)
            th = float(out[2])
            rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
            if abs(th) < 1e-9:  # no rotation: no circle (cannot happen for dpsi_max > 0)
                centers[k] = (np.inf, np.inf)
                radius = np.inf
                continue
            centers[k] = np.linalg.solve(np.eye(2) - rot, out[:2])
            path = np.asarray(model.paths(np.zeros((1, 3)), np.array([cmd]), samples))[0]
            radius = max(radius, float(np.max(np.hypot(*(path[:, :2] - centers[k]).T))))
        return cls(commands=cmds, centers=centers, radius=radius)

    def world_centers(self, x: F64, y: F64, psi: F64) -> tuple[F64, F64]:
        """Loiter centres ``(2, ...)`` x and y [m] of poses ``(...)``."""
        c, s = np.cos(psi), np.sin(psi)
        lx = self.centers[:, 0].reshape((2,) + (1,) * np.ndim(x))
        ly = self.centers[:, 1].reshape((2,) + (1,) * np.ndim(x))
        return compose(x, y, c, s, lx, ly)


@dataclass(frozen=True)
class StartCircles:
    """The fleet's first committed loiter circles, chosen in id order.

    Attributes:
        direction: ``(n,)`` the circle each UAV takes (index into ``Loiter.commands``: 0
            left, 1 right; 0 for inactive UAVs).
        centres: ``(n, 2)`` the centres [m] of the circles taken (NaN for inactive UAVs).
        gap: ``(n,)`` centre distance [m] from each UAV's circle to the nearest circle
            taken before it (+inf for the first active UAV and inactive ones).
        nearest: ``(n,)`` the id of that nearest earlier UAV (-1 when there is none).
        need: the centre distance [m] separated circles need: ``2 circle + distance``.
    """

    direction: NDArray[np.intp]
    centres: F64
    gap: F64
    nearest: NDArray[np.intp]
    need: float

    @property
    def separated(self) -> NDArray[np.bool_]:
        """``(n,)`` each UAV's circle keeps ``need`` from every circle taken before it."""
        return np.asarray(self.gap >= self.need)


def start_circles(
    loiter: Loiter,
    poses: F64,
    active: NDArray[np.bool_],
    circle: float,
    distance: float,
    zone_clearance: F64 | None = None,
) -> StartCircles:
    """The first committed circles of the separation guarantee, in id order.

    Each active UAV takes the circle from its start pose with the larger margin: the smaller
    of its separation margin to the circles already taken (centre distance minus twice
    ``circle`` minus ``distance``) and its zone clearance ``(2, n)`` (ties: left).

    Args:
        loiter: the fleet's loiter circles; poses: ``(n, 3)`` start poses.
        active: ``(n,)``; circle: the loiter radius plus margin [m]; distance: D_safe plus
            margin [m].
        zone_clearance: ``(2, n)`` [m] how far each circle stays outside every zone
            (default: no zones).
    """
    n = poses.shape[0]
    cx, cy = loiter.world_centers(poses[:, 0], poses[:, 1], poses[:, 2])
    centres = np.stack([cx, cy], axis=-1)  # (2, n, 2)
    zc = np.full((2, n), np.inf) if zone_clearance is None else zone_clearance
    out = np.zeros(n, dtype=np.intp)
    chosen = np.full((n, 2), np.nan)
    gaps = np.full(n, np.inf)
    nearest = np.full(n, -1, dtype=np.intp)
    taken: list[F64] = []
    ids: list[int] = []
    for i in np.flatnonzero(active).tolist():
        margin = zc[:, i].copy()
        if taken:
            gap = np.linalg.norm(centres[:, i, None, :] - np.array(taken)[None], axis=-1)
            margin = np.minimum(margin, gap.min(axis=1) - 2.0 * circle - distance)
        out[i] = int(np.argmax(margin))
        if taken:
            k = int(np.argmin(gap[out[i]]))
            gaps[i] = float(gap[out[i], k])
            nearest[i] = ids[k]
        taken.append(centres[out[i], i])
        ids.append(i)
        chosen[i] = centres[out[i], i]
    return StartCircles(out, chosen, gaps, nearest, 2.0 * circle + distance)


def chord_sagitta(step_distance: float, samples: int, min_turn_radius: float) -> float:
    """How far [m] a path of curvature <= 1/R_min leaves its chords of ``d / samples``."""
    piece = float(step_distance) / int(samples)
    return piece * piece / (8.0 * float(min_turn_radius))


def zone_circle_slack(step_distance: float, samples: int, min_turn_radius: float) -> float:
    """How far [m] beyond a zone a loiter circle must stay for its own step to pass.

    The zone step check (:class:`crsaet.planning.safety.ZoneGuard`) joins ``samples + 1``
    exact path samples by chords and subtracts their sagitta; the loiter radius is the
    largest distance of :data:`LOITER_SAMPLES` + 1 samples from the centre, which the
    continuous path exceeds by at most their sagitta. A circle clear of a zone by both
    sagittas therefore has a loiter step that passes the step check: the zone rule's
    fallback (continue the circle) always passes (docs/planning.md).
    """
    return chord_sagitta(step_distance, samples, min_turn_radius) + chord_sagitta(
        step_distance, LOITER_SAMPLES, min_turn_radius
    )


def circle_zone_clearance(
    loiter: Loiter, poses: F64, centers: F64, radius: F64, slack: float
) -> F64:
    """How far [m] each of the two loiter circles from each pose stays outside every zone.

    Args:
        loiter: the loiter circles; poses: ``(k, 3)``.
        centers: ``(F, 2)`` zone centres [m]; radius: ``(F,)`` hard radii R_w [m].
        slack: subtracted [m] so that a non-negative clearance lets the circle's own step
            pass the zone step check (:func:`zone_circle_slack`).

    Returns:
        ``(2, k)`` for the circles of ``Loiter.commands`` (left, right); non-negative means
        the UAV can circle there forever, each step passing the zone rule (+inf without
        zones).
    """
    if not centers.shape[0]:
        return np.full((2, poses.shape[0]), np.inf)
    cx, cy = loiter.world_centers(poses[:, 0], poses[:, 1], poses[:, 2])  # (2, k)
    d = np.hypot(cx[..., None] - centers[:, 0], cy[..., None] - centers[:, 1])
    return np.asarray((d - radius - loiter.radius).min(axis=-1) - slack)
