"""The engine's compiled kernels: Bayes fusion, the separation metric, the detection check.

Each gives the values of its numpy reference bit for bit (``tests/sim/test_kernels.py``):
the same floating-point operations in the same order, without ``fastmath`` (no
reassociation, no fused multiply-add); the transcendental functions are numpy's, in numpy
or through its own loops (:mod:`crsaet.geometry.ufunc_loops`). A
:class:`~crsaet.sim.engine.Mission` built with ``kernels=True`` (the environments) uses
them; each is compiled on first use, cached on disk, and its loader makes a first call so
that the machine code is loaded with it, not in a mission's step.

**Fusion.** :meth:`BeliefMaps.fuse <crsaet.belief.maps.BeliefMaps.fuse>` is the reference:
it gathers the (UAV, cell) keys of every reading the active UAVs apply, in the order
received, sorts their distinct set (``np.unique``) and sums each key's log-likelihood
ratios in that order (``np.bincount``), then updates the touched cells in log-odds and
decays chi. :func:`fuse` gives the same keys and sums by one compiled pass per receiving
UAV (a scratch map of the sums from 0.0, added to in the order received; the touched cells
in increasing order), then the reference's update on them in one call
(:func:`crsaet.sim.bayes.bayes`, with numpy's own ``log``, ``log1p`` and ``tanh`` loops,
whose last bits differ from the C library's; the numpy update without those loops).

**Separation metric.** :func:`separation_stats` is
:func:`crsaet.sim.metrics.separation_stats` (``sqrt(dx^2 + dy^2)``, as ``np.linalg.norm``
computes it, for every pair and sample).

**Detection check.** :func:`confirmed` is the engine's ``_map_confirmed``: the cell of
each candidate target (``Grid.cell_at``) and whether some active UAV's map holds
``p >= delta_p`` there. :func:`first_reads` is the first-read metric's membership test
(``Mission._note_first_reads``): whether each target's cell is among the cells read.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.maps import (
    P_MAX,
    P_MIN,
    BeliefMaps,
    distinct_received,
    log_likelihood_ratio,
)
from crsaet.geometry.compiled import step_kernel, with_loops
from crsaet.geometry.grid import Grid
from crsaet.sim.metrics import StepSeparation
from crsaet.world.sensor import Observation, Readings, footprint_kernel
from crsaet.world.targets import motion_kernel


def load() -> None:
    """Load (or compile) the engine's kernels, the world's sensing and target-motion
    kernels and the step model's look-up now."""
    step_kernel()
    fusion_kernel()
    bayes_kernel()
    separation_kernel()
    detection_kernel()
    reads_kernel()
    footprint_kernel()
    motion_kernel()


def fuse(
    maps: BeliefMaps,
    received: Sequence[Sequence[Observation]],
    active: NDArray[np.bool_],
    detection_prob: float,
    false_alarm_prob: float,
    eta: float,
) -> None:
    """:meth:`BeliefMaps.fuse` of ``maps`` (same arguments, same values), by the kernel."""
    l1 = log_likelihood_ratio(detection_prob, false_alarm_prob, True)
    l0 = log_likelihood_ratio(detection_prob, false_alarm_prob, False)
    rows = np.flatnonzero(active)
    distinct, pair_row, pair_obs = distinct_received(received, rows)
    if distinct:
        sizes = np.array([o.cells.size for o in distinct], dtype=np.int64)
        cells = np.concatenate([o.cells for o in distinct]).astype(np.int64, copy=False)
        readings = np.concatenate([o.readings for o in distinct])
        idx, delta = fusion_kernel()(
            cells,
            readings,
            np.cumsum(sizes) - sizes,
            sizes,
            np.asarray(pair_row, dtype=np.int64),
            np.asarray(pair_obs, dtype=np.int64),
            maps.prob.shape[1],
            l1,
            l0,
        )
    else:
        idx, delta = np.empty(0, dtype=np.int64), np.empty(0)
    update(maps, idx, delta, rows, eta)


def fuse_sensed(
    maps: BeliefMaps,
    sensed: Readings,
    reach: NDArray[np.bool_],
    active: NDArray[np.bool_],
    detection_prob: float,
    false_alarm_prob: float,
    eta: float,
) -> None:
    """:func:`fuse` of the step's readings ``sensed`` over the delivery matrix ``reach``
    (:func:`crsaet.belief.comms.delivery_matrix`) when no message waits (latency 0): the
    lists :meth:`Exchange.route <crsaet.belief.comms.Exchange.route>` would build hold, per
    receiving UAV, the observations of the UAVs it reaches in observation order, so the
    (UAV, observation) pairs are ``np.nonzero`` of the matrix's rows and columns, in the
    order received; the same keys and sums, the same update."""
    l1 = log_likelihood_ratio(detection_prob, false_alarm_prob, True)
    l0 = log_likelihood_ratio(detection_prob, false_alarm_prob, False)
    rows = np.flatnonzero(active)
    pair, obs = np.nonzero(reach[rows][:, sensed.uavs])
    idx, delta = fusion_kernel()(
        sensed.cells,
        sensed.readings,
        sensed.starts,
        sensed.counts,
        rows[pair].astype(np.int64),
        obs.astype(np.int64),
        maps.prob.shape[1],
        l1,
        l0,
    )
    update(maps, idx, delta, rows, eta)


def update(
    maps: BeliefMaps,
    idx: NDArray[np.int64],
    delta: NDArray[np.float64],
    rows: NDArray[np.intp],
    eta: float,
) -> None:
    """:meth:`BeliefMaps.apply_sums` of the sorted keys ``idx`` and sums ``delta``, by
    :func:`crsaet.sim.bayes.bayes` (the numpy update without numpy's loops)."""
    kernel = bayes_kernel()
    if kernel is None:  # numpy's loops not at hand: the reference's numpy update
        maps.apply_sums(idx, delta, rows, eta)
        return
    # from here on, the reference's operations on the same keys and sums, in one call
    bayes, table = kernel
    maps.prob = np.ascontiguousarray(maps.prob)
    maps.unc = np.ascontiguousarray(maps.unc)
    if idx.size and not 0 <= idx[0] <= idx[-1] < maps.prob.size:  # sorted keys
        raise IndexError(f"fusion: a key beyond the maps ({idx[0]}..{idx[-1]})")
    bayes(maps.prob, maps.unc, idx, delta, rows.astype(np.int64), eta, P_MIN, P_MAX, table)


@functools.cache
def bayes_kernel() -> tuple[Callable[..., Any], NDArray[np.int64]] | None:
    """The compiled end of :func:`fuse`, :func:`crsaet.sim.bayes.bayes`, and its table of
    numpy's loops (its module, and numba, imported on first use), loaded now; None without
    numpy's loops."""
    from crsaet.sim.bayes import LOOPS, bayes

    kernel = with_loops(bayes, LOOPS)
    if kernel is not None:  # the first call loads (or compiles) the machine code now
        one, ints = np.zeros((1, 1)), np.zeros(1, np.int64)
        bayes(one, one.copy(), ints, np.zeros(1), ints, 0.5, P_MIN, P_MAX, kernel[1])
    return kernel


@functools.cache
def fusion_kernel() -> Callable[..., Any]:
    """The compiled keys and sums of :func:`fuse` (numba is imported on first use)."""
    import numba

    @numba.njit(cache=True, nogil=True)
    def keys_and_sums(
        cells: Any,
        readings: Any,
        first: Any,
        sizes: Any,
        pair_row: Any,
        pair_obs: Any,
        n_cells: int,
        l1: float,
        l0: float,
    ) -> tuple[Any, Any]:  # pragma: no cover - compiled
        n_pairs = pair_row.shape[0]
        total = 0
        for q in range(n_pairs):
            total += sizes[pair_obs[q]]
        keys = np.empty(total, dtype=np.int64)
        sums = np.empty(total, dtype=np.float64)
        acc = np.zeros(n_cells, dtype=np.float64)
        seen = np.zeros(n_cells, dtype=np.bool_)
        touched = np.empty(total, dtype=np.int64)
        out = 0
        q = 0
        while q < n_pairs:
            row = pair_row[q]
            n_touched = 0
            lo, hi = n_cells, -1
            # every pair of this receiver, in the order received
            while q < n_pairs and pair_row[q] == row:
                o = pair_obs[q]
                a = first[o]
                for t in range(a, a + sizes[o]):
                    c = cells[t]
                    if not seen[c]:
                        seen[c] = True
                        touched[n_touched] = c
                        n_touched += 1
                        lo = min(lo, c)
                        hi = max(hi, c)
                    acc[c] += l1 if readings[t] else l0
                q += 1
            base = row * n_cells
            if hi - lo < 16 * n_touched:  # the touched cells in order: scan their range
                for c in range(lo, hi + 1):
                    if seen[c]:
                        keys[out] = base + c
                        sums[out] = acc[c]
                        out += 1
                        acc[c] = 0.0
                        seen[c] = False
            else:  # sparse over a large map: sort them
                mine = np.sort(touched[:n_touched])
                for t in range(n_touched):
                    c = mine[t]
                    keys[out] = base + c
                    sums[out] = acc[c]
                    out += 1
                    acc[c] = 0.0
                    seen[c] = False
        return keys[:out], sums[:out]

    # the first call loads (or compiles) the machine code: here, not in a mission's step
    one = np.zeros(1, dtype=np.int64)
    keys_and_sums(one, np.zeros(1, dtype=np.bool_), one, one + 1, one, one, 1, 0.0, 0.0)
    return keys_and_sums


def separation_stats(
    paths: NDArray[np.float64], flew: NDArray[np.intp], distance: float
) -> StepSeparation:
    """:func:`crsaet.sim.metrics.separation_stats` of ``paths[flew][:, :, :2]`` (``flew``:
    the indices of at least two UAVs; ``paths`` ``(n, S + 1, >= 2)``), by the kernel."""
    low, below, closest = separation_kernel()(
        np.ascontiguousarray(paths, dtype=np.float64), flew.astype(np.int64), float(distance)
    )
    return StepSeparation(float(low), int(below), closest)


@functools.cache
def separation_kernel() -> Callable[..., Any]:
    """The compiled separation metric (numba is imported on first use)."""
    import numba

    @numba.njit(cache=True, nogil=True)
    def separation(
        paths: Any, flew: Any, distance: float
    ) -> tuple[float, int, Any]:  # pragma: no cover - compiled
        n = flew.shape[0]
        samples = paths.shape[1]
        closest = np.full(n, np.inf)
        low = np.inf
        below = 0
        for a in range(n):
            pa = paths[flew[a]]
            for b in range(a + 1, n):
                pb = paths[flew[b]]
                pair = np.inf
                for t in range(samples):
                    dx = pa[t, 0] - pb[t, 0]
                    dy = pa[t, 1] - pb[t, 1]
                    d = np.sqrt(dx * dx + dy * dy)
                    pair = min(pair, d)
                    if t > 0 and d < distance:
                        below += 1
                low = min(low, pair)
                closest[a] = min(closest[a], pair)
                closest[b] = min(closest[b], pair)
        return low, below, closest

    separation(np.zeros((2, 1, 2)), np.arange(2), 1.0)
    return separation


def first_reads(
    read: NDArray[np.int64],
    positions: NDArray[np.float64],
    todo: Sequence[int],
    grid: Grid,
    mark: NDArray[np.bool_],
) -> NDArray[np.bool_]:
    """Whether the cell (``grid.cell_at``) of each target ``todo`` is among the cells
    ``read``, by the kernel; ``mark`` ``(M,)`` is a scratch mask, all False (and again
    after)."""
    return np.asarray(
        reads_kernel()(
            np.ascontiguousarray(read, dtype=np.int64),
            np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 2),
            np.asarray(todo, dtype=np.int64),
            grid.dx,
            grid.dy,
            grid.nx,
            grid.ny,
            mark,
        )
    )


@functools.cache
def reads_kernel() -> Callable[..., Any]:
    """The compiled first-read check (numba is imported on first use)."""
    import numba

    from crsaet.belief.kernels import cell_xy

    @numba.njit(cache=True, nogil=True)
    def reads(
        read: Any, xy: Any, todo: Any, dx: float, dy: float, nx: int, ny: int, mark: Any
    ) -> Any:  # pragma: no cover - compiled
        for c in read:
            mark[c] = True
        hit = np.zeros(todo.shape[0], dtype=np.bool_)
        for t in range(todo.shape[0]):
            j = todo[t]
            ix, iy = cell_xy(xy[j, 0], xy[j, 1], dx, dy, nx, ny)
            hit[t] = mark[iy * nx + ix]
        for c in read:
            mark[c] = False
        return hit

    one = np.zeros(1, dtype=np.int64)
    reads(one, np.zeros((1, 2)), one, 1.0, 1.0, 1, 1, np.zeros(1, dtype=np.bool_))
    return reads


def confirmed(
    prob: NDArray[np.float64],
    active: NDArray[np.bool_],
    targets: NDArray[np.bool_],
    detected: NDArray[np.bool_],
    positions: NDArray[np.float64],
    grid: Grid,
    threshold: float,
) -> NDArray[np.bool_]:
    """The active targets not yet ``detected`` whose cell (``grid.cell_at(positions)``)
    the ``prob`` row of some ``active`` UAV holds at ``>= threshold``, by the kernel."""
    return np.asarray(
        detection_kernel()(
            np.ascontiguousarray(prob),
            active,
            targets,
            detected,
            np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 2),
            grid.dx,
            grid.dy,
            grid.nx,
            grid.ny,
            float(threshold),
        )
    )


@functools.cache
def detection_kernel() -> Callable[..., Any]:
    """The compiled detection check (numba is imported on first use)."""
    import numba

    from crsaet.belief.kernels import cell_xy

    @numba.njit(cache=True, nogil=True)
    def detection(
        prob: Any,
        active: Any,
        targets: Any,
        detected: Any,
        xy: Any,
        dx: float,
        dy: float,
        nx: int,
        ny: int,
        threshold: float,
    ) -> Any:  # pragma: no cover - compiled
        out = np.zeros(targets.shape[0], dtype=np.bool_)
        for j in range(targets.shape[0]):
            if not targets[j] or detected[j]:
                continue
            ix, iy = cell_xy(xy[j, 0], xy[j, 1], dx, dy, nx, ny)
            m = iy * nx + ix
            for i in range(active.shape[0]):
                if active[i] and prob[i, m] >= threshold:
                    out[j] = True
                    break
        return out

    one = np.ones(1, dtype=np.bool_)
    detection(np.zeros((1, 1)), one, one, ~one, np.zeros((1, 2)), 1.0, 1.0, 1, 1, 0.5)
    return detection
