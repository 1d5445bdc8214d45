"""Which UAV pursues which target: the outcome of the allocation stage (SPEC §6).

The assignment is what the fleet has agreed on at step k; the planners read it as part of
what each UAV knows, so it lives beside the other beliefs rather than in allocation/ (the
stages do not import each other).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Assignment:
    """The outcome of one allocation.

    Attributes:
        target: ``(n_uav,)`` index of the assigned target per UAV, -1 for none.
        goal: ``(n_uav, 2)`` the assigned target's estimated position [m] as the assigned
            UAV knows it (NaN for none): the reference destination of the planner.
        utility: ``(n_uav, n_targets)`` raw utilities u_ij (NaN where not eligible).
        propagated: ``(n_uav, n_targets)`` propagated utilities u~_ij (NaN where not
            eligible).
        rounds: auction rounds used (0 for allocators without rounds).
    """

    target: NDArray[np.int64]
    goal: NDArray[np.float64]
    utility: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    propagated: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    rounds: int = 0

    @classmethod
    def unassigned(cls, n_uavs: int, n_targets: int = 0) -> Assignment:
        return cls(
            target=np.full(n_uavs, -1, dtype=np.int64),
            goal=np.full((n_uavs, 2), np.nan),
            utility=np.full((n_uavs, n_targets), np.nan),
            propagated=np.full((n_uavs, n_targets), np.nan),
        )
