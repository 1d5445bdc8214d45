"""The belief layer's compiled kernels (imported on first use only; numba, ``cache=True``).

:func:`bump_values` and :func:`apply_bumps` are :func:`crsaet.belief.reports.report_bump`'s
values and :func:`crsaet.belief.reports.apply_reports` (the same operations in their order,
numpy's own ``exp`` loop, :mod:`crsaet.geometry.ufunc_loops`); numba's cache checks this
file only: after an edit of :func:`crsaet.geometry.ufunc_loops.call1`, clear the cache.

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

from crsaet.geometry.ufunc_loops import call1

LOOPS = ("exp",)
"""The rows of the table :func:`bump_values` takes (:func:`crsaet.geometry.ufunc_loops.loops`)."""
EXP = 0


@numba.njit(cache=True, nogil=True)
def cell_xy(
    x: float, y: float, dx: float, dy: float, nx: int, ny: int
) -> tuple[int, int]:  # pragma: no cover - compiled
    """The column and row of the cell holding ``(x, y)``, clamped to the grid: what
    :meth:`Grid.cell_at <crsaet.geometry.grid.Grid.cell_at>` computes (``floor(x / dx)``),
    for one point in compiled code."""
    ix = min(max(int(np.floor(x / dx)), 0), nx - 1)
    iy = min(max(int(np.floor(y / dy)), 0), ny - 1)
    return ix, iy


@numba.njit(cache=True, nogil=True)
def bump_values(
    x0: int,
    y0: int,
    dx: float,
    dy: float,
    px: float,
    py: float,
    amplitude: float,
    scale: float,
    out: Any,
    table: Any,
) -> None:  # pragma: no cover - compiled
    """``out`` ``(rows, columns)``: ``amplitude * exp(-d2 / scale)`` over the cells from
    ``(x0, y0)``, ``d2`` the squared distance of each cell centre ``((x + 0.5) dx, (y + 0.5)
    dy)`` to ``(px, py)`` (the sum of its two squares), with the loops ``table`` of
    :data:`LOOPS`."""
    rows, cols = out.shape[0], out.shape[1]
    arg = np.empty(rows * cols)
    for r in range(rows):
        cy = (y0 + r + 0.5) * dy - py
        for c in range(cols):
            cx = (x0 + c + 0.5) * dx - px
            arg[r * cols + c] = -(cx * cx + cy * cy) / scale
    e = np.empty(rows * cols)
    call1(table[EXP, 0], table[EXP, 1], arg, e)
    for r in range(rows):
        for c in range(cols):
            out[r, c] = amplitude * e[r * cols + c]


@numba.njit(cache=True, nogil=True)
def apply_bumps(
    prob: Any, bits: Any, order: Any, nx: int, boxes: Any, values: Any, starts: Any
) -> None:  # pragma: no cover - compiled
    """:func:`crsaet.belief.reports.apply_reports` of the bumps on ``boxes`` (rows ``[y0,
    y1)``, columns ``[x0, x1)``) with ``values`` from ``starts`` (row-major), in order,
    into the rows ``order`` of ``prob``; a row that holds, bit for bit (``bits``:
    ``prob.view(np.uint64)``, before the update), the row before it in ``order`` takes that
    row's result."""
    n = order.shape[0]
    repeats = np.zeros(n, dtype=np.bool_)
    for k in range(1, n):
        a, b = order[k - 1], order[k]
        same = True
        for c in range(bits.shape[1]):
            if bits[a, c] != bits[b, c]:
                same = False
                break
        repeats[k] = same
    for k in range(n):
        i = order[k]
        if repeats[k]:
            prob[i, :] = prob[order[k - 1], :]
            continue
        flat = prob[i]
        y0, y1, x0, x1 = boxes[0, 0], boxes[0, 1], boxes[0, 2], boxes[0, 3]
        w = x1 - x0
        inside = np.empty((y1 - y0) * w)
        for y in range(y0, y1):
            for x in range(x0, x1):
                inside[(y - y0) * w + x - x0] = flat[y * nx + x]
        for c in range(flat.shape[0]):
            if flat[c] < 0.5:
                flat[c] = 1.0 - (1.0 - flat[c])
        for y in range(y0, y1):
            for x in range(x0, x1):
                t = (y - y0) * w + x - x0
                flat[y * nx + x] = 1.0 - (1.0 - inside[t]) * (1.0 - values[starts[0] + t])
        for b in range(1, boxes.shape[0]):
            y0, y1, x0, x1 = boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3]
            w = x1 - x0
            for y in range(y0, y1):
                for x in range(x0, x1):
                    v = values[starts[b] + (y - y0) * w + x - x0]
                    flat[y * nx + x] = 1.0 - (1.0 - flat[y * nx + x]) * (1.0 - v)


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
        cx, cy = cell_xy(zx, zy, dx, dy, nx, ny)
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
