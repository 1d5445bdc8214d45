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
    if kernel and _step_compiled(
        new, evading, moving, walk, uav_xy, model, sensor_radius, step_seconds, size
    ):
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
) -> bool:
    """:func:`step_targets`'s moves by :func:`motion_kernel`, in place on ``new``; False
    (nothing changed) without numpy's loops, for the numpy form to move them."""
    kernel = motion_kernel()
    if kernel is None:
        return False
    step_moving, table = kernel
    step_moving(
        new.position,
        new.heading,
        moving,
        walk,
        new.sense_radius,
        new.speed,
        step_seconds,
        np.ascontiguousarray(uav_xy, dtype=np.float64),
        model.evade and uav_xy.shape[0] > 0,
        model.annulus,
        float(sensor_radius),
        float(size[0]),
        float(size[1]),
        evading,
        table,
    )
    return True


@functools.cache
def motion_kernel() -> tuple[Callable[..., Any], NDArray[np.int64]] | None:
    """:func:`crsaet.world.target_kernel.step_moving`, the compiled moves of
    :func:`step_targets`, and its table of numpy's loops (numba is imported, and the kernel
    loaded or compiled, on first use); None without numpy's loops."""
    from crsaet.geometry.compiled import with_loops
    from crsaet.world.target_kernel import LOOPS, step_moving

    kernel = with_loops(step_moving, LOOPS)
    if kernel is not None:  # the first call loads (or compiles) the machine code now
        one, ids = np.zeros(1), np.zeros(1, np.intp)
        step_moving(np.zeros((1, 2)), one.copy(), ids, one, one, one, 1.0, np.zeros((1, 2)),
                    True, False, 1.0, 1.0, 1.0, np.zeros(1, np.bool_), kernel[1])  # fmt: skip
    return kernel
