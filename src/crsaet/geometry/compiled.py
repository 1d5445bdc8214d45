"""The step model's table look-up, compiled: :meth:`StepModel.paths
<crsaet.geometry.step.StepModel.paths>` and :meth:`~crsaet.geometry.step.StepModel.advance`
with ``kernel=True``.

One call of :func:`crsaet.geometry.lookup.poses` per look-up: per command, the mirror sign,
the table piece (``np.searchsorted(..., side="right")`` by bisection) and the argument of
the Chebyshev node's ``arccos`` clipped to ``[-1, 1]``; numpy's own ``arccos``, and
``cos`` and ``sin`` of the start headings; the node index and fraction, the linear
interpolation of the tabulated samples, the mirror and the composition with the start pose
(``x + c dx - s dy``, ``y + s dx + c dy``, ``psi + dpsi``); and the heading wrap with
numpy's own ``remainder``. The functions are numpy's loops (:mod:`crsaet.geometry.ufunc_loops`),
whose values differ from the C library's in the last bits on some processors
(docs/results.md); the arithmetic is numpy's in its order, without ``fastmath`` (no
reassociation, no fused multiply-add), so the results are those of the numpy form bit for
bit (tests/geometry/test_step_kernel.py). numba is imported, and the kernel loaded or
compiled, on first use; without numpy's loops (:func:`step_kernel` None) the step model
takes its numpy form.
"""

from __future__ import annotations

import functools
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
    ``(rows, S, 3)``: the step model's look-up and interpolation by :func:`step_kernel`,
    with numpy's own loops of ``arccos``, ``cos``, ``sin`` and the heading wrap, in one
    call of :func:`crsaet.geometry.lookup.poses`. None at a NaN command, or without
    numpy's loops (the caller then applies numpy's rules)."""
    kernel = step_kernel()
    if kernel is None:
        return None
    poses, table = kernel
    flat = writable(a.reshape(-1))
    pose = writable(q.reshape(-1, 3))
    out = np.empty((flat.size, node.shape[1], 3))
    return out if poses(flat, *pieces, pose, node, slope, out, table) else None


def with_loops(
    kernel: Callable[..., Any], names: tuple[str, ...]
) -> tuple[Callable[..., Any], NDArray[np.int64]] | None:
    """``kernel`` with the table of numpy's loops of ``names``, in that order
    (:func:`crsaet.geometry.ufunc_loops.loops`), or None without them."""
    from crsaet.geometry.ufunc_loops import loops

    table = loops(names)
    return None if table is None else (kernel, table)


def writable(x: F64) -> F64:
    """``x`` C-contiguous and writable, the layout the kernels are loaded for (a read-only
    input, such as a broadcast pose, would make numba compile them again)."""
    x = np.ascontiguousarray(x)
    return x if x.flags.writeable else x.copy()


def first_call_table() -> tuple[Pieces, F64]:
    """What the loaders of the kernels built on the look-up pass to their first call: a
    table of one piece without breakpoints, and its node and slope tables ``(2, 1, 3)`` (an
    index out of them would read beyond: the kernels do not check bounds)."""
    pieces = Pieces(
        1.0, np.zeros(0), np.zeros(1), np.ones(1), np.ones(1, np.intp), np.zeros(1, np.intp)
    )
    return pieces, np.zeros((2, 1, 3))


@functools.cache
def step_kernel() -> tuple[Callable[..., Any], NDArray[np.int64]] | None:
    """:func:`crsaet.geometry.lookup.poses` ``(a, *pieces, q, node, slope, out, table)`` and
    its ``table``, loaded (or compiled) on first use; None without numpy's loops."""
    from crsaet.geometry.lookup import LOOPS, poses

    kernel = with_loops(poses, LOOPS)
    if kernel is not None:
        # the first call loads (or compiles) the machine code of the layouts the step model
        # passes (its tables, a path table or the (rows, 1, 3) view of the node table: one
        # numba type)
        pieces, t3 = first_call_table()
        poses(np.zeros(1), *pieces, np.zeros((1, 3)), t3, t3, np.empty((1, 1, 3)), kernel[1])
    return kernel
