"""The downward sensor (SPEC §4): a disc footprint with detection and false-alarm rates.

Each active UAV observes every cell of its footprint C_i(k): the reading is 1 with
probability p_d if an active target is in the cell, else with probability p_f. This is the
only path from the ground truth to the UAVs' beliefs.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from crsaet.geometry.grid import Grid


@dataclass(frozen=True)
class Observation:
    """One UAV's sensor readings at one step."""

    uav: int
    step: int
    cells: NDArray[np.int64]
    """Flat indices of the observed cells."""
    readings: NDArray[np.bool_]
    """b per observed cell."""


class Readings(NamedTuple):
    """One step's sensor readings of the fleet as one batch (:func:`sense`).

    Observation ``r`` is UAV ``uavs[r]``'s: cells ``cells[starts[r] : starts[r] +
    counts[r]]`` with their readings (:func:`split` makes the :class:`Observation` of each).
    """

    uavs: NDArray[np.int64]
    """``(k,)`` the observing UAVs."""
    cells: NDArray[np.int64]
    """``(total,)`` the observed cells, UAV after UAV."""
    readings: NDArray[np.bool_]
    """``(total,)`` b per observed cell."""
    counts: NDArray[np.int64]
    """``(k,)`` cells per observation."""
    starts: NDArray[np.int64]
    """``(k,)`` where each observation starts in ``cells``."""


def sense(
    grid: Grid,
    uav_xy: NDArray[np.float64],
    uav_ids: NDArray[np.int64],
    target_cells: NDArray[np.int64],
    sensor_radius: float,
    detection_prob: float,
    false_alarm_prob: float,
    rng: np.random.Generator,
    *,
    kernel: bool = False,
) -> Readings:
    """Sensor readings of the given UAVs, as one batch.

    Args:
        grid: the search grid.
        uav_xy: ``(k, 2)`` positions of the observing UAVs [m].
        uav_ids: ``(k,)`` their indices.
        target_cells: flat cells holding an active target (any order, repeats allowed).
        sensor_radius: R_s [m].
        detection_prob, false_alarm_prob: p_d, p_f.
        rng: the sensing stream.
        kernel: find the footprints and their occupied cells by the compiled kernel
            (:func:`footprint_kernel`; the same cells, in the same order).
    """
    ids = np.asarray(uav_ids, dtype=np.int64).reshape(-1)
    if kernel:
        g = grid
        xy = np.ascontiguousarray(uav_xy, dtype=np.float64).reshape(-1, 2)
        cells = np.ascontiguousarray(target_cells, dtype=np.int64).reshape(-1)
        flat, counts, starts, rate = footprint_kernel()(
            xy, float(sensor_radius), g.dx, g.dy, g.nx, g.ny, cells,
            float(detection_prob), float(false_alarm_prob),
        )  # fmt: skip
    else:
        targets = np.unique(np.asarray(target_cells, dtype=np.int64))
        flat, counts = grid.footprint_cells(uav_xy, sensor_radius)
        rate = np.where(_occupied(flat, targets), detection_prob, false_alarm_prob)
        flat, counts = np.asarray(flat, dtype=np.int64), np.asarray(counts, dtype=np.int64)
        starts = np.cumsum(counts) - counts
    if counts.size == 0:
        none = np.zeros(0, dtype=np.int64)
        return Readings(ids[:0], none, np.zeros(0, dtype=bool), none, none)
    # one draw for the fleet: the stream's values in the UAVs' order, as a draw per UAV
    readings = rng.random(flat.size) < rate
    return Readings(ids, flat, readings, counts, starts)


def split(batch: Readings, step: int) -> list[Observation]:
    """The :class:`Observation` of each UAV in ``batch`` (views of its arrays), at ``step``."""
    ends = (batch.starts + batch.counts).tolist()
    return [
        Observation(uid, step, batch.cells[a:b], batch.readings[a:b])
        for uid, a, b in zip(batch.uavs.tolist(), batch.starts.tolist(), ends, strict=True)
    ]


def _occupied(flat: NDArray[np.int64], targets: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Which of the cells ``flat`` hold a target (``targets`` sorted, distinct)."""
    if targets.size:
        # membership by binary search in the few occupied cells (as np.isin, cheaper)
        pos = np.searchsorted(targets, flat)
        occupied = targets[np.minimum(pos, targets.size - 1)] == flat
    else:
        occupied = np.zeros(flat.size, dtype=bool)
    return np.asarray(occupied)


@functools.cache
def footprint_kernel() -> Callable[..., Any]:
    """The compiled footprints: ``(xy, radius, dx, dy, nx, ny, target_cells, p_d, p_f) ->
    (flat, counts, starts, rate)``, the cells :meth:`Grid.footprint_cells
    <crsaet.geometry.grid.Grid.footprint_cells>` gives (each disc's bounding box row by row,
    a cell kept when ``(c_x - x)^2 + (c_y - y)^2 <= R_s^2``, the same operations without
    ``fastmath``), where each disc's cells start, and each cell's rate of a 1 (``p_d`` where
    a target is, else ``p_f``). numba is imported, and the kernel loaded or compiled, on
    first use.
    """
    import numba

    @numba.njit(cache=True, nogil=True)
    def footprints(
        xy: Any,
        radius: float,
        dx: float,
        dy: float,
        nx: int,
        ny: int,
        target_cells: Any,
        p_d: float,
        p_f: float,
    ) -> tuple[Any, Any, Any, Any]:  # pragma: no cover - compiled
        targets = np.unique(target_cells)  # sorted, distinct
        k = xy.shape[0]
        r2 = radius * radius
        counts = np.zeros(k, dtype=np.int64)
        box = np.empty((k, 4), dtype=np.int64)
        total = 0
        for u in range(k):
            x, y = xy[u, 0], xy[u, 1]
            box[u, 0] = max(np.int64(np.floor((x - radius) / dx - 0.5)), 0)
            box[u, 1] = min(np.int64(np.ceil((x + radius) / dx - 0.5)), nx - 1)
            box[u, 2] = max(np.int64(np.floor((y - radius) / dy - 0.5)), 0)
            box[u, 3] = min(np.int64(np.ceil((y + radius) / dy - 0.5)), ny - 1)
            total += max(box[u, 1] - box[u, 0] + 1, 0) * max(box[u, 3] - box[u, 2] + 1, 0)
        flat = np.empty(total, dtype=np.int64)
        rate = np.empty(total)
        n = 0
        nt = targets.shape[0]
        for u in range(k):
            x, y = xy[u, 0], xy[u, 1]
            for iy in range(box[u, 2], box[u, 3] + 1):
                ey = (iy + 0.5) * dy - y
                ey2 = ey * ey
                for ix in range(box[u, 0], box[u, 1] + 1):
                    ex = (ix + 0.5) * dx - x
                    if ex * ex + ey2 <= r2:
                        c = iy * nx + ix
                        flat[n] = c
                        pos = np.searchsorted(targets, c) if nt else 0
                        rate[n] = p_d if pos < nt and targets[pos] == c else p_f
                        counts[u] += 1
                        n += 1
        starts = np.empty(k, dtype=np.int64)
        at = 0
        for u in range(k):
            starts[u] = at
            at += counts[u]
        return flat[:n], counts, starts, rate[:n]

    # the first call loads (or compiles) the machine code: here, not in a mission's step
    footprints(np.zeros((1, 2)), 1.0, 1.0, 1.0, 1, 1, np.zeros(1, dtype=np.int64), 0.9, 0.1)
    return footprints
