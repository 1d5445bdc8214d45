"""The belief layer's compiled kernels (imported on first use only; numba, ``cache=True``).

:func:`graph` is :func:`crsaet.belief.comms.neighbour_graph`: the distance
``sqrt(dx^2 + dy^2)`` (``np.linalg.norm``'s computation) of every pair, within the radius,
both active, no loops; the same comparisons on the same values.

:func:`gate_peaks` does, gate by gate, the floating-point operations of
:func:`crsaet.belief.tracks.gate_peaks_reference` in its order (no ``fastmath``), and picks
the cell ``np.argmax`` picks (the first of the largest scores; the first NaN if any), so the
two return the same cells (``tests/belief/test_belief_tracks.py`` holds them to it).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def graph(xy: Any, active: Any, radius: float, out: Any) -> None:  # pragma: no cover
    """Fill ``out`` ``(n, n)``: the adjacency of :func:`crsaet.belief.comms.neighbour_graph`."""
    n = xy.shape[0]
    for i in range(n):
        for j in range(n):
            dx = xy[i, 0] - xy[j, 0]
            dy = xy[i, 1] - xy[j, 1]
            out[i, j] = i != j and np.sqrt(dx * dx + dy * dy) <= radius and active[i] and active[j]


@numba.njit(cache=True, nogil=True)
def gate_peaks(
    prob: Any,
    rows: Any,
    centres: Any,
    rad2: Any,
    prefer: Any,
    has_prefer: bool,
    nx: int,
    ny: int,
    dx: float,
    dy: float,
    rx: int,
    ry: int,
    scale: float,
    out: Any,
) -> None:  # pragma: no cover - compiled
    """``out[g]``: the flat cell of gate ``g``'s best score on map ``prob[rows[g]]``."""
    for g in range(rows.shape[0]):
        p = prob[rows[g]]
        zx, zy = centres[g, 0], centres[g, 1]
        cx = min(max(int(np.floor(zx / dx)), 0), nx - 1)
        cy = min(max(int(np.floor(zy / dy)), 0), ny - 1)
        best = 0.0
        best_cell = -1
        for oy in range(-ry, ry + 1):
            gy = cy + oy
            py = (gy + 0.5) * dy
            for ox in range(-rx, rx + 1):
                gx = cx + ox
                px = (gx + 0.5) * dx
                ax = px - zx
                ay = py - zy
                d2 = ax * ax + ay * ay
                ok = (0 <= gx < nx) and (0 <= gy < ny) and d2 <= rad2[g]
                if ox == 0 and oy == 0:
                    ok = True  # the cell containing the centre is always a candidate
                if has_prefer:
                    bx = px - prefer[g, 0]
                    by = py - prefer[g, 1]
                    d2 = bx * bx + by * by
                cell = min(max(gy, 0), ny - 1) * nx + min(max(gx, 0), nx - 1)
                score = p[cell] - 1e-9 * d2 / scale if ok else -np.inf
                if best_cell < 0:
                    best, best_cell = score, cell
                elif best == best and (score > best or score != score):
                    best, best_cell = score, cell  # np.argmax: the first NaN wins
        out[g] = best_cell
