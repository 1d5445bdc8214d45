"""The step model's compiled table look-up (imported on first use: imports numba).

:func:`poses` is :func:`crsaet.geometry.compiled.table_poses`'s look-up in one call:
:func:`locate` (the table piece and the ``arccos`` argument of each command), numpy's own
``arccos`` loop, its ``cos`` and ``sin`` loops on the strided headings (as numpy is given
them), :func:`interpolate` (the tabulated samples composed with the start pose) and the
heading wrap with numpy's ``remainder`` loop (:mod:`crsaet.geometry.ufunc_loops`, whose
check also requires each loop's values in place on a contiguous copy, the layouts used
here for ``arccos`` and ``remainder``). Each does numpy's floating-point operations
in its order, without ``fastmath``, so the poses are the numpy form's bit for bit
(tests/geometry/test_step_kernel.py). numba's cache checks this file only: after an edit of
:func:`crsaet.geometry.ufunc_loops.call1` or ``call2``, clear the cache.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from crsaet.geometry.ufunc_loops import call1, call2

LOOPS = ("arccos", "cos", "sin", "remainder")
"""The rows of the table :func:`poses` takes (:func:`crsaet.geometry.ufunc_loops.loops`)."""
ARCCOS, COS, SIN, REMAINDER = 0, 1, 2, 3


@numba.njit(cache=True, nogil=True)
def locate(
    a: Any,
    max_turn: float,
    break_hi: Any,
    start: Any,
    inv_width: Any,
    last: Any,
    offset: Any,
    arg: Any,
    m1: Any,
    first: Any,
    sign: Any,
) -> bool:  # pragma: no cover - compiled
    nb = break_hi.shape[0]
    for r in range(a.shape[0]):
        v = a[r]
        if v != v:
            return False
        sign[r] = -1.0 if v < 0.0 else 1.0
        v = abs(v)
        v = v if v < max_turn else max_turn
        p = 0
        if nb:
            lo, hi = 0, nb
            while lo < hi:  # np.searchsorted(break_hi, v, side="right")
                mid = (lo + hi) // 2
                if break_hi[mid] <= v:
                    lo = mid + 1
                else:
                    hi = mid
            p = lo
            rel = (v - start[p]) * inv_width[p]
        else:
            rel = v * inv_width[0]
        x = 1.0 - 2.0 * rel
        x = x if x > -1.0 else -1.0
        arg[r] = x if x < 1.0 else 1.0
        m1[r] = last[p]
        first[r] = offset[p]
    return True


@numba.njit(cache=True, nogil=True)
def interpolate(
    q: Any,
    acos: Any,
    m1: Any,
    first: Any,
    sign: Any,
    node: Any,
    slope: Any,
    c: Any,
    s: Any,
    out: Any,
) -> None:  # pragma: no cover - compiled
    samples = node.shape[1]
    for r in range(q.shape[0]):
        u = acos[r] * (m1[r] / np.pi)
        i = int(u)
        if i > m1[r] - 1:
            i = m1[r] - 1
        frac = u - i
        idx = first[r] + i
        x0, y0, h0 = q[r, 0], q[r, 1], q[r, 2]
        cr, sr, sg = c[r], s[r], sign[r]
        for j in range(samples):
            dx = node[idx, j, 0] + frac * slope[idx, j, 0]
            dy = (node[idx, j, 1] + frac * slope[idx, j, 1]) * sg
            dh = (node[idx, j, 2] + frac * slope[idx, j, 2]) * sg
            out[r, j, 0] = x0 + cr * dx - sr * dy
            out[r, j, 1] = y0 + sr * dx + cr * dy
            out[r, j, 2] = h0 + dh


@numba.njit(cache=True, nogil=True)
def poses(
    a: Any,
    max_turn: float,
    break_hi: Any,
    start: Any,
    inv_width: Any,
    last: Any,
    offset: Any,
    q: Any,
    node: Any,
    slope: Any,
    out: Any,
    table: Any,
) -> bool:  # pragma: no cover - compiled
    """``out`` ``(k, S, 3)``: the poses along the steps of the commands ``a`` ``(k,)`` from
    the poses ``q`` ``(k, 3)``, heading wrapped, with the loops ``table`` of :data:`LOOPS`;
    False (``out`` incomplete) at a NaN command, which the caller leaves to numpy."""
    k = a.shape[0]
    arg, sign = np.empty(k), np.empty(k)
    m1, first = np.empty(k, np.intp), np.empty(k, np.intp)
    if not locate(a, max_turn, break_hi, start, inv_width, last, offset, arg, m1, first, sign):
        return False
    call1(table[ARCCOS, 0], table[ARCCOS, 1], arg, arg)  # np.arccos(arg, out=arg)
    c, s = np.empty(k), np.empty(k)
    heading = q[:, 2]  # numpy's cos and sin of the strided headings
    call1(table[COS, 0], table[COS, 1], heading, c)
    call1(table[SIN, 0], table[SIN, 1], heading, s)
    interpolate(q, arg, m1, first, sign, node, slope, c, s, out)
    # the wrap of transform, on the headings of ``out``
    n = k * node.shape[1]
    flat = out.reshape(n, 3)
    h = np.empty(n)
    for t in range(n):
        h[t] = flat[t, 2]
    wrap(h, table[REMAINDER, 0], table[REMAINDER, 1])
    for t in range(n):
        flat[t, 2] = h[t]
    return True


@numba.njit(cache=True, nogil=True)
def wrap(a: Any, loop: int, data: int) -> None:  # pragma: no cover - compiled
    """``a[:] = pi - np.mod(pi - a, 2 pi)`` (:func:`crsaet.geometry.angles.wrap`), in place
    on a contiguous ``a``, with numpy's ``remainder`` loop at ``loop`` (its ``data``)."""
    n = a.shape[0]
    for t in range(n):
        a[t] = math.pi - a[t]
    call2(loop, data, a, np.full(n, 2.0 * math.pi), a)
    for t in range(n):
        a[t] = math.pi - a[t]
