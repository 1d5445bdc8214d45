"""Ground-truth target motion (SPEC §3): routine random walk, evasion (Eq. 4-6), borders.

The UAVs never read this state; they only see sensor results.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.config import TargetModelConfig
from crsaet.geometry.angles import wrap


@dataclass
class TargetState:
    """State of every target; inactive (not yet appeared) targets are invisible."""

    position: NDArray[np.float64]
    """``(n, 2)`` [m]."""
    heading: NDArray[np.float64]
    """``(n,)`` [rad]."""
    speed: NDArray[np.float64]
    """``(n,)`` [m/s]; set to 0 once a target is detected."""
    active: NDArray[np.bool_]
    """``(n,)`` appeared."""
    sense_radius: NDArray[np.float64]
    """``(n,)`` R_t [m]."""

    def copy(self) -> TargetState:
        return TargetState(
            self.position.copy(),
            self.heading.copy(),
            self.speed.copy(),
            self.active.copy(),
            self.sense_radius.copy(),
        )


def evasion_direction(
    target_xy: NDArray[np.float64], uav_xy: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Eq. 6: ``sum_i r_ji / |r_ji|^2`` with ``r_ji = p_j - p_i``, normalised.

    Args:
        target_xy: ``(2,)`` target position [m].
        uav_xy: ``(k, 2)`` positions of the UAVs the target senses.

    Returns:
        ``(2,)`` unit vector, or zeros when the sum vanishes (no UAV, or exact symmetry).

    Example:
        >>> evasion_direction(np.array([0.0, 0.0]), np.array([[100.0, 0.0]])).tolist()
        [-1.0, 0.0]
    """
    r = target_xy - uav_xy
    d2 = np.sum(r * r, axis=1)
    d2 = np.where(d2 > 1e-12, d2, 1e-12)
    s = np.sum(r / d2[:, None], axis=0)
    n = float(np.hypot(s[0], s[1]))
    return s / n if n > 1e-15 else np.zeros(2)


def reflect(
    position: NDArray[np.float64], heading: NDArray[np.float64], size: tuple[float, float]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Reflect positions that crossed the border back inside, mirroring the heading."""
    p = position.copy()
    h = heading.copy()
    for axis, length in enumerate(size):
        low = p[:, axis] < 0.0
        high = p[:, axis] > length
        p[low, axis] = -p[low, axis]
        p[high, axis] = 2.0 * length - p[high, axis]
        flip = low | high
        h[flip] = (np.pi - h[flip]) if axis == 0 else -h[flip]
    p = np.clip(p, 0.0, np.asarray(size))  # a move longer than the area itself
    return p, wrap(h)


def step_targets(
    state: TargetState,
    uav_xy: NDArray[np.float64],
    model: TargetModelConfig,
    sensor_radius: float,
    step_seconds: float,
    size: tuple[float, float],
    rng: np.random.Generator,
    *,
    kernel: bool = False,
) -> tuple[TargetState, NDArray[np.bool_]]:
    """Advance every active target by one step.

    Args:
        state: current state (not modified).
        uav_xy: ``(k, 2)`` positions of the active UAVs after their move.
        model: target behaviour options.
        sensor_radius: R_s [m], used only by the paper's literal annulus option.
        step_seconds: T_s [s].
        size: (L_x, L_y) [m].
        rng: the target-motion stream; one normal draw per target per step, whatever
            the targets do, so streams stay aligned across methods.
        kernel: move them by the compiled :func:`motion_kernel` (the same values).

    Returns:
        The new state and a ``(n,)`` mask of the targets that evaded this step.
    """
    new = state.copy()
    n = new.position.shape[0]
    walk = np.asarray(rng.normal(0.0, model.walk_sigma, n) if model.walk_sigma > 0 else np.zeros(n))
    evading = np.zeros(n, dtype=bool)
    moving = np.flatnonzero(new.active & (new.speed > 0.0))
    if moving.size == 0:
        return new, evading
    if kernel:
        _step_compiled(new, evading, moving, walk, uav_xy, model, sensor_radius, step_seconds, size)
        return new, evading
    # Each target moves on its own state and the UAVs' (no target depends on another), so
    # the targets are stepped together, row by row the same elementwise operations.
    direction = np.zeros((moving.size, 2))
    if model.evade and uav_xy.shape[0] > 0:
        rel = uav_xy[None, :, :] - new.position[moving][:, None, :]
        dist = np.sqrt(np.add.reduce(rel * rel, axis=2))  # np.linalg.norm's computation
        near = dist <= new.sense_radius[moving][:, None]
        if model.annulus:
            near &= dist > sensor_radius
        for r in np.flatnonzero(near.any(axis=1)).tolist():
            direction[r] = evasion_direction(new.position[moving[r]], uav_xy[near[r]])
    evades = np.any(direction != 0.0, axis=1)
    step = new.speed[moving] * step_seconds
    for r in np.flatnonzero(evades).tolist():
        j = int(moving[r])
        evading[j] = True
        new.heading[j] = float(np.arctan2(direction[r, 1], direction[r, 0]))
        # slide along the border: a move across it is clipped to the border
        new.position[j] = np.clip(new.position[j] + step[r] * direction[r], 0.0, np.asarray(size))
    walking = moving[~evades]
    if walking.size:
        heading = wrap(new.heading[walking] + walk[walking])
        unit = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
        moved = new.position[walking] + step[~evades][:, None] * unit
        new.position[walking], new.heading[walking] = reflect(moved, heading, size)
    return new, evading


def _step_compiled(
    new: TargetState,
    evading: NDArray[np.bool_],
    moving: NDArray[np.intp],
    walk: NDArray[np.float64],
    uav_xy: NDArray[np.float64],
    model: TargetModelConfig,
    sensor_radius: float,
    step_seconds: float,
    size: tuple[float, float],
) -> None:
    """:func:`step_targets`'s moves by :func:`motion_kernel`, in place on ``new``: the
    transcendental functions (the walk's cosine and sine, the evaders' ``arctan2``, the
    heading wrap) stay numpy's, on every moving target at once (row by row the same)."""
    heading = wrap(new.heading[moving] + walk[moving])  # the walk's heading, if it walks
    evade = model.evade and uav_xy.shape[0] > 0
    direction, evades, flipped = motion_kernel()(
        new.position,
        moving,
        new.sense_radius,
        new.speed,
        step_seconds,
        np.ascontiguousarray(uav_xy, dtype=np.float64),
        evade,
        model.annulus,
        float(sensor_radius),
        float(size[0]),
        float(size[1]),
        heading,
        np.cos(heading),
        np.sin(heading),
    )
    if evades.any():
        ev = moving[evades]
        evading[ev] = True
        new.heading[ev] = np.arctan2(direction[evades, 1], direction[evades, 0])
    walking = ~evades
    if walking.any():
        new.heading[moving[walking]] = wrap(flipped[walking])


@functools.cache
def motion_kernel() -> Callable[..., Any]:
    """The compiled target moves of :func:`step_targets`: ``(position, moving,
    sense_radius, speed, step_seconds, uav_xy, evade, annulus, sensor_radius, l_x, l_y,
    heading, cos, sin) -> (direction, evades, flipped)``.

    Per moving target, the numpy form's operations in its order, without ``fastmath``: the
    UAVs it senses (``sqrt`` of the summed squares), Eq. 6's direction as
    :func:`evasion_direction` sums it (from 0.0, UAV after UAV, as ``np.sum`` over rows)
    and normalises it (``hypot``, the C library's, as numpy's); an evader's move clipped to
    the area (``np.clip``'s rule: NaN stays NaN); a walker's move along the walk's heading
    (its cosine and sine given) reflected at the borders as :func:`reflect` does, heading
    mirrored (``flipped``, before the wrap). Positions are updated in place.
    numba is imported, and the kernel loaded or compiled, on first use.
    """
    import numba

    @numba.njit(cache=True, nogil=True)
    def moves(
        position: Any,
        moving: Any,
        sense_radius: Any,
        speed: Any,
        step_seconds: float,
        uav_xy: Any,
        evade: bool,
        annulus: bool,
        sensor_radius: float,
        l_x: float,
        l_y: float,
        heading: Any,
        cos: Any,
        sin: Any,
    ) -> tuple[Any, Any, Any]:  # pragma: no cover - compiled
        m = moving.size
        direction = np.zeros((m, 2))
        evades = np.zeros(m, dtype=np.bool_)
        flipped = heading.copy()
        k = uav_xy.shape[0]
        for r in range(m):
            j = moving[r]
            px, py = position[j, 0], position[j, 1]
            if evade:
                sx, sy, near = 0.0, 0.0, 0
                for i in range(k):
                    ex, ey = uav_xy[i, 0] - px, uav_xy[i, 1] - py
                    dist = np.sqrt(ex * ex + ey * ey)
                    if dist <= sense_radius[j] and (not annulus or dist > sensor_radius):
                        rx, ry = px - uav_xy[i, 0], py - uav_xy[i, 1]
                        d2 = rx * rx + ry * ry
                        d2 = d2 if d2 > 1e-12 else 1e-12
                        sx, sy = sx + rx / d2, sy + ry / d2  # from 0.0, as np.sum
                        near += 1
                if near:
                    norm = np.hypot(sx, sy)
                    if norm > 1e-15:
                        direction[r, 0], direction[r, 1] = sx / norm, sy / norm
            step = speed[j] * step_seconds
            if direction[r, 0] != 0.0 or direction[r, 1] != 0.0:
                evades[r] = True
                qx = px + step * direction[r, 0]
                qy = py + step * direction[r, 1]
            else:
                qx = px + step * cos[r]
                qy = py + step * sin[r]
                h = heading[r]
                if qx < 0.0:
                    qx, h = -qx, np.pi - h
                elif qx > l_x:
                    qx, h = 2.0 * l_x - qx, np.pi - h
                if qy < 0.0:
                    qy, h = -qy, -h
                elif qy > l_y:
                    qy, h = 2.0 * l_y - qy, -h
                flipped[r] = h
            # both moves end clipped to the area, as np.clip(q, 0, L): NaN stays NaN (no
            # nested compiled helper: numba would miss its cache in every process)
            qx = qx if qx > 0.0 or qx != qx else 0.0
            qy = qy if qy > 0.0 or qy != qy else 0.0
            position[j, 0] = qx if qx < l_x or qx != qx else l_x
            position[j, 1] = qy if qy < l_y or qy != qy else l_y
        return direction, evades, flipped

    # the first call loads (or compiles) the machine code: here, not in a mission's step
    one = np.zeros(1)
    moves(np.zeros((1, 2)), np.zeros(1, np.intp), one, one, 1.0, np.zeros((1, 2)), True,
          False, 1.0, 1.0, 1.0, one, one, one)  # fmt: skip
    return moves
