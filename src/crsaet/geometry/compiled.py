"""The step model's table look-up, compiled: :meth:`StepModel.paths
<crsaet.geometry.step.StepModel.paths>` and :meth:`~crsaet.geometry.step.StepModel.advance`
with ``kernel=True``.

Two kernels around numpy's ``arccos`` (the transcendental functions stay numpy's, as in
every kernel of the engine: numpy's ``arccos`` differs from the C library's in the last bits
on processors with AVX-512, docs/results.md):

1. :func:`locate`: per command, the mirror sign, the table piece (``np.searchsorted(...,
   side="right")`` by bisection), the argument of the Chebyshev node's ``arccos`` clipped to
   ``[-1, 1]``, the piece's last node and first row;
2. :func:`interpolate`: the node index and fraction, the linear interpolation of the
   tabulated samples, the mirror, and the composition with the start pose (``x + c dx - s
   dy``, ``y + s dx + c dy``, ``psi + dpsi``; the cosine and sine given, the heading wrap
   left to numpy).

Both do numpy's floating-point operations in its order, without ``fastmath`` (no
reassociation, no fused multiply-add), so the results are those of the numpy form bit for
bit (tests/geometry/test_step_kernel.py). numba is imported, and the kernels loaded or
compiled, on first use.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]


class Pieces(NamedTuple):
    """The step model's table pieces, as :meth:`StepModel._locate
    <crsaet.geometry.step.StepModel._locate>` reads them."""

    max_turn: float
    break_hi: F64
    start: F64
    inv_width: F64
    last: NDArray[np.intp]
    offset: NDArray[np.intp]


def table_poses(q: F64, a: F64, node: F64, slope: F64, pieces: Pieces) -> F64 | None:
    """``(k, S, 3)`` poses along the steps of the commands ``a`` from the poses ``q``
    (broadcast against each other; ``k`` their size) on the table ``node``, ``slope``
    ``(rows, S, 3)``: the step model's look-up and interpolation by :func:`step_kernels`,
    with numpy's ``arccos``, ``cos``, ``sin`` and heading wrap. None at a NaN command (the
    caller then applies numpy's rules)."""
    locate, interpolate = step_kernels()
    flat = writable(a.reshape(-1))
    k = flat.size
    arg, sign = np.empty(k), np.empty(k)
    m1, first = np.empty(k, np.intp), np.empty(k, np.intp)
    if not locate(flat, *pieces, arg, m1, first, sign):
        return None
    pose = writable(q.reshape(-1, 3))
    out = np.empty((k, node.shape[1], 3))
    heading = pose[:, 2]
    c, s = np.cos(heading), np.sin(heading)
    interpolate(pose, np.arccos(arg, out=arg), m1, first, sign, node, slope, c, s, out)
    h = out[..., 2]
    h[...] = math.pi - np.mod(math.pi - h, 2.0 * math.pi)  # the wrap of transform
    return out


def writable(x: F64) -> F64:
    """``x`` C-contiguous and writable, the layout the kernels are loaded for (a read-only
    input, such as a broadcast pose, would make numba compile them again)."""
    x = np.ascontiguousarray(x)
    return x if x.flags.writeable else x.copy()


@functools.cache
def step_kernels() -> tuple[Callable[..., Any], Callable[..., Any]]:
    """``(locate, interpolate)``, loaded (or compiled) on first use.

    ``locate(a, max_turn, break_hi, start, inv_width, last, offset, arg, m1, first, sign)``
    fills the ``(k,)`` outputs ``arg``, ``m1``, ``first`` and ``sign`` for the commands ``a``
    ``(k,)`` and returns False (outputs incomplete) at a NaN command, which the caller
    leaves to numpy.

    ``interpolate(q, acos, m1, first, sign, node, slope, c, s, out)`` writes ``out`` ``(k, S,
    3)``: the poses along the step of every start pose ``q`` ``(k, 3)`` before the heading
    wrap, from ``acos = arccos(arg)``, the table's ``node`` and ``slope`` ``(rows, S, 3)``
    and the start headings' cosine ``c`` and sine ``s``.
    """
    import numba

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

    # the first calls load (or compile) the machine code of the layouts the step model
    # passes (its tables, a path table or the (rows, 1, 3) view of the node table: one
    # numba type)
    one, ints = np.zeros(1), np.zeros(1, np.intp)
    locate(one, 1.0, one, one, one, ints, ints, one, ints, ints, one)
    table = np.zeros((1, 1, 3))
    interpolate(np.zeros((1, 3)), one, ints + 1, ints, one, table, table, one, one, table.copy())
    return locate, interpolate
