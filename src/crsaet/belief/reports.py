"""Intelligence reports used as priors (SPEC §4, Prior).

Each target's report is issued at its appearance step to every UAV: a position estimate
(true position + N(0, sigma_intel^2) per axis), a heading (true + N(0, heading_sigma^2)) and
the speed. The report adds a Gaussian bump to every map:
``p <- 1 - (1 - p)(1 - a exp(-|g - mu|^2 / (2 delta_0^2)))``.

The bump is evaluated on its support only: the box of cells within
:func:`support_radius` of ``mu``, outside which ``a exp(...) < 2^-60``. There
``1 - bump`` rounds to exactly 1, so the update reduces to ``p <- 1 - (1 - p)``: not the
identity in floating point for ``p < 1/2`` (it rounds ``p`` to a multiple of the spacing of
``1 - p``), but idempotent, and the identity for ``p >= 1/2``. :func:`apply_reports` applies
that rounding outside the support to the cells with ``p < 1/2`` only, so the result equals the
whole-map formula bit for bit while the cost grows with the support (plus one comparison per
cell per step with reports).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.geometry.angles import wrap
from crsaet.geometry.grid import Grid


@dataclass(frozen=True)
class Report:
    """One target's intelligence report."""

    target: int
    """Index of the reported target."""
    step: int
    """Step at which the report is issued (the target's appearance)."""
    position: tuple[float, float]
    """Estimated position [m]."""
    heading: float
    """Estimated heading [rad]."""
    speed: float
    """Reported speed [m/s]."""


def make_report(
    target: int,
    step: int,
    true_position: NDArray[np.float64],
    true_heading: float,
    speed: float,
    position_sigma: float,
    heading_sigma: float,
    grid: Grid,
    rng: np.random.Generator,
) -> Report:
    """Draw a noisy report of a target's true state; the estimate is kept inside the area."""
    pos = np.asarray(true_position, dtype=np.float64) + rng.normal(0.0, position_sigma, 2)
    pos = np.clip(pos, 0.0, np.asarray(grid.size, dtype=np.float64))
    hdg = float(wrap(true_heading + rng.normal(0.0, heading_sigma)))
    return Report(target, step, (float(pos[0]), float(pos[1])), hdg, float(speed))


BUMP_FLOOR = 2.0**-60
"""Bump value below which ``1 - bump`` is exactly 1 in float64 (anything below 2^-54 is)."""


def support_radius(spread: float, amplitude: float) -> float:
    """Radius [m] outside which a bump of ``amplitude`` and ``spread`` is below BUMP_FLOOR.

    Example:
        >>> round(support_radius(600.0, 0.5) / 600.0, 2)  # in units of the spread
        9.04
    """
    if amplitude <= BUMP_FLOOR:
        return 0.0
    return float(spread) * math.sqrt(2.0 * math.log(float(amplitude) / BUMP_FLOOR))


@dataclass(frozen=True)
class Bump:
    """A report bump on its support: the values on rows ``ys`` and columns ``xs`` of the grid."""

    shape: tuple[int, int]
    """The grid's ``(N_y, N_x)``."""
    ys: slice
    xs: slice
    values: NDArray[np.float64]
    """``(len(ys), len(xs))`` bump values; the bump is below BUMP_FLOOR elsewhere."""

    def dense(self) -> NDArray[np.float64]:
        """The bump over all cells, shape ``(M,)`` (exact zeros outside the support)."""
        out = np.zeros(self.shape)
        out[self.ys, self.xs] = self.values
        return out.reshape(-1)


def report_bump(
    report: Report, grid: Grid, spread: float, amplitude: float, *, kernel: bool = False
) -> Bump:
    """The bump ``a exp(-|g - mu|^2 / (2 delta_0^2))`` on the cells of its support.

    The values are those of the whole-map formula, cell by cell; ``kernel``: by the compiled
    :func:`crsaet.belief.kernels.bump_values` (the same values), when numpy's loops are at
    hand.
    """
    px, py = report.position
    r = support_radius(spread, amplitude)
    ny, nx = grid.shape
    x0 = max(math.floor((px - r) / grid.dx - 0.5), 0)
    x1 = min(math.ceil((px + r) / grid.dx - 0.5), nx - 1)
    y0 = max(math.floor((py - r) / grid.dy - 0.5), 0)
    y1 = min(math.ceil((py + r) / grid.dy - 0.5), ny - 1)
    if r == 0.0 or x1 < x0 or y1 < y0:
        return Bump(grid.shape, slice(0, 0), slice(0, 0), np.zeros((0, 0)))
    ys, xs = slice(y0, y1 + 1), slice(x0, x1 + 1)
    compiled = bump_kernel() if kernel else None
    if compiled is not None:
        fn, table = compiled
        values = np.empty((y1 - y0 + 1, x1 - x0 + 1))
        fn(x0, y0, grid.dx, grid.dy, px, py, amplitude, 2.0 * spread * spread, values, table)
        return Bump(grid.shape, ys, xs, values)
    # the support's cell centres, a view (rows y0..y1, columns x0..x1); the squared
    # distance is the sum of its two squares, as a sum over the (x, y) axis adds them
    centres = grid.centers.reshape(ny, nx, 2)[y0 : y1 + 1, x0 : x1 + 1]
    d2 = (centres[..., 0] - px) ** 2 + (centres[..., 1] - py) ** 2
    values = amplitude * np.exp(-d2 / (2.0 * spread * spread))
    return Bump(grid.shape, ys, xs, values)


@functools.cache
def bump_kernel() -> tuple[Callable[..., Any], NDArray[np.int64]] | None:
    """:func:`crsaet.belief.kernels.bump_values` and its table of numpy's loops (numba
    imported, the kernel loaded or compiled, on first use); None without the loops."""
    from crsaet.belief.kernels import LOOPS, bump_values
    from crsaet.geometry.compiled import with_loops

    kernel = with_loops(bump_values, LOOPS)
    if kernel is not None:
        bump_values(0, 0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0, np.empty((1, 1)), kernel[1])
    return kernel


@functools.cache
def bumps_kernel() -> Callable[..., Any]:
    """:func:`crsaet.belief.kernels.apply_bumps`, loaded (or compiled) on first use."""
    from crsaet.belief.kernels import apply_bumps

    ints, maps = np.zeros(1, dtype=np.int64), np.zeros((1, 1))
    apply_bumps(maps, maps.view(np.uint64), ints, 1, np.zeros((1, 4), np.int64), maps[0], ints)
    return apply_bumps


def apply_reports(
    prob: NDArray[np.float64],
    bumps: Sequence[Bump],
    rows: NDArray[np.int64] | None = None,
    *,
    kernel: bool = False,
) -> None:
    """Fuse report bumps, in order, into the maps ``prob`` (``(n, M)``, C-contiguous) in place.

    Equal bit for bit to ``p <- 1 - (1 - p)(1 - bump)`` over every cell for each bump in
    turn. Outside the first bump's support that update is ``p <- 1 - (1 - p)``, which leaves
    ``p >= 1/2`` unchanged and is idempotent, and every value it or the bump formula
    produces is its fixed point: so later bumps only need their support.

    Args:
        prob: the maps, one row per UAV, updated in place.
        bumps: the bumps of :func:`report_bump`, in the order the reports are fused.
        rows: the rows to update, distinct (default all).
        kernel: by the compiled :func:`crsaet.belief.kernels.apply_bumps` (the same
            operations in their order, the same values).

    A row that holds, bit for bit, the map the row before it held (every UAV's at the start
    of a mission, the same prior) takes that row's result: the same values.
    """
    if not bumps:
        return
    if not prob.flags.c_contiguous:
        raise ValueError("apply_reports needs C-contiguous maps (it updates them in place)")
    order = list(range(prob.shape[0])) if rows is None else rows.tolist()
    if len(set(order)) != len(order):
        raise ValueError("apply_reports needs distinct rows")
    bits = prob.view(np.uint64)
    shape = bumps[0].shape
    if kernel:  # the repeated rows found in the kernel too, on the same bits
        boxes = np.array(
            [(b.ys.start, b.ys.stop, b.xs.start, b.xs.stop) for b in bumps], dtype=np.int64
        ).reshape(-1, 4)
        sizes = np.array([b.values.size for b in bumps], dtype=np.int64)
        values = np.concatenate([b.values.reshape(-1) for b in bumps])
        order_ = np.array(order, dtype=np.int64)
        bumps_kernel()(prob, bits, order_, shape[1], boxes, values, np.cumsum(sizes) - sizes)
        return
    repeats = [False] + [np.array_equal(bits[a], bits[b]) for a, b in itertools.pairwise(order)]
    first = bumps[0]
    for k, i in enumerate(order):
        flat = prob[i]
        if repeats[k]:
            flat[:] = prob[order[k - 1]]
            continue
        grid2 = flat.reshape(shape)
        inside = grid2[first.ys, first.xs].copy()
        low = np.flatnonzero(flat < 0.5)
        flat[low] = 1.0 - (1.0 - flat[low])
        grid2[first.ys, first.xs] = 1.0 - (1.0 - inside) * (1.0 - first.values)
        for b in bumps[1:]:
            grid2[b.ys, b.xs] = 1.0 - (1.0 - grid2[b.ys, b.xs]) * (1.0 - b.values)


def apply_report(prob: NDArray[np.float64], bump: Bump) -> NDArray[np.float64]:
    """Fuse a report bump into probability map(s) ``prob`` (``(..., M)``), returning a copy."""
    out = np.array(prob, dtype=np.float64, order="C", copy=True)
    apply_reports(out.reshape(-1, out.shape[-1]), [bump])
    return out
