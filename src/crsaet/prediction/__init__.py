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

from crsaet.config import PredictionConfig, PredictorKind, Scenario
from crsaet.prediction.base import Predictor
from crsaet.prediction.directional import DirectionalPredictor
from crsaet.prediction.gaussian import GaussianPredictor
from crsaet.prediction.isotropic import IsotropicPredictor
from crsaet.prediction.none import NonePredictor
from crsaet.prediction.tracks import Tracker, Tracks

__all__ = [
    "DirectionalPredictor",
    "GaussianPredictor",
    "IsotropicPredictor",
    "NonePredictor",
    "Predictor",
    "Tracker",
    "Tracks",
    "make_predictor",
]


def make_predictor(config: PredictionConfig, scenario: Scenario) -> Predictor:
    """The predictor named by ``config.kind``, built for ``scenario``."""
    kind = PredictorKind(config.kind)
    if kind is PredictorKind.NONE:
        return NonePredictor()
    if kind is PredictorKind.GAUSSIAN:
        return GaussianPredictor(scenario)
    if kind is PredictorKind.ISOTROPIC:
        return IsotropicPredictor(config, scenario)
    return DirectionalPredictor(config, scenario)
