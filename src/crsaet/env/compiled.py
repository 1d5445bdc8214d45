"""The environments' compiled observations (imported on first use: imports numba).

:func:`observe` is the numpy path of :func:`crsaet.env.observations.fleet_observations` in
one call: the ``own`` features (:func:`~crsaet.env.observations.own_features`), the belief
windows (:meth:`WindowSampler.sample <crsaet.env.observations.WindowSampler.sample>`) and
the neighbour features (:func:`~crsaet.env.observations.neighbour_features`). The same
floating-point operations in the same order, without ``fastmath``, float32 by rounding,
with numpy's own ``hypot``, ``cos`` and ``sin`` loops called as numpy calls them (the
headings' cosine and sine on the strided column of the poses, once for the three), so the
observations are the numpy path's bit for bit (tests/env/test_env_api.py). numba's cache
checks this file only: after an edit of :func:`crsaet.geometry.ufunc_loops.call1` or
``call2``, clear the cache.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from crsaet.geometry.ufunc_loops import call1, call2

LOOPS = ("hypot", "cos", "sin")
"""The rows of the table :func:`observe` takes (:func:`crsaet.geometry.ufunc_loops.loops`)."""
HYPOT, COS, SIN = 0, 1, 2


@numba.njit(cache=True, nogil=True)
def observe(
    p: Any,
    active: Any,
    size_x: float,
    size_y: float,
    prob: Any,
    unc: Any,
    rotate: bool,
    dx: float,
    dy: float,
    nx: int,
    ny: int,
    nbrs: Any,
    radius: float,
    own: Any,
    belief: Any,
    used: Any,
    feats: Any,
    table: Any,
) -> None:  # pragma: no cover - compiled
    """Fill ``own`` ``(n, 5)``, ``belief`` ``(n, 2, W, W)``, ``used`` ``(n, k)`` and
    ``feats`` ``(n, K, 4)`` (zeros given) from the poses ``p`` ``(n, 3)``, the active mask,
    the maps ``prob``, ``unc`` ``(n, M)`` of the grid (``dx``, ``dy``, ``nx``, ``ny``) and
    the graph ``nbrs``, with the loops ``table`` of :data:`LOOPS`."""
    n = p.shape[0]
    cos, sin = np.empty(n), np.empty(n)
    call1(table[COS, 0], table[COS, 1], p[:, 2], cos)  # np.cos(p[:, 2]), strided
    call1(table[SIN, 0], table[SIN, 1], p[:, 2], sin)
    for i in range(n):
        own[i, 0] = min(max(p[i, 0] / size_x, -1.0), 2.0)
        own[i, 1] = min(max(p[i, 1] / size_y, -1.0), 2.0)
        own[i, 2] = cos[i]
        own[i, 3] = sin[i]
        own[i, 4] = 1.0 if active[i] else 0.0
    windows(p, cos, sin, prob, unc, rotate, dx, dy, nx, ny, belief)
    if n >= 2 and used.shape[1] > 0:
        neighbours(p, cos, sin, nbrs, radius, used, feats, table)


@numba.njit(cache=True, nogil=True)
def windows(
    p: Any,
    cos: Any,
    sin: Any,
    prob: Any,
    unc: Any,
    rotate: bool,
    dx: float,
    dy: float,
    nx: int,
    ny: int,
    out: Any,
) -> None:  # pragma: no cover - compiled
    """``out`` ``(n, 2, W, W)``: each UAV's window of its maps around its pose, north up or
    heading up (the headings' cosine and sine given); zeros outside the area."""
    w = out.shape[2]
    h = w // 2
    for u in range(p.shape[0]):
        x, y = p[u, 0], p[u, 1]
        c, s = cos[u], sin[u]
        col0 = np.int64(np.floor(x / dx)) - h
        row0 = np.int64(np.floor(y / dy)) - h
        pu, uu = prob[u], unc[u]
        for a in range(w):
            for b in range(w):
                if rotate:
                    # sample (a, b): a cells along the heading, b to its right
                    fwd = (a - h) * dx
                    left = -((b - h) * dy)
                    ix = np.int64(np.floor((x + c * fwd - s * left) / dx))
                    iy = np.int64(np.floor((y + s * fwd + c * left) / dy))
                else:
                    ix, iy = col0 + b, row0 + a
                if 0 <= ix < nx and 0 <= iy < ny:
                    m = iy * nx + ix
                    out[u, 0, a, b] = pu[m]
                    out[u, 1, a, b] = uu[m]
                else:
                    out[u, 0, a, b] = 0.0
                    out[u, 1, a, b] = 0.0


@numba.njit(cache=True, nogil=True)
def neighbours(
    p: Any, cos: Any, sin: Any, nbrs: Any, radius: float, used: Any, feats: Any, table: Any
) -> None:  # pragma: no cover - compiled
    """Fill ``used`` ``(n, k)`` and ``feats`` ``(n, K, 4)`` (zeros beyond ``k`` slots, as
    given) from the poses ``p`` ``(n, 3)``, their headings' cosine and sine and the graph
    ``nbrs``, with the loops ``table`` of :data:`LOOPS`: each row's neighbours by distance,
    ties by index (a stable argsort of the distances with non-neighbours at infinity),
    their positions in the row's frame divided by ``radius`` and their relative heading's
    cosine and sine, zeros in unused slots."""
    n = p.shape[0]
    k = used.shape[1]
    d = np.empty((n * n, 2))  # d[i * n + j] = p[j, :2] - p[i, :2]
    for i in range(n):
        for j in range(n):
            d[i * n + j, 0] = p[j, 0] - p[i, 0]
            d[i * n + j, 1] = p[j, 1] - p[i, 1]
    dist = np.empty(n * n)
    call2(table[HYPOT, 0], table[HYPOT, 1], d[:, 0], d[:, 1], dist)
    key = np.empty(n)
    idx = np.empty(n, dtype=np.int64)
    dpsi = np.empty(n * k)
    for i in range(n):
        for j in range(n):
            key[j] = dist[i * n + j] if nbrs[i, j] else np.inf
            idx[j] = j
        # stable insertion sort of (key, index)
        for a in range(1, n):
            kv, iv = key[a], idx[a]
            b = a - 1
            while b >= 0 and key[b] > kv:
                key[b + 1] = key[b]
                idx[b + 1] = idx[b]
                b -= 1
            key[b + 1] = kv
            idx[b + 1] = iv
        c, s = cos[i], sin[i]
        for t in range(k):
            j = idx[t]
            ok = np.isfinite(key[t])
            used[i, t] = ok
            dpsi[i * k + t] = p[j, 2] - p[i, 2]
            if ok:
                dx, dy = d[i * n + j, 0], d[i * n + j, 1]
                feats[i, t, 0] = (c * dx + s * dy) / radius
                feats[i, t, 1] = (-s * dx + c * dy) / radius
            else:
                feats[i, t, 0] = 0.0
                feats[i, t, 1] = 0.0
    cd, sd = np.empty(n * k), np.empty(n * k)
    call1(table[COS, 0], table[COS, 1], dpsi, cd)
    call1(table[SIN, 0], table[SIN, 1], dpsi, sd)
    for i in range(n):
        for t in range(k):
            if used[i, t]:
                feats[i, t, 2] = cd[i * k + t]
                feats[i, t, 3] = sd[i * k + t]
            else:
                feats[i, t, 2] = 0.0
                feats[i, t, 3] = 0.0
