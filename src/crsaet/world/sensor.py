"""The downward sensor (SPEC §4): a disc footprint with detection and false-alarm rates.

Each active UAV observes every cell of its footprint C_i(k): the reading is 1 with
probability p_d if an active target is in the cell, else with probability p_f. This is the
only path from the ground truth to the UAVs' beliefs.
"""

from __future__ import annotations

from dataclasses import dataclass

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


def observe(
    grid: Grid,
    uav_xy: NDArray[np.float64],
    uav_ids: NDArray[np.int64],
    target_cells: NDArray[np.int64],
    sensor_radius: float,
    detection_prob: float,
    false_alarm_prob: float,
    step: int,
    rng: np.random.Generator,
) -> list[Observation]:
    """Sensor readings of the given UAVs.

    Args:
        grid: the search grid.
        uav_xy: ``(k, 2)`` positions of the observing UAVs [m].
        uav_ids: ``(k,)`` their indices.
        target_cells: flat cells holding an active target (any order, repeats allowed).
        sensor_radius: R_s [m].
        detection_prob, false_alarm_prob: p_d, p_f.
        step: the step number, stored in each observation.
        rng: the sensing stream.
    """
    flat, counts = grid.footprint_cells(uav_xy, sensor_radius)
    if counts.size == 0:
        return []
    targets = np.unique(np.asarray(target_cells, dtype=np.int64))
    if targets.size:
        # membership by binary search in the few occupied cells (as np.isin, cheaper)
        pos = np.searchsorted(targets, flat)
        occupied = targets[np.minimum(pos, targets.size - 1)] == flat
    else:
        occupied = np.zeros(flat.size, dtype=bool)
    rate = np.where(occupied, detection_prob, false_alarm_prob)
    # one draw for the fleet: the stream's values in the UAVs' order, as a draw per UAV
    readings = rng.random(flat.size) < rate
    ends = np.cumsum(counts).tolist()
    starts = [0, *ends[:-1]]
    return [
        Observation(uid, step, flat[a:b], readings[a:b])
        for uid, a, b in zip(np.asarray(uav_ids).tolist(), starts, ends, strict=True)
    ]
