"""The numba kernels of the prediction stage, compiled on first use and cached on disk.

This module imports numba; :mod:`crsaet.prediction.stencil` and
:mod:`crsaet.prediction.directional` import it only when a kernel is first needed. Every
kernel does the floating-point operations of its numpy reference in the same order (no
``fastmath``, so no reassociation or fused multiply-add): the results are the same bits.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

# Taps are the 9 weights of the 3 x 3 correlation in C order (source rows y-1, y, y+1;
# columns x-1, x, x+1); `on` marks those ndimage keeps. Every cell sums, from 0.0,
# ``w_t p_t`` over its kept taps in that order, then ``s - D p``, ``* c``, ``+ p``.


@numba.njit(cache=True, nogil=True)
def uniform_value(v: float, w: Any, on: Any, d: float, c: float) -> float:  # pragma: no cover
    # one cell whose sources all hold v
    s = 0.0
    for t in range(9):
        if on[t]:
            s += w[t] * v
    s = s - d * v
    s *= c
    return s + v


@numba.njit(cache=True, nogil=True)
def ring_rows(
    p: Any, w: Any, deg: Any, c: float, y0: int, y1: int, x0: int, x1: int, out: Any
) -> None:  # pragma: no cover - compiled
    # `inner_rows` when the 8 neighbours are kept and the centre is not (the isotropic
    # 8-connected graph, DG-Prediction's stencil): written out, twice as fast
    w0, w1, w2, w3, w5, w6, w7, w8 = w[0], w[1], w[2], w[3], w[5], w[6], w[7], w[8]
    n = x1 - x0
    for y in range(y0, y1):
        # row slices indexed from 0 (about twice as fast as indexing the rows at x)
        a, m, z = p[y - 1, x0 - 1 : x1 + 1], p[y, x0 - 1 : x1 + 1], p[y + 1, x0 - 1 : x1 + 1]
        d, o = deg[y, x0:x1], out[y, x0:x1]
        for k in range(n):
            pm = m[k + 1]
            s = 0.0
            s += w0 * a[k]
            s += w1 * a[k + 1]
            s += w2 * a[k + 2]
            s += w3 * m[k]
            s += w5 * m[k + 2]
            s += w6 * z[k]
            s += w7 * z[k + 1]
            s += w8 * z[k + 2]
            s = s - d[k] * pm
            s *= c
            o[k] = s + pm


@numba.njit(cache=True, nogil=True)
def inner_rows(
    p: Any, w: Any, on: Any, deg: Any, c: float, y0: int, y1: int, x0: int, x1: int, out: Any
) -> None:  # pragma: no cover - compiled
    # cells with every tap inside the grid: the sum in registers, the kept taps by
    # selects on loop-invariant flags (so the loop vectorises across cells)
    w0, w1, w2, w3, w4, w5, w6, w7, w8 = w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7], w[8]
    f0, f1, f2, f3, f4, f5, f6, f7, f8 = (
        on[0], on[1], on[2], on[3], on[4], on[5], on[6], on[7], on[8]
    )  # fmt: skip
    n = x1 - x0
    for y in range(y0, y1):
        a, m, z = p[y - 1, x0 - 1 : x1 + 1], p[y, x0 - 1 : x1 + 1], p[y + 1, x0 - 1 : x1 + 1]
        d, o = deg[y, x0:x1], out[y, x0:x1]
        for k in range(n):
            a0, a1, a2 = a[k], a[k + 1], a[k + 2]
            m0, pm, m2 = m[k], m[k + 1], m[k + 2]
            z0, z1, z2 = z[k], z[k + 1], z[k + 2]
            s = 0.0
            s = s + w0 * a0 if f0 else s
            s = s + w1 * a1 if f1 else s
            s = s + w2 * a2 if f2 else s
            s = s + w3 * m0 if f3 else s
            s = s + w4 * pm if f4 else s
            s = s + w5 * m2 if f5 else s
            s = s + w6 * z0 if f6 else s
            s = s + w7 * z1 if f7 else s
            s = s + w8 * z2 if f8 else s
            s = s - d[k] * pm
            s *= c
            o[k] = s + pm


@numba.njit(cache=True, nogil=True)
def border_rows(
    p: Any, w: Any, on: Any, deg: Any, c: float, y0: int, y1: int, x0: int, x1: int, out: Any
) -> None:  # pragma: no cover - compiled
    # any cells: a source outside the grid adds nothing (ndimage adds w * 0.0)
    ny, nx = p.shape
    for y in range(y0, y1):
        for x in range(x0, x1):
            s = 0.0
            for t in range(9):
                yy, xx = y + t // 3 - 1, x + t % 3 - 1
                if on[t] and 0 <= yy < ny and 0 <= xx < nx:
                    s += w[t] * p[yy, xx]
            pm = p[y, x]
            s = s - deg[y, x] * pm
            s *= c
            out[y, x] = s + pm


@numba.njit(cache=True, nogil=True)
def flat_degree(deg: Any, ey: Any, ex: Any) -> Any:  # pragma: no cover - compiled
    # per tile away from the border: do its cells share one degree?
    ny, nx = deg.shape
    ok = np.zeros((ey.size - 1, ex.size - 1), dtype=np.bool_)
    for i in range(ey.size - 1):
        y0, y1 = ey[i], ey[i + 1]
        if y0 < 1 or y1 > ny - 1:
            continue
        for j in range(ex.size - 1):
            x0, x1 = ex[j], ex[j + 1]
            if x0 < 1 or x1 > nx - 1:
                continue
            same = True
            for y in range(y0, y1):
                for x in range(x0, x1):
                    same &= deg[y, x] == deg[y0, x0]
            ok[i, j] = same
    return ok


@numba.njit(cache=True, nogil=True)
def stencil(
    p: Any, bits: Any, w: Any, on: Any, deg: Any, c: float, ey: Any, ex: Any, out: Any
) -> None:  # pragma: no cover - compiled
    n, ny, nx = p.shape
    flat = flat_degree(deg, ey, ex)
    ring = on.sum() == 8 and not on[4]
    for b in range(n):
        pb, bb, ob = p[b], bits[b], out[b]
        known = False  # the bits of the last background value met, and its new value
        last_b = np.uint64(0)
        last_f = 0.0
        for i in range(ey.size - 1):
            y0, y1 = ey[i], ey[i + 1]
            for j in range(ex.size - 1):
                x0, x1 = ex[j], ex[j + 1]
                if not (y0 >= 1 and y1 <= ny - 1 and x0 >= 1 and x1 <= nx - 1):
                    border_rows(pb, w, on, deg, c, y0, y1, x0, x1, ob)
                    continue
                if flat[i, j]:
                    # do the sources all hold the bits of v? (an OR of XORs, which
                    # vectorises; a float sum in IEEE order would not)
                    vb = bb[y0 - 1, x0 - 1]
                    diff = np.uint64(0)
                    for y in range(y0 - 1, y1 + 1):
                        row = bb[y]
                        for x in range(x0 - 1, x1 + 1):
                            diff |= row[x] ^ vb
                        if diff:
                            break
                    if not diff:
                        if not (known and vb == last_b):
                            last_b = vb
                            last_f = uniform_value(pb[y0, x0], w, on, deg[y0, x0], c)
                            known = True
                        ob[y0:y1, x0:x1] = last_f
                        continue
                if ring:
                    ring_rows(pb, w, deg, c, y0, y1, x0, x1, ob)
                else:
                    inner_rows(pb, w, on, deg, c, y0, y1, x0, x1, ob)


@numba.njit(cache=True, nogil=True)
def disc_fields(
    m_cells: int,
    nx: int,
    uav: Any,
    x0: Any,
    x1: Any,
    y0: Any,
    y1: Any,
    src: Any,
    d2: Any,
    r2: float,
    gain: Any,
    sector: Any,
) -> tuple[Any, Any, Any, Any]:  # pragma: no cover - compiled
    """Each disc cell's nearest peak within R_inf: DG-Prediction's fields (Eq. 19-20).

    Boxes ``k`` (one per track, sorted by UAV then track) cover ``x0[k]..x1[k]`` x
    ``y0[k]..y1[k]``; their cells, row by row, are ``src[k]:`` of the per-cell ``d2``
    (squared distance to the peak), ``gain`` and ``sector`` (boxes with the same peak,
    heading and speed share them). A cell takes the values of the first box in order with
    the smallest ``d2 <= r2``. Returns the flat cells into the batch (sorted), the box each
    takes its values from, and their gain and sector.
    """
    nb = uav.size
    total = 0
    for k in range(nb):
        total += (x1[k] - x0[k] + 1) * (y1[k] - y0[k] + 1)
    best = np.full(m_cells, np.inf)
    box_m = np.empty(m_cells, dtype=np.int64)
    gain_m = np.empty(m_cells)
    sec_m = np.zeros(m_cells, dtype=np.bool_)
    cells = np.empty(total, dtype=np.int64)
    box_out = np.empty(total, dtype=np.int64)
    g_out = np.empty(total)
    s_out = np.zeros(total, dtype=np.bool_)
    n_out = 0
    k0 = 0
    while k0 < nb:
        k1 = k0
        while k1 < nb and uav[k1] == uav[k0]:
            k1 += 1
        for k in range(k0, k1):  # the nearest peak, first track first on ties
            c = src[k]
            for y in range(y0[k], y1[k] + 1):
                for x in range(x0[k], x1[k] + 1):
                    f = y * nx + x
                    if d2[c] <= r2 and d2[c] < best[f]:
                        best[f] = d2[c]
                        box_m[f] = k
                        gain_m[f] = gain[c]
                        sec_m[f] = sector[c]
                    c += 1
        # collect each cell once in increasing order, resetting the scratch map: row by
        # row, the boxes that cover the row by their first column, each from the first
        # column no earlier box covered (so the cells come sorted, with no sort)
        by_x = np.argsort(x0[k0:k1], kind="mergesort") + k0
        base = uav[k0] * m_cells
        for y in range(y0[k0:k1].min(), y1[k0:k1].max() + 1):
            cursor = 0
            for k in by_x:
                if y0[k] <= y <= y1[k]:
                    for x in range(max(x0[k], cursor), x1[k] + 1):
                        f = y * nx + x
                        if best[f] < np.inf:
                            cells[n_out] = base + f
                            box_out[n_out] = box_m[f]
                            g_out[n_out] = gain_m[f]
                            s_out[n_out] = sec_m[f]
                            n_out += 1
                            best[f] = np.inf
                    cursor = max(cursor, x1[k] + 1)
        k0 = k1
    return cells[:n_out], box_out[:n_out], g_out[:n_out], s_out[:n_out]


OFFSETS_8 = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))
"""The 8 neighbours in the order of :func:`crsaet.prediction.graph.neighbour_mean_at`."""


@numba.njit(cache=True, nogil=True)
def mean_8(pf: Any, i: int, ny: int, nx: int) -> float:  # pragma: no cover - compiled
    """The mean of the existing 8 neighbours of the flat index ``i`` of the maps ``pf``."""
    x = i % nx
    y = (i // nx) % ny
    total = 0.0  # a neighbour outside adds 0.0 in the reference: the same sum
    count = 0.0
    for ox, oy in OFFSETS_8:
        if 0 <= x + ox < nx and 0 <= y + oy < ny:
            total += pf[i + oy * nx + ox]
            count += 1.0
    return total / max(count, 1.0)


@numba.njit(cache=True, nogil=True)
def neighbour_mean_at(pf: Any, idx: Any, ny: int, nx: int, out: Any) -> None:  # pragma: no cover
    """``out[q]``: :func:`mean_8` at the flat index ``idx[q]`` of the maps ``pf``."""
    for q in range(idx.size):
        out[q] = mean_8(pf, idx[q], ny, nx)


@numba.njit(cache=True, nogil=True)
def stretch_swap(
    pf: Any, idx: Any, gain: Any, ny: int, nx: int, held: Any, compute: bool
) -> None:  # pragma: no cover - compiled
    """Eq. 21 in place at the cells ``idx[q]`` whose ``gain[q]`` is not 0.

    With ``compute``, ``held[q]`` first gets ``clip(p + g (mean_8(p) - p), 0, 1)`` from the
    values before any cell changes (as ``np.clip`` does: a NaN and ``-0.0`` are kept). Then
    each such ``pf[idx[q]]`` and ``held[q]`` are swapped: the maps hold the stretched values
    and ``held`` the old ones, which a second call without ``compute`` puts back.
    """
    if compute:
        for q in range(idx.size):
            g = gain[q]
            if g != 0.0:
                i = idx[q]
                pm = pf[i]
                v = pm + g * (mean_8(pf, i, ny, nx) - pm)
                if v < 0.0:  # np.clip: -0.0 and NaN stay as they are
                    v = 0.0
                elif v > 1.0:
                    v = 1.0
                held[q] = v
    for q in range(idx.size):
        if gain[q] != 0.0:
            i = idx[q]
            v = pf[i]
            pf[i] = held[q]
            held[q] = v


@numba.njit(cache=True, nogil=True)
def directional_correction(
    pf: Any,
    of: Any,
    idx: Any,
    kap: Any,
    which: Any,
    ny: int,
    nx: int,
    o: Any,
    w: Any,
    c: float,
    flux: bool,
) -> float:  # pragma: no cover - compiled
    """The ``w_o (kappa_o - 1)`` terms of directional diffusion at the cells ``idx``.

    ``kap[k, which[q]]`` is the kernel of offset ``o[k]`` (already signed: the source of a
    row-sum step, the destination of a flux step) at cell ``idx[q]``. A flux step runs
    offsets outer, cells inner, as the numpy reference (it adds to the neighbours in that
    order); a row-sum step writes only each cell's own sum, which takes its offsets in the
    same order cell by cell, so it runs cells outer (one pass over the cells, the same
    values). Returns the largest directional degree.
    """
    n = idx.size
    deg = np.zeros(n)
    if not flux:
        for q in range(n):
            i = idx[q]
            x = i % nx
            y = (i // nx) % ny
            h = which[q]
            d = 0.0
            sum_q = 0.0
            for k in range(o.shape[0]):
                ox, oy = o[k, 0], o[k, 1]
                if 0 <= x + ox < nx and 0 <= y + oy < ny:
                    kp = kap[k, h]
                    d += w[k] * kp
                    sum_q += (c * w[k]) * (kp - 1.0) * (pf[i + oy * nx + ox] - pf[i])
            deg[q] = d
            of[i] += sum_q
        return deg.max() if n else 0.0
    corr = np.zeros(n)
    xs = idx % nx
    ys = (idx // nx) % ny
    for k in range(o.shape[0]):
        ox, oy = o[k, 0], o[k, 1]
        wk = w[k]
        cw = c * wk
        for q in range(n):
            i = idx[q]
            x = xs[q]
            y = ys[q]
            if 0 <= x + ox < nx and 0 <= y + oy < ny:
                kp = kap[k, which[q]]
                delta = cw * (kp - 1.0) * pf[i]
                deg[q] += wk * kp
                of[i + oy * nx + ox] += delta
                corr[q] -= delta
    for q in range(n):
        of[idx[q]] += corr[q]
    return deg.max() if n else 0.0
