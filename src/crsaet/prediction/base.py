"""The prediction stage protocol (SPEC §5).

A predictor maps every active UAV's posterior ``p^i(k-1)`` to its prior ``p_s^i(k)`` before
sensing. Each UAV predicts on its own map with what it knows (its tracks, the UAV poses it
knows); the fleet is processed in one call over the leading UAV axis.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from crsaet import parallel
from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.config import PredictionConfig, Scenario
from crsaet.registry import Registry


class Predictor(Protocol):
    """Maps posteriors ``(n_uav, M)`` to priors ``(n_uav, M)``, values kept in [0, 1]."""

    name: str

    def predict(
        self, prob: NDArray[np.float64], knowledge: Knowledge, tracks: Tracks
    ) -> NDArray[np.float64]:
        """Return the predicted prior maps; rows of inactive UAVs may be left unchanged."""
        ...


PredictorFactory = Callable[[PredictionConfig, Scenario], Predictor]
"""Builds a predictor from the method's prediction parameters and the (redacted) scenario."""

PREDICTORS: Registry[PredictorFactory] = Registry("crsaet.predictors", "predictor")
"""Predictors by name (``prediction.kind``); entry-point group ``crsaet.predictors``."""


def map_active_rows(
    prob: NDArray[np.float64],
    active: NDArray[np.bool_],
    fn: Callable[[NDArray[np.float64]], NDArray[np.float64]],
) -> NDArray[np.float64]:
    """Apply ``fn`` to the maps of the active UAVs, clip to [0, 1], leave the others as given.

    ``fn`` receives ``(n_active, M)`` maps and must not modify them. When every UAV is active
    the maps are passed without a gather/scatter copy (what matters on large grids).

    Example:
        >>> p = np.array([[0.2, 0.4], [0.6, 0.8]])
        >>> map_active_rows(p, np.array([False, True]), lambda q: 2 * q).tolist()
        [[0.2, 0.4], [1.0, 1.0]]
    """
    prob = np.asarray(prob, dtype=np.float64)
    rows = np.flatnonzero(np.asarray(active, dtype=bool))
    if rows.size == prob.shape[0]:
        out = np.asarray(fn(prob), dtype=np.float64).reshape(prob.shape)
        if out is prob or np.shares_memory(out, prob):
            out = out.copy()
        return parallel.each_map(np.clip, out, 0.0, 1.0)
    out = prob.copy()
    if rows.size:
        out[rows] = np.clip(np.asarray(fn(prob[rows])).reshape(rows.size, -1), 0.0, 1.0)
    return out
