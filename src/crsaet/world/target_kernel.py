"""The compiled target motion (imported on first use: imports numba).

:func:`step_moving` is :func:`crsaet.world.targets.step_targets`'s numpy form for the
moving targets in one call: the walk's heading wrapped, its cosine and sine, the moves of
:func:`moves`, the evaders' headings (``arctan2`` of their direction) and the walkers'
mirrored headings wrapped, with numpy's own ``cos``, ``sin``, ``arctan2`` and ``remainder``
loops (:mod:`crsaet.geometry.ufunc_loops`). The same floating-point operations in the same
order, without ``fastmath``, so the targets move as the numpy form moves them, bit for bit
(tests/world/test_targets.py). numba's cache checks this file only: after an edit of
:func:`crsaet.geometry.ufunc_loops.call1`, ``call2`` or :func:`crsaet.geometry.lookup.wrap`
(the heading wrap it shares with the step model), clear the cache.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from crsaet.geometry.lookup import wrap
from crsaet.geometry.ufunc_loops import call1, call2

LOOPS = ("cos", "sin", "arctan2", "remainder")
"""The rows of the table :func:`step_moving` takes (:func:`crsaet.geometry.ufunc_loops.loops`)."""
COS, SIN, ARCTAN2, REMAINDER = 0, 1, 2, 3


@numba.njit(cache=True, nogil=True)
def step_moving(
    position: Any,
    heading: Any,
    moving: Any,
    walk: Any,
    sense_radius: Any,
    speed: Any,
    step_seconds: float,
    uav_xy: Any,
    evade: bool,
    annulus: bool,
    sensor_radius: float,
    l_x: float,
    l_y: float,
    evading: Any,
    table: Any,
) -> None:  # pragma: no cover - compiled
    """Move the targets ``moving`` in place (``position``, ``heading``) and mark the
    evaders in ``evading``, with the loops ``table`` of :data:`LOOPS`."""
    m = moving.shape[0]
    h = np.empty(m)
    for r in range(m):
        h[r] = heading[moving[r]] + walk[moving[r]]
    wrap(h, table[REMAINDER, 0], table[REMAINDER, 1])  # the walk's heading, if it walks
    c, s = np.empty(m), np.empty(m)
    call1(table[COS, 0], table[COS, 1], h, c)
    call1(table[SIN, 0], table[SIN, 1], h, s)
    direction, evades, flipped = moves(
        position, moving, sense_radius, speed, step_seconds, uav_xy, evade, annulus,
        sensor_radius, l_x, l_y, h, c, s,
    )  # fmt: skip
    n_ev = 0
    for r in range(m):
        n_ev += 1 if evades[r] else 0
    ys, xs, ev = np.empty(n_ev), np.empty(n_ev), np.empty(n_ev)
    wk = np.empty(m - n_ev)
    a, b = 0, 0
    for r in range(m):
        if evades[r]:
            ys[a], xs[a] = direction[r, 1], direction[r, 0]
            a += 1
        else:
            wk[b] = flipped[r]
            b += 1
    call2(table[ARCTAN2, 0], table[ARCTAN2, 1], ys, xs, ev)
    wrap(wk, table[REMAINDER, 0], table[REMAINDER, 1])
    a, b = 0, 0
    for r in range(m):
        j = moving[r]
        if evades[r]:
            evading[j] = True
            heading[j] = ev[a]
            a += 1
        else:
            heading[j] = wk[b]
            b += 1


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
    """The target moves of :func:`crsaet.world.targets.step_targets`: ``(position, moving,
    sense_radius, speed, step_seconds, uav_xy, evade, annulus, sensor_radius, l_x, l_y,
    heading, cos, sin) -> (direction, evades, flipped)``.

    Per moving target, the numpy form's operations in its order, without ``fastmath``: the
    UAVs it senses (``sqrt`` of the summed squares), Eq. 6's direction as
    :func:`evasion_direction` sums it (from 0.0, UAV after UAV, as ``np.sum`` over rows)
    and normalises it (``hypot``, the C library's, as numpy's); an evader's move clipped to
    the area (``np.clip``'s rule: NaN stays NaN); a walker's move along the walk's heading
    (its cosine and sine given) reflected at the borders as :func:`reflect` does, heading
    mirrored (``flipped``, before the wrap). Positions are updated in place.
    """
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
