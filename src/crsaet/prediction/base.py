"""The prediction stage protocol (SPEC §5).

A predictor maps every active UAV's posterior ``p^i(k-1)`` to its prior ``p_s^i(k)`` before
sensing. Each UAV predicts on its own map with what it knows (its tracks, the UAV poses it
knows); the fleet is processed in one call over the leading UAV axis.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from crsaet.prediction.tracks import Tracks
from crsaet.sim.knowledge import Knowledge


class Predictor(Protocol):
    """Maps posteriors ``(n_uav, M)`` to priors ``(n_uav, M)``, values kept in [0, 1]."""

    name: str

    def predict(
        self, prob: NDArray[np.float64], knowledge: Knowledge, tracks: Tracks
    ) -> NDArray[np.float64]:
        """Return the predicted prior maps; rows of inactive UAVs may be left unchanged."""
        ...
