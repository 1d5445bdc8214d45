"""The ``none`` predictor: the prior of step k is the posterior of step k-1 (SPEC §5)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks


class NonePredictor:
    """Identity prediction (a copy of the maps).

    Example:
        >>> import numpy as np
        >>> p = np.full((2, 4), 0.3)
        >>> q = NonePredictor().predict(p, None, None)  # type: ignore[arg-type]
        >>> bool(np.array_equal(q, p))
        True
    """

    name = "none"

    def predict(
        self, prob: NDArray[np.float64], knowledge: Knowledge, tracks: Tracks
    ) -> NDArray[np.float64]:
        return np.array(prob, dtype=np.float64, copy=True)
