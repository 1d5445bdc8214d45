"""The compiled flight of the UAVs (imported on first use: imports numba).

:func:`fly` is :meth:`World.move_uavs <crsaet.world.world.World.move_uavs>`'s numpy form
in one call: the active UAVs' executed paths by the step model's look-up
(:func:`crsaet.geometry.lookup.poses`, with numpy's own loops), the inactive UAVs holding
their pose, and the zone check of :func:`crsaet.world.zones.clearance` (``sqrt(dx^2 +
dy^2) - R_w``, as ``np.linalg.norm`` computes it; the minimum propagates NaN, as ``np.min``).
The same floating-point operations in the same order, without ``fastmath``, so the paths and
the entries are the numpy form's bit for bit (tests/world/test_world.py). numba's cache
checks this file only: after an edit of :mod:`crsaet.geometry.lookup` or
:func:`crsaet.geometry.ufunc_loops.call1` / ``call2``, clear the cache.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from crsaet.geometry.lookup import LOOPS as LOOKUP_LOOPS
from crsaet.geometry.lookup import poses

LOOPS = LOOKUP_LOOPS
"""The rows of the table :func:`fly` takes: the look-up's own (it passes the table on)."""


@numba.njit(cache=True, nogil=True)
def fly(
    q: Any,
    commands: Any,
    active: Any,
    max_turn: float,
    break_hi: Any,
    start: Any,
    inv_width: Any,
    last: Any,
    offset: Any,
    node: Any,
    slope: Any,
    centers: Any,
    radius: Any,
    paths: Any,
    entered: Any,
    table: Any,
) -> bool:  # pragma: no cover - compiled
    """Fill ``paths`` ``(n, S, 3)`` from the poses ``q`` ``(n, 3)`` and ``entered``
    ``(n,)`` (False where inactive or no zone); False (``paths`` incomplete) at a NaN
    command of an active UAV, which the caller leaves to numpy."""
    n, s = q.shape[0], node.shape[1]
    k = 0
    for i in range(n):
        if active[i]:
            k += 1
    rows = np.empty(k, np.intp)
    mine, a = np.empty((k, 3)), np.empty(k)
    r = 0
    for i in range(n):
        if active[i]:
            rows[r] = i
            mine[r, 0], mine[r, 1], mine[r, 2] = q[i, 0], q[i, 1], q[i, 2]
            a[r] = commands[i]
            r += 1
    out = np.empty((k, s, 3))
    if k and not poses(a, max_turn, break_hi, start, inv_width, last, offset, mine, node,
                       slope, out, table):  # fmt: skip
        return False
    for i in range(n):
        entered[i] = False
        if not active[i]:
            for t in range(s):
                paths[i, t, 0], paths[i, t, 1], paths[i, t, 2] = q[i, 0], q[i, 1], q[i, 2]
    f = centers.shape[0]
    for r in range(k):
        i = rows[r]
        low = np.inf
        for t in range(s):
            x, y = out[r, t, 0], out[r, t, 1]
            paths[i, t, 0], paths[i, t, 1], paths[i, t, 2] = x, y, out[r, t, 2]
            for z in range(f):
                dx = x - centers[z, 0]
                dy = y - centers[z, 1]
                d = np.sqrt(dx * dx + dy * dy) - radius[z]
                if d < low or np.isnan(d):
                    low = d
        entered[i] = f > 0 and low < 0.0
    return True
