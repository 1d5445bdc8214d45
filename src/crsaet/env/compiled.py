"""The environments' compiled neighbour features (imported on first use: imports numba).

:func:`neighbours` is :func:`crsaet.env.observations.neighbour_features`'s numpy path in one
call: the same floating-point operations in the same order, without ``fastmath``, with
numpy's own ``hypot``, ``cos`` and ``sin`` loops called as numpy calls them
(:mod:`crsaet.geometry.ufunc_loops`), so the features are the numpy path's bit for bit
(tests/env/test_env_api.py). numba's cache checks this file only: after an edit of
:func:`crsaet.geometry.ufunc_loops.call1` or ``call2``, clear the cache.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from crsaet.geometry.ufunc_loops import call1, call2

LOOPS = ("hypot", "cos", "sin")
"""The rows of the table :func:`neighbours` takes (:func:`crsaet.geometry.ufunc_loops.loops`)."""
HYPOT, COS, SIN = 0, 1, 2


@numba.njit(cache=True, nogil=True)
def neighbours(
    p: Any, nbrs: Any, radius: float, used: Any, feats: Any, table: Any
) -> None:  # pragma: no cover - compiled
    """Fill ``used`` ``(n, k)`` and ``feats`` ``(n, K, 4)`` (zeros beyond ``k`` slots, as
    given) from the poses ``p`` ``(n, 3)`` and the graph ``nbrs``, with the loops ``table``
    of :data:`LOOPS`: each row's neighbours by distance, ties by index (a stable argsort of
    the distances with non-neighbours at infinity), their positions in the row's frame
    divided by ``radius`` and their relative heading's cosine and sine, zeros in unused
    slots."""
    n = p.shape[0]
    k = used.shape[1]
    d = np.empty((n * n, 2))  # d[i * n + j] = p[j, :2] - p[i, :2]
    for i in range(n):
        for j in range(n):
            d[i * n + j, 0] = p[j, 0] - p[i, 0]
            d[i * n + j, 1] = p[j, 1] - p[i, 1]
    dist = np.empty(n * n)
    call2(table[HYPOT, 0], table[HYPOT, 1], d[:, 0], d[:, 1], dist)
    cos, sin = np.empty(n), np.empty(n)
    call1(table[COS, 0], table[COS, 1], p[:, 2], cos)  # the strided column, as numpy's
    call1(table[SIN, 0], table[SIN, 1], p[:, 2], sin)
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
