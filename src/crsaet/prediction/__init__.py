"""Prediction stage (SPEC §5): maps each UAV's posterior of step k-1 to its prior of step k.

Predictors registered by name in :data:`~crsaet.prediction.base.PREDICTORS`: ``none``,
``gaussian`` (GP-Baseline), ``isotropic`` (graph heat diffusion), ``directional``
(DG-Prediction) and ``learned`` (message passing on the grid graph,
:mod:`crsaet.prediction.learned`); ``flee_speed`` (escape-field advection,
:mod:`crsaet.prediction.escape`) and ``peak_hold`` wrap any of them.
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

from crsaet import parallel
from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracker, Tracks
from crsaet.config import PredictionConfig, PredictorKind, Scenario
from crsaet.prediction.base import PREDICTORS, Predictor, PredictorFactory
from crsaet.prediction.directional import DirectionalPredictor
from crsaet.prediction.escape import EscapeAdvection
from crsaet.prediction.gaussian import GaussianPredictor
from crsaet.prediction.isotropic import IsotropicPredictor
from crsaet.prediction.none import NonePredictor

__all__ = [
    "PREDICTORS",
    "DirectionalPredictor",
    "EscapeAdvection",
    "GaussianPredictor",
    "IsotropicPredictor",
    "NonePredictor",
    "PeakHold",
    "Predictor",
    "PredictorFactory",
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
        if rows.size == out.shape[0] and out.flags.writeable:
            parallel.each_map(np.maximum, out, prob)  # the same values, no gather/scatter
        else:
            out[rows] = np.maximum(out[rows], prob[rows])
        return out


PREDICTORS.register(PredictorKind.NONE, lambda config, scenario: NonePredictor())
PREDICTORS.register(PredictorKind.GAUSSIAN, lambda config, scenario: GaussianPredictor(scenario))
PREDICTORS.register(PredictorKind.ISOTROPIC, IsotropicPredictor)
PREDICTORS.register(PredictorKind.DIRECTIONAL, DirectionalPredictor)


def _learned(config: PredictionConfig, scenario: Scenario) -> Predictor:
    from crsaet.prediction.learned import LearnedPredictor

    return LearnedPredictor(config, scenario)


PREDICTORS.register(PredictorKind.LEARNED, _learned)


def make_predictor(config: PredictionConfig, scenario: Scenario) -> Predictor:
    """The predictor registered under ``config.kind``, built for ``scenario``."""
    inner = PREDICTORS.get(config.kind)(config, scenario)
    if config.flee_speed is not None:
        inner = EscapeAdvection(inner, scenario, config.flee_speed)
    return PeakHold(inner) if config.peak_hold else inner
