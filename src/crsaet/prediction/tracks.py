"""Track estimates of the targets, one set per UAV (SPEC §5.1).

A track is what UAV i believes of target j: a position estimate (the peak of its own map
near the last estimate), an escape heading and a speed. Tracks start from the intelligence
report and are the targets that allocation works on (SPEC §6): allocation never sees the
ground truth (except the ``oracle`` reference).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass
class Tracks:
    """Per-UAV target estimates.

    Attributes:
        position: ``(n_uav, n_targets, 2)`` estimated positions [m].
        heading: ``(n_uav, n_targets)`` estimated headings [rad].
        speed: ``(n_uav, n_targets)`` estimated speeds [m/s].
        valid: ``(n_uav, n_targets)`` bool: a report exists and the target is not yet
            declared found. Invalid entries hold NaN positions and must be ignored.
    """

    position: NDArray[np.float64]
    heading: NDArray[np.float64]
    speed: NDArray[np.float64]
    valid: NDArray[np.bool_]

    @classmethod
    def empty(cls, n_uavs: int, n_targets: int) -> Tracks:
        return cls(
            position=np.full((n_uavs, n_targets, 2), np.nan),
            heading=np.zeros((n_uavs, n_targets)),
            speed=np.zeros((n_uavs, n_targets)),
            valid=np.zeros((n_uavs, n_targets), dtype=bool),
        )

    @property
    def n_targets(self) -> int:
        return int(self.valid.shape[1])

    def copy(self) -> Tracks:
        return Tracks(self.position.copy(), self.heading.copy(), self.speed.copy(),
                      self.valid.copy())
