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


def distinct_received(
    received: Sequence[Sequence[Observation]], rows: NDArray[np.intp]
) -> tuple[list[Observation], list[int], list[int]]:
    """The distinct observations the UAVs ``rows`` received (in order of first receipt), and
    per (UAV, observation) pair in the order received: the UAV and the observation's index."""
    index: dict[int, int] = {}
    distinct: list[Observation] = []
    pair_row: list[int] = []
    pair_obs: list[int] = []
    for i in rows.tolist():
        for o in received[i]:
            j = index.setdefault(id(o), len(distinct))
            if j == len(distinct):
                distinct.append(o)
            pair_row.append(i)
            pair_obs.append(j)
    return distinct, pair_row, pair_obs


def received_pairs(
    received: Sequence[Sequence[Observation]],
    rows: NDArray[np.intp],
    n_cells: int,
    l1: float,
    l0: float,
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The (UAV, cell) keys ``i * M + cell`` of every reading the UAVs ``rows`` apply, in
    the order received, and the log-likelihood ratio of each (``l1`` for b = 1, ``l0``).

    Each distinct observation is converted once (one shared by several receivers is
    gathered for each of them), in as many array calls for the fleet as for one UAV.
    """
    distinct, pair_row, pair_obs = distinct_received(received, rows)
    if not distinct:
        return np.empty(0, dtype=np.int64), np.empty(0)
    sizes = np.array([o.cells.size for o in distinct], dtype=np.int64)
    cells = np.concatenate([o.cells for o in distinct])
    llr = np.where(np.concatenate([o.readings for o in distinct]), l1, l0)
    first = np.cumsum(sizes) - sizes  # where each distinct observation starts in ``cells``
    obs = np.asarray(pair_obs, dtype=np.int64)
    lens = sizes[obs]
    total = int(lens.sum())
    at = np.cumsum(lens) - lens  # where each pair starts in the output
    take = np.repeat(first[obs] - at, lens) + np.arange(total)
    offset = np.repeat(np.asarray(pair_row, dtype=np.int64) * n_cells, lens)
    return cells[take] + offset, llr[take]


@dataclass
class BeliefMaps:
    """The fleet's maps, one row per UAV (rows of failed UAVs are frozen and unused)."""

    prob: NDArray[np.float64]
    """``(n_uav, M)`` existence probability."""
    unc: NDArray[np.float64]
    """``(n_uav, M)`` uncertainty."""

    @classmethod
    def uniform(
        cls, n_uavs: int, n_cells: int, background: float, reuse: BeliefMaps | None = None
    ) -> BeliefMaps:
        """Maps at ``background`` probability and full uncertainty; in the memory of
        ``reuse`` when its maps have this shape (refilled in place: the same values)."""
        shape = (n_uavs, n_cells)
        if (
            reuse is not None
            and reuse.prob.shape == reuse.unc.shape == shape
            and reuse.prob.dtype == reuse.unc.dtype == np.float64
            and reuse.prob.flags.writeable
            and reuse.unc.flags.writeable
            and not np.shares_memory(reuse.prob, reuse.unc)
        ):
            reuse.prob.fill(float(background))
            reuse.unc.fill(1.0)
            return cls(prob=reuse.prob, unc=reuse.unc)
        return cls(prob=np.full(shape, float(background)), unc=np.ones(shape))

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
        rows = np.flatnonzero(active)
        keys, llrs = received_pairs(received, rows, self.prob.shape[1], l1, l0)
        # Touch only the observed (UAV, cell) pairs, all UAVs at once: their sorted set, and
        # the log-likelihood ratios summed per pair in the order received (exactly as a
        # full-map bincount per UAV would sum them).
        if keys.size:
            idx, inverse = np.unique(keys, return_inverse=True)
            delta = np.asarray(np.bincount(inverse, weights=llrs, minlength=idx.size), np.float64)
        else:
            idx, delta = np.empty(0, dtype=np.int64), np.empty(0)
        self.apply_sums(idx, delta, rows, eta)

    def apply_sums(
        self,
        idx: NDArray[np.int64],
        delta: NDArray[np.float64],
        rows: NDArray[np.intp],
        eta: float,
    ) -> None:
        """The Bayes update of the sorted flat (UAV, cell) keys ``idx`` by their summed
        log-likelihood ratios ``delta``, and the decay of chi of the UAVs ``rows`` (the end
        of :meth:`fuse`, shared with its compiled form ``crsaet.sim.kernels.fuse``)."""
        keep = 1.0 - eta
        if not (self.prob.flags.c_contiguous and self.unc.flags.c_contiguous):
            self.prob = np.ascontiguousarray(self.prob)  # flat views below write through
            self.unc = np.ascontiguousarray(self.unc)
        if idx.size:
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
        if idx.size:
            unc[idx] = seen
