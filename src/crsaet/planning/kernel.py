"""The DC-RTO objective in one compiled pass: a numba kernel equal, bit for bit, to numpy.

:meth:`PlanningObjective.reference <crsaet.planning.objective.PlanningObjective.reference>`
evaluates Eq. 18 with whole-array numpy operations (the motion look-up and rollout, the
union-of-footprints sums of :class:`~crsaet.planning.coverage.CoverageWindow`, the cost
terms). ``compiled.evaluate`` does the same floating-point operations in the same order for
every candidate in one pass, without the temporaries, so the values are the same bits. Doing so
takes care over how numpy rounds:

* **Sums.** numpy adds a reduction over a non-contiguous axis (every ``sum(axis=0)`` of a
  ``(P, N)`` array with ``N >= 2``) one row at a time from 0.0, and a reduction over a
  contiguous axis (the bitwise sums of gapped rows) pairwise with eight accumulators
  (``compiled.pairwise``). The kernel adds in those orders; a batch of one candidate (where
  numpy's reductions become pairwise) is left to the reference, and C2's step sums of a
  single near candidate are added pairwise.
* **The chord products.** ``CoverageWindow`` computes ``rho^2 - s^2 (k - y)^2`` as a
  ``matmul`` of ``[1, k, k^2]`` with three coefficients, which the BLAS evaluates as a chain
  of fused multiply-adds on this machine's kernels and as separate products and sums on
  others. :func:`chord_rounding` finds out which, once per process, by comparing the BLAS
  with both; the kernel uses the one found, and is not used at all if neither matches.
* **Functions.** ``cos``, ``sin``, ``sqrt`` and ``hypot`` are the C library's in numpy and
  in numba alike; numpy's ``exp`` and ``expm1`` are its own SIMD code. So the pass only
  counts the candidates within D_safe of a neighbour, and when there are any (about a third
  of scenario1's evaluations), :func:`add_repulsion` computes C2 in compiled pieces around
  numpy's two exponentials, applied to arrays made as
  :func:`~crsaet.planning.objective.collision_cost` makes them.
* **No fast-math, no contraction.** numba's default: ``a * b + c`` stays two roundings.
  Truncating casts, NaN propagation of ``np.maximum`` / ``np.minimum`` and NaN skipping of
  ``np.fmax`` / ``np.fmin`` are written out explicitly.

``tests/planning/test_objective_kernel.py`` checks equality with ``np.array_equal`` on random
candidates (many UAVs, windows at the map border, zones, neighbours, horizons 1 to 9). The
kernel is compiled on first use and cached on disk (``cache=True``), like
:mod:`crsaet.prediction.stencil`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from crsaet.planning.coverage import CoverageWindow
from crsaet.planning.problem import PlanningProblem

F64 = NDArray[np.float64]

# Layout of the per-batch constants ``consts`` ``(11, N)``.
POSE_X, POSE_Y, POSE_PSI, COS0, SIN0, OFF_X, OFF_Y, FIRST, GOAL_X, GOAL_Y, START = range(11)
N_CONSTS = 11

# Layout of the float parameters ``fpar``.
(
    F_SCALE,
    F_SHIFT,
    F_TOP_NODE,
    F_INV_DX,
    F_INV_DY,
    F_RHO_Y,
    F_RHO2,
    F_NEG_ASPECT2,
    F_TWO_ASPECT2,
    F_W3,
    F_W4,
    F_W5,
    F_WB,
    F_WA,
    F_SAFE2,
    F_SIZE_X,
    F_SIZE_Y,
    F_HALF_X,
    F_HALF_Y,
    F_INNER_X,
    F_INNER_Y,
    F_INV_STEP,
) = range(22)
N_FPAR = 22

# Layout of the integer parameters ``ipar``.
I_LAST_NODE, I_HEIGHT, I_WIDTH, I_WORDS, I_FUSED, I_NEAR_UAV, I_NEAR_ZONE, I_NEAR_BORDER = range(8)
I_LOITER = 8
N_IPAR = 9

# Rows of the output ``out`` ``(6, N)``.
TOTAL, UNION, C1, C3, BORDER, JA = range(6)
N_OUT = 6

WORD = 62
"""Columns per bit-mask word, as in :mod:`crsaet.planning.coverage`."""


class StepConstants(NamedTuple):
    """What the kernel reads that is fixed over a step: the motion table, the parameters
    ``fpar`` and ``ipar`` (layouts above; the per-batch flags are set by the caller), the
    neighbours' predictions ``(2, P + 1, J)``, the zones ``(Z, 3)`` (centre, R_all) and the
    loiter centres ``(2, 2)`` (UAV frame)."""

    table: F64
    fpar: F64
    ipar: NDArray[np.int64]
    others: F64
    zones: F64
    loiter: F64

    @classmethod
    def of(
        cls, pb: PlanningProblem, coverage: CoverageWindow, others_x: F64, others_y: F64
    ) -> StepConstants:
        """The constants of a step's problem, its coverage window and the neighbours kept."""
        motion, w, size, loiter = pb.motion, pb.weights, pb.size, pb.loiter
        table, scale, offset = motion.lookup_constants()
        rho_y, rho2, aspect2, words = coverage.scan_constants
        hx, hy = 0.5 * size[0], 0.5 * size[1]
        radius = 0.0 if loiter is None else loiter.radius
        f = np.empty(N_FPAR)
        f[[F_SCALE, F_SHIFT, F_TOP_NODE]] = scale, offset, motion.NODES - 1
        f[[F_INV_DX, F_INV_DY]] = 1.0 / pb.grid.dx, 1.0 / pb.grid.dy
        f[[F_RHO_Y, F_RHO2, F_NEG_ASPECT2, F_TWO_ASPECT2]] = rho_y, rho2, -aspect2, 2.0 * aspect2
        f[[F_W3, F_W4, F_W5, F_WB, F_WA]] = w.w3, w.w4, w.w5, w.w_border, w.w_assign
        f[F_SAFE2] = pb.safe_distance * pb.safe_distance
        f[[F_SIZE_X, F_SIZE_Y, F_HALF_X, F_HALF_Y]] = size[0], size[1], hx, hy
        f[[F_INNER_X, F_INNER_Y]] = hx - radius, hy - radius
        f[F_INV_STEP] = 1.0 / motion.step_distance
        ipar = np.zeros(N_IPAR, dtype=np.int64)
        ipar[[I_LAST_NODE, I_HEIGHT, I_WIDTH, I_WORDS]] = (
            motion.NODES - 2,
            coverage.height,
            coverage.width,
            words,
        )
        ipar[I_LOITER] = loiter is not None
        ipar[I_FUSED] = chord_rounding() == 1
        zones = np.column_stack([pb.zone_centers, pb.zone_cost_radius]).reshape(-1, 3)
        return cls(
            table=np.ascontiguousarray(table),
            fpar=f,
            ipar=ipar,
            others=np.ascontiguousarray(np.stack([others_x, others_y])),
            zones=np.ascontiguousarray(zones, dtype=np.float64),
            loiter=np.zeros((2, 2)) if loiter is None else np.ascontiguousarray(loiter.centers),
        )


class Kernels(NamedTuple):
    """The compiled functions: the objective pass, the chord products alone, C2's pieces."""

    evaluate: Callable[..., int]
    chords: Callable[..., None]
    repulsion_hits: Callable[..., tuple[NDArray[np.int64], F64, F64, F64]]
    repulsion_forces: Callable[..., tuple[F64, F64]]
    repulsion_total: Callable[..., None]


@functools.cache
def kernels() -> Kernels:
    """The compiled kernels (numba imported, the kernels loaded or compiled, on first use)."""
    from crsaet.planning import compiled

    return Kernels(
        compiled.evaluate,
        compiled.chords,
        compiled.repulsion_hits,
        compiled.repulsion_forces,
        compiled.repulsion_total,
    )


@functools.cache
def chord_rounding() -> int:
    """How this machine's BLAS rounds ``CoverageWindow``'s chord products: 1 as a chain of
    fused multiply-adds, 0 as separate products and sums, -1 neither (the kernel is not used).

    Compares ``np.matmul`` of ``[1, k, k^2]`` (41 rows) with random coefficients of the form
    the window uses, on batches of 2, 7 and 64 candidates, against both roundings; every
    batch must match the same one.
    """
    rng = np.random.default_rng(20261217)
    kern = kernels()
    rows, p = 41, 3
    k = np.arange(rows, dtype=np.float64)
    powers = np.column_stack([np.ones(rows), k, k * k])
    found = set()
    for n in (2, 7, 64):
        y = rng.uniform(-2.0, 45.0, (p, n))
        aspect2 = rng.uniform(0.5, 2.0)
        coef = np.empty((p, 3, n))
        coef[:, 0] = y * y * -aspect2 + rng.uniform(50.0, 300.0)
        coef[:, 1] = y * (2.0 * aspect2)
        coef[:, 2] = -aspect2
        blas = np.matmul(powers, coef)
        match = -1
        for fused in (1, 0):
            mine = np.empty((p, rows, n))
            kern.chords(coef, rows, fused == 1, mine)
            if np.array_equal(mine, blas):
                match = fused
                break
        found.add(match)
    return found.pop() if len(found) == 1 else -1


def objective_kernel() -> Callable[..., int] | None:
    """The compiled objective pass, or None where the BLAS rounds neither way it knows."""
    return kernels().evaluate if chord_rounding() >= 0 else None


def add_repulsion(
    states: F64,
    near: NDArray[np.intp],
    pairs: NDArray[np.bool_],
    step: StepConstants,
    ipar: NDArray[np.int64],
    hits: int,
    repulsion: tuple[float, float, float, float],
    out: F64,
) -> None:
    """Add C2 to the totals ``out`` of a batch in which ``compiled.evaluate`` found ``hits``
    candidates within D_safe of a neighbour, as
    :func:`~crsaet.planning.objective.collision_cost` computes it.

    The compiled pieces do its arithmetic; its two exponentials are numpy's, computed on
    arrays made as ``collision_cost`` makes them (numpy's ``exp`` and ``expm1`` are its own
    SIMD code, not the C library's).

    Args:
        states: ``(3, P + 1, N)`` the kernel's x, y, psi; near, pairs: the batch's near
            candidates and their neighbour pairs; step, ipar: the kernel's constants.
        repulsion: ``(D_safe, k_f, omega_f, phi_max)``.
    """
    safe, gain, decay, sector = repulsion
    kern = kernels()
    cell, rx, ry, dist = kern.repulsion_hits(states, step.others, pairs, near, safe * safe, hits)
    decayed = np.exp(-decay * dist / safe)
    fx, fy = kern.repulsion_forces(
        states, near, cell, rx, ry, dist, decayed, gain, math.cos(sector)
    )
    fmag = np.hypot(fx, fy)
    kern.repulsion_total(states, near, fx, fy, fmag, np.expm1(fmag), step.fpar, ipar, out)
