"""No-Allocation (ref. [16], SPEC §6 baselines): every UAV plans on its own map only."""

from __future__ import annotations

from crsaet.belief.assignment import Assignment
from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.config import AllocationConfig, Scenario


class NoAllocation:
    """Assigns nothing: every UAV gets -1 and explores.

    Example:
        >>> import numpy as np
        >>> know = Knowledge(0, np.zeros((2, 3)), np.ones(2, bool), np.zeros((2, 2), bool))
        >>> NoAllocation().allocate(know, Tracks.empty(2, 3)).target.tolist()
        [-1, -1]
    """

    name = "none"

    def __init__(
        self, config: AllocationConfig | None = None, scenario: Scenario | None = None
    ) -> None:
        self.config = config

    def allocate(self, knowledge: Knowledge, tracks: Tracks) -> Assignment:
        """Return the empty assignment (NaN utilities, no rounds)."""
        return Assignment.unassigned(knowledge.n_uavs, tracks.n_targets)
