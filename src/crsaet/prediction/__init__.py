"""Prediction stage (SPEC §5): maps each UAV's posterior of step k-1 to its prior of step k.

Predictors by name (:class:`crsaet.config.PredictorKind`): ``none``, ``gaussian``
(GP-Baseline), ``isotropic`` (graph heat diffusion) and ``directional`` (DG-Prediction).
:class:`Tracker` keeps every UAV's track of every target, used by ``directional`` and by
allocation.

Example:
    >>> from crsaet.config import PredictionConfig, Scenario
    >>> s = Scenario.model_validate({"uavs": [{"position": [100, 100]}],
    ...                              "targets": [{"position": [3000, 1500]}]})
    >>> make_predictor(PredictionConfig(kind="isotropic"), s).name
    'isotropic'
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracker, Tracks
from crsaet.config import PredictionConfig, PredictorKind, Scenario
from crsaet.prediction.base import Predictor
from crsaet.prediction.directional import DirectionalPredictor
from crsaet.prediction.gaussian import GaussianPredictor
from crsaet.prediction.isotropic import IsotropicPredictor
from crsaet.prediction.none import NonePredictor

__all__ = [
    "DirectionalPredictor",
    "GaussianPredictor",
    "IsotropicPredictor",
    "NonePredictor",
    "PeakHold",
    "Predictor",
    "Tracker",
    "Tracks",
    "make_predictor",
]


class PeakHold:
    """Wraps a predictor so that no cell's probability decreases: ``max(p, predicted)``."""

    def __init__(self, inner: Predictor) -> None:
        self.inner = inner
        self.name = f"{inner.name}+peak-hold"

    def predict(
        self, prob: NDArray[np.float64], knowledge: Knowledge, tracks: Tracks
    ) -> NDArray[np.float64]:
        out = self.inner.predict(prob, knowledge, tracks)
        rows = np.flatnonzero(knowledge.active)
        out[rows] = np.maximum(out[rows], prob[rows])
        return out


def make_predictor(config: PredictionConfig, scenario: Scenario) -> Predictor:
    """The predictor named by ``config.kind``, built for ``scenario``."""
    inner = _make(config, scenario)
    return PeakHold(inner) if config.peak_hold else inner


def _make(config: PredictionConfig, scenario: Scenario) -> Predictor:
    kind = PredictorKind(config.kind)
    if kind is PredictorKind.NONE:
        return NonePredictor()
    if kind is PredictorKind.GAUSSIAN:
        return GaussianPredictor(scenario)
    if kind is PredictorKind.ISOTROPIC:
        return IsotropicPredictor(config, scenario)
    return DirectionalPredictor(config, scenario)
