"""The numba kernel of the learned predictor (:func:`crsaet.prediction.learned.forward`).

This module imports numba; :mod:`crsaet.prediction.learned` imports it only when the
network first runs. Every cell does the floating-point operations of
:data:`crsaet.prediction.learned.ARITHMETIC` in that order (no ``fastmath``: no
reassociation, no fused multiply-add); ``cache=True`` keeps the compiled code on disk.
"""

from __future__ import annotations

import numba
import numpy as np

# ``dr``, ``dc``: the row and column offsets of the cell itself and its 8 neighbours, in the
# order of ``crsaet.prediction.learned.OFFSETS``; passed in, so that no cached kernel keeps
# a copy of them (numba's cache sees changes to this file only).


@numba.njit(inline="always")
def _madd8(z, v, w, j, n):  # pragma: no cover
    # z (8 accumulators, in registers) + v[k] w[k, j .. j+7] for k = 0, 1, ..., n - 1
    z0, z1, z2, z3, z4, z5, z6, z7 = z
    for k in range(n):
        h = v[k]
        z0 += h * w[k, j]
        z1 += h * w[k, j + 1]
        z2 += h * w[k, j + 2]
        z3 += h * w[k, j + 3]
        z4 += h * w[k, j + 4]
        z5 += h * w[k, j + 5]
        z6 += h * w[k, j + 6]
        z7 += h * w[k, j + 7]
    return z0, z1, z2, z3, z4, z5, z6, z7


@numba.njit(inline="always")
def _start8(b, j):  # pragma: no cover
    return b[j], b[j + 1], b[j + 2], b[j + 3], b[j + 4], b[j + 5], b[j + 6], b[j + 7]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def cells(  # pragma: no cover
    x, p, dr, dc, y0, y1, x0, x1, dims, wd, wc, bias, head_w, head_b, buf, vec, out, oy, ox
):
    # the prior of the cells [y0, y1) x [x0, x1) of one map into out[y - oy, x - ox]; the
    # layers' values live in buf[0|1] over the cells' neighbourhood of L cells
    ny, nx, _ = x.shape
    n_layers = wd.shape[0]
    by, bx = y0 - n_layers, x0 - n_layers  # buf's origin
    for y in range(max(0, y0 - n_layers), min(ny, y1 + n_layers)):
        for xx in range(max(0, x0 - n_layers), min(nx, x1 + n_layers)):
            for k in range(dims[0]):
                buf[0, y - by, xx - bx, k] = x[y, xx, k]
    for layer in range(n_layers):
        s, d = layer % 2, (layer + 1) % 2
        fin, fout = dims[layer], dims[layer + 1]
        grow = n_layers - 1 - layer  # this layer's values are needed this far out
        for y in range(max(0, y0 - grow), min(ny, y1 + grow)):
            for xx in range(max(0, x0 - grow), min(nx, x1 + grow)):
                cy, cx = y - by, xx - bx
                for k in range(fin):
                    vec[0, k] = 0.0
                deg = 0.0
                for t in range(1, dr.shape[0]):
                    yy, xq = y + dr[t], xx + dc[t]
                    if 0 <= yy < ny and 0 <= xq < nx:
                        deg += 1.0
                        for k in range(fin):
                            vec[0, k] += buf[s, yy - by, xq - bx, k]
                for k in range(fin):
                    vec[0, k] /= deg
                j8 = fout - fout % 8  # blocks of 8 outputs in registers, then the rest
                for j0 in range(0, j8, 8):
                    zs = _start8(bias[layer], j0)  # bias, + h_k (W_s - B), + mean_k (A + B)
                    zs = _madd8(zs, buf[s, cy, cx], wd[layer], j0, fin)
                    zs = _madd8(zs, vec[0], wc[layer], j0, fin)
                    for r in range(8):
                        vec[1, j0 + r] = zs[r]
                for j in range(j8, fout):
                    vec[1, j] = bias[layer, j]
                for k in range(fin):
                    hk = buf[s, cy, cx, k]
                    for j in range(j8, fout):
                        vec[1, j] += hk * wd[layer, k, j]
                for k in range(fin):
                    mk = vec[0, k]
                    for j in range(j8, fout):
                        vec[1, j] += mk * wc[layer, k, j]
                for j in range(fout):
                    v = vec[1, j]
                    buf[d, cy, cx, j] = v if (v > 0.0 or v != v) else 0.0  # relu; NaN stays
    last = n_layers % 2
    fh, nt = dims[n_layers], head_w.shape[1]
    for y in range(y0, y1):
        for xx in range(x0, x1):
            cy, cx = y - by, xx - bx
            t8 = nt - nt % 8
            for t0 in range(0, t8, 8):
                ls = _madd8(_start8(head_b, t0), buf[last, cy, cx], head_w, t0, fh)
                for r in range(8):
                    vec[2, t0 + r] = ls[r]
            for t in range(t8, nt):
                vec[2, t] = head_b[t]
            for k in range(fh):
                hk = buf[last, cy, cx, k]
                for t in range(t8, nt):
                    vec[2, t] += hk * head_w[k, t]
            m = vec[2, 0]
            for t in range(1, nt):
                yy, xq = y + dr[t], xx + dc[t]
                v = vec[2, t]
                if 0 <= yy < ny and 0 <= xq < nx and (v > m or v != v):
                    m = v  # the maximum over the cell and its in-grid neighbours
                    if m != m:
                        break
            total = 0.0
            for t in range(nt):
                yy, xq = y + dr[t], xx + dc[t]
                if 0 <= yy < ny and 0 <= xq < nx:
                    vec[2, t] = np.exp(vec[2, t] - m)
                    total += vec[2, t]
            acc = 0.0
            for t in range(nt):
                yy, xq = y + dr[t], xx + dc[t]
                if 0 <= yy < ny and 0 <= xq < nx:
                    acc += (vec[2, t] / total) * p[yy, xq]
            out[y - oy, xx - ox] = acc


@numba.njit(cache=True, nogil=True, error_model="numpy")
def uniform(xbits, pbits, y0, y1, x0, x1, halo):  # pragma: no cover
    # the tile and its halo inside the grid, with one feature vector and one probability
    ny, nx, f = xbits.shape
    if y0 - halo < 0 or y1 + halo > ny or x0 - halo < 0 or x1 + halo > nx:
        return False
    ref, pref = xbits[y0, x0], pbits[y0, x0]
    for y in range(y0 - halo, y1 + halo):
        for xx in range(x0 - halo, x1 + halo):
            c = xbits[y, xx]
            for k in range(f):
                if c[k] != ref[k]:
                    return False
    for y in range(y0 - 1, y1 + 1):
        for xx in range(x0 - 1, x1 + 1):
            if pbits[y, xx] != pref:
                return False
    return True


@numba.njit(cache=True, nogil=True, error_model="numpy")
def run(  # pragma: no cover
    x, xbits, p, pbits, dr, dc, dims, wd, wc, bias, head_w, head_b, ey, ex, out
):
    n = x.shape[0]
    n_layers = wd.shape[0]
    fmax = max(dims.max(), head_w.shape[1])
    ty = max([ey[i + 1] - ey[i] for i in range(ey.shape[0] - 1)])
    tx = max([ex[i + 1] - ex[i] for i in range(ex.shape[0] - 1)])
    buf = np.empty((2, ty + 2 * n_layers, tx + 2 * n_layers, fmax))
    vec = np.empty((3, fmax))
    one = np.empty((1, 1))
    for b in range(n):
        for i in range(ey.shape[0] - 1):
            y0, y1 = ey[i], ey[i + 1]
            for j in range(ex.shape[0] - 1):
                x0, x1 = ex[j], ex[j + 1]
                if uniform(xbits[b], pbits[b], y0, y1, x0, x1, n_layers):
                    cells(x[b], p[b], dr, dc, y0, y0 + 1, x0, x0 + 1, dims, wd, wc, bias,
                          head_w, head_b, buf, vec, one, y0, x0)  # fmt: skip
                    out[b, y0:y1, x0:x1] = one[0, 0]
                else:
                    cells(x[b], p[b], dr, dc, y0, y1, x0, x1, dims, wd, wc, bias,
                          head_w, head_b, buf, vec, out[b], 0, 0)  # fmt: skip
