"""Loaders of the separation round's compiled kernels (numba is imported on first use).

Each loader imports its kernel's module (:mod:`crsaet.planning.compiled`,
:mod:`crsaet.planning.compiled_round`) when first called and makes a first call on the
layouts a round passes, so that the machine code is loaded (or compiled) then, not in a
mission's step. Without numpy's loops, :func:`zone_kernels` and :func:`paths_kernel` are
None and the zone guard and the separation guard's path sampling take their numpy forms.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray


@functools.cache
def margins_kernel() -> Callable[..., Any]:
    """The compiled plan margins of :meth:`SeparationRound.margins
    <crsaet.planning.separation.SeparationRound.margins>`
    (:func:`crsaet.planning.compiled.plan_margins`)."""
    from crsaet.planning.compiled import plan_margins

    # plans are views of (x, y, heading) samples; centres a view or a stack
    plan = np.zeros((1, 2, 3))[:, :, :2]
    centre, others = np.zeros((1, 2)), np.zeros(1, np.intp)
    for centres in (np.zeros((2, 1, 3))[:, :, :2], np.zeros((2, 1, 2))):
        plan_margins(plan, centres, plan, centre, others, 0.0, 0.0, 0.0)
    return plan_margins


@functools.cache
def round_kernel() -> Callable[..., Any]:
    """The compiled decisions of :meth:`SeparationRound.decide_primed
    <crsaet.planning.separation.SeparationRound.decide_primed>`
    (:func:`crsaet.planning.compiled_round.primed_round`)."""
    from crsaet.planning.compiled_round import primed_round

    # a start past the rows loads the machine code, decides none
    rows, flags, links = np.zeros(1, np.intp), np.zeros(1, bool), np.zeros((1, 1), bool)
    plan = np.zeros((1, 2, 3))[:, :, :2]
    for centres in (np.zeros((2, 1, 3))[:, :, :2], np.zeros((2, 1, 2))):
        primed_round(
            1, rows, flags, np.zeros(1), np.zeros((2, 1)), links, links, links, True,
            rows.copy(), np.zeros(2), np.zeros(1), plan, centres, plan, np.zeros((1, 2)),
            0.0, 0.0, 0.0,
        )  # fmt: skip
    return primed_round


@functools.cache
def opening_kernels() -> tuple[Callable[..., Any], Callable[..., Any]]:
    """The round's graphs and its unhindered UAVs
    (:func:`crsaet.planning.compiled_round.round_links`, ``unhindered``)."""
    from crsaet.planning.compiled_round import round_links, unhindered

    links, flags, rows = np.zeros((1, 1), bool), np.zeros(1, bool), np.zeros(1, np.intp)
    round_links(np.zeros((1, 3)), flags, links, 0.0, 0.0, links.copy(), links.copy())
    unhindered(rows, flags, links, links, links, True, rows.copy(), flags.copy())
    return round_links, unhindered


class ZoneKernels(NamedTuple):
    """The zone guard's compiled checks and their table of numpy's loops."""

    near: Callable[..., Any]
    step_clearance: Callable[..., Any]
    circle_clearance: Callable[..., Any]
    table: NDArray[np.int64]


@functools.cache
def zone_kernels() -> ZoneKernels | None:
    """:func:`crsaet.planning.compiled_round.zone_near`, ``step_clearance`` and
    ``circle_clearance`` with their table of numpy's loops; None without them."""
    from crsaet.geometry.compiled import with_loops
    from crsaet.planning.compiled_round import LOOPS, circle_clearance, step_clearance, zone_near

    kernel = with_loops(zone_near, LOOPS)
    if kernel is None:
        return None
    table = kernel[1]
    one, pose, zone = np.zeros(1), np.zeros((1, 3)), np.zeros((1, 2))
    zone_near(pose, zone, one, 0.0, np.zeros(1, bool), table)
    # steps are (x, y, heading) samples; the circles' poses their end view or a stack (two
    # steps: a view of one is contiguous to numba, another layout than the end view's)
    path = np.zeros((2, 2, 3))
    step_clearance(path, zone, one, 0.0, np.zeros(2))
    for end in (path[:, -1, :], np.zeros((2, 3))):
        circle_clearance(end, zone, 0.0, zone, one, 0.0, np.zeros((2, 2)), table)
    return ZoneKernels(zone_near, step_clearance, circle_clearance, table)


@functools.cache
def paths_kernel() -> tuple[Callable[..., Any], NDArray[np.int64], NDArray[np.int64]] | None:
    """:func:`crsaet.planning.compiled_round.guard_paths`, the step model's table of numpy's
    loops and its own; None without them."""
    from crsaet.geometry.compiled import first_call_table, step_kernel, with_loops
    from crsaet.planning.compiled_round import LOOPS, guard_paths

    step, kernel = step_kernel(), with_loops(guard_paths, LOOPS)
    if step is None or kernel is None:
        return None
    pieces, t3 = first_call_table()
    guard_paths(np.zeros(1), *pieces, np.zeros((1, 3)), t3, t3, np.zeros((2, 2)),
                np.empty((1, 1, 3)), np.empty((2, 1, 2)), step[1], kernel[1])  # fmt: skip
    return guard_paths, step[1], kernel[1]
