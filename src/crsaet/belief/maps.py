"""Each UAV's beliefs: existence-probability and uncertainty maps (SPEC §4, Eq. 7-9).

``prob[i]`` is UAV i's existence probability p^i in [0, 1]^M and ``unc[i]`` its uncertainty
chi^i. The Bayes update (Eq. 7) is done in log-odds and clamped to [1e-6, 1 - 1e-6]:

- b = 1: ``p <- p_d p / (p_d p + p_f (1 - p))``
- b = 0: ``p <- (1 - p_d) p / ((1 - p_d) p + (1 - p_f)(1 - p))``

Uncertainty (Eq. 8-9): chi(0) = 1; each step chi <- eta chi in cells observed this step and
chi <- (1 - eta) chi elsewhere.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crsaet.world.sensor import Observation

P_MIN = 1e-6
P_MAX = 1.0 - 1e-6


def logit(p: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(np.log(p) - np.log1p(-p))


def sigmoid(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(0.5 * (1.0 + np.tanh(0.5 * x)))


def bayes_update(
    prob: NDArray[np.float64],
    readings: NDArray[np.bool_],
    detection_prob: float,
    false_alarm_prob: float,
) -> NDArray[np.float64]:
    """Eq. 7 for one reading per cell, in log-odds, clamped to [1e-6, 1 - 1e-6].

    Example:
        >>> p = bayes_update(np.array([0.5, 0.5]), np.array([True, False]), 0.8, 0.2)
        >>> np.round(p, 6).tolist()
        [0.8, 0.2]
    """
    lo = logit(np.clip(prob, P_MIN, P_MAX)) + np.where(
        readings,
        log_likelihood_ratio(detection_prob, false_alarm_prob, True),
        log_likelihood_ratio(detection_prob, false_alarm_prob, False),
    )
    return np.clip(sigmoid(lo), P_MIN, P_MAX)


def log_likelihood_ratio(detection_prob: float, false_alarm_prob: float, reading: bool) -> float:
    """log P(b | target) / P(b | no target) of one reading."""
    if reading:
        return float(np.log(detection_prob) - np.log(false_alarm_prob))
    return float(np.log1p(-detection_prob) - np.log1p(-false_alarm_prob))


@dataclass
class BeliefMaps:
    """The fleet's maps, one row per UAV (rows of failed UAVs are frozen and unused)."""

    prob: NDArray[np.float64]
    """``(n_uav, M)`` existence probability."""
    unc: NDArray[np.float64]
    """``(n_uav, M)`` uncertainty."""

    @classmethod
    def uniform(cls, n_uavs: int, n_cells: int, background: float) -> BeliefMaps:
        return cls(
            prob=np.full((n_uavs, n_cells), float(background)),
            unc=np.ones((n_uavs, n_cells)),
        )

    def fuse(
        self,
        received: Sequence[Sequence[Observation]],
        active: NDArray[np.bool_],
        detection_prob: float,
        false_alarm_prob: float,
        eta: float,
    ) -> None:
        """Apply each UAV's received observations, each exactly once, and decay chi.

        Args:
            received: per UAV, the observations it applies this step (its own and those
                delivered by the communication model).
            active: ``(n_uav,)`` only active UAVs update.
            detection_prob, false_alarm_prob: p_d, p_f.
            eta: uncertainty decay factor.
        """
        l1 = log_likelihood_ratio(detection_prob, false_alarm_prob, True)
        l0 = log_likelihood_ratio(detection_prob, false_alarm_prob, False)
        keep = 1.0 - eta
        if not (self.prob.flags.c_contiguous and self.unc.flags.c_contiguous):
            self.prob = np.ascontiguousarray(self.prob)  # flat views below write through
            self.unc = np.ascontiguousarray(self.unc)
        n_cells = self.prob.shape[1]
        rows = np.flatnonzero(active)
        keys, llrs = [], []
        for i in rows.tolist():
            for o in received[i]:
                keys.append(o.cells + i * n_cells)
                llrs.append(np.where(o.readings, l1, l0))
        # Touch only the observed (UAV, cell) pairs, all UAVs at once: their sorted set, and
        # the log-likelihood ratios summed per pair in the order received (exactly as a
        # full-map bincount per UAV would sum them).
        if keys:
            idx, inverse = np.unique(np.concatenate(keys), return_inverse=True)
            delta = np.bincount(inverse, weights=np.concatenate(llrs), minlength=idx.size)
            prob = self.prob.reshape(-1)
            p = np.minimum(np.maximum(prob[idx], P_MIN), P_MAX)  # np.clip, cheaper
            prob[idx] = np.minimum(np.maximum(sigmoid(logit(p) + delta), P_MIN), P_MAX)
            unc = self.unc.reshape(-1)
            seen = unc[idx] * eta
        if rows.size == self.unc.shape[0]:
            self.unc *= keep
        else:
            for i in rows.tolist():
                self.unc[i] *= keep
        if keys:
            unc[idx] = seen
