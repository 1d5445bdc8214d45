"""What the UAVs know at decision time — never the ground truth of the targets.

A :class:`Knowledge` is built by the engine each step from the UAVs' own poses (each UAV
knows its own pose; neighbours' poses arrive over the communication graph), the
communication graph itself, the intelligence reports issued so far and the targets
declared found. Stages (prediction, allocation, planning) receive it instead of the world.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.reports import Report


@dataclass(frozen=True)
class Knowledge:
    """The fleet's information at the start of step ``step``.

    Attributes:
        step: the decision step k.
        poses: UAV poses ``(n_uav, 3)`` (x [m], y [m], heading [rad]); rows of failed UAVs
            hold their last pose and must be ignored (see ``active``).
        active: ``(n_uav,)`` bool, False once a UAV has failed.
        neighbours: ``(n_uav, n_uav)`` bool adjacency of the communication graph between
            active UAVs (no self loops).
        reports: the intelligence reports issued up to this step, one per appeared target.
        found: ``(n_targets,)`` bool, targets declared found (a confirmed detection is
            announced to the fleet; their tracks close).
    """

    step: int
    poses: NDArray[np.float64]
    active: NDArray[np.bool_]
    neighbours: NDArray[np.bool_]
    reports: tuple[Report, ...] = ()
    found: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))

    @property
    def n_uavs(self) -> int:
        return int(self.poses.shape[0])

    def known_uavs(self, i: int) -> NDArray[np.int64]:
        """Indices of the UAVs whose pose UAV ``i`` knows: itself and its neighbours."""
        idx = np.flatnonzero(self.neighbours[i])
        return np.concatenate([[i], idx]).astype(np.int64)
