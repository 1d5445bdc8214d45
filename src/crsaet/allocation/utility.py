"""Allocation utility (Eq. 31) and graph-based utility propagation (Eq. 32-35), SPEC §6.

Pure functions over arrays with a leading UAV axis ``(n_uav, n_targets)``. Each UAV's
utility for target j uses *its own* track estimate ``mu_ij = tracks.position[i, j]``; the
same target may sit in a different place for each UAV.

Utility (Eq. 31), with ``x_ij = d_ij / d_max`` (clipped to [0, 1] by default):
``u_ij = alpha (1 - x_ij) + beta x_ij^2 + rho (1 - n_j / n_max)``.

Propagation (Eq. 35, SPEC sign Decision):
``U~ = U - mu P_uav U + nu U P_target``, ``P_uav = D^-1 A_uav`` (zero rows for isolated
UAVs), ``P_target = I`` or a row-normalised target-proximity graph.

Entries that are not *eligible* (inactive UAV, invalid track, and, with the bearing limit,
a target outside ``|dpsi_ij| <= limit``) are NaN in the utility matrices and count as zero
inside the propagation: a neighbour that cannot take a target exerts no pressure on it.

Example:
    >>> import numpy as np
    >>> u = np.array([[0.6, 0.5], [0.7, 0.4]])
    >>> p = uav_propagation_matrix(np.array([[False, True], [True, False]]),
    ...                            np.array([True, True]))
    >>> propagate(u, p, None, mu=0.2, nu=0.0).round(2).tolist()
    [[0.46, 0.42], [0.58, 0.3]]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.config import AllocationConfig
from crsaet.geometry.angles import wrap

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def eligibility(
    knowledge: Knowledge, tracks: Tracks, bearing_limit: float | None = None
) -> BoolArray:
    """Which (UAV, target) pairs may be allocated, ``(n_uav, n_targets)`` bool.

    A pair is eligible when the UAV is active, its track of the target is valid and finite,
    and, if ``bearing_limit`` [rad] is given, the bearing to the UAV's own estimate lies
    within ``bearing_limit`` of the UAV's heading (Algorithm 1 line 7; a UAV sitting on
    its estimate is always within the limit).
    """
    pos = tracks.position
    ok = knowledge.active[:, None] & tracks.valid & np.isfinite(pos).all(axis=-1)
    if bearing_limit is not None:
        delta = pos - knowledge.poses[:, None, :2]
        with np.errstate(invalid="ignore"):
            bearing = np.arctan2(delta[..., 1], delta[..., 0])
            off = np.abs(wrap(bearing - knowledge.poses[:, 2:3]))
            at_goal = np.hypot(delta[..., 0], delta[..., 1]) == 0.0
        ok &= (off <= bearing_limit) | at_goal
    return np.asarray(ok, dtype=bool)


def distance_ratio(
    uav_xy: FloatArray, estimates: FloatArray, d_max: float, clip: bool = True
) -> FloatArray:
    """``x_ij = |p_i - mu_ij| / d_max`` for positions ``(n, 2)`` and estimates ``(n, t, 2)``.

    With ``clip`` the ratio is limited to [0, 1] (beyond d_max, Eq. 31's quadratic term
    would make the farthest target the most attractive). NaN estimates give NaN.
    """
    d = np.linalg.norm(estimates - uav_xy[:, None, :], axis=-1) / d_max
    return np.minimum(d, 1.0) if clip else d


def distance_utility(ratio: FloatArray, alpha: float, beta: float) -> FloatArray:
    """The distance part of Eq. 31: ``alpha (1 - x) + beta x^2``."""
    return alpha * (1.0 - ratio) + beta * ratio * ratio


def load_utility(n_assigned: NDArray[np.int64], rho: float, n_max: int) -> FloatArray:
    """The load-balancing part of Eq. 31 per target: ``rho (1 - n_j / n_max)``, ``(t,)``."""
    return rho * (1.0 - np.asarray(n_assigned, dtype=np.float64) / n_max)


def utility_matrix(
    base: FloatArray,
    n_assigned: NDArray[np.int64],
    eligible: BoolArray,
    rho: float,
    n_max: int,
) -> FloatArray:
    """U with ``[U]_ij = base_ij + rho (1 - n_j / n_max)``, NaN where not eligible."""
    u = base + load_utility(n_assigned, rho, n_max)[None, :]
    return np.where(eligible, u, np.nan)


def uav_propagation_matrix(neighbours: BoolArray, active: BoolArray) -> FloatArray:
    """``P_uav = D^-1 A_uav`` (Eq. 32-34) over active UAVs; isolated UAVs get zero rows.

    ``A_uav`` is the communication graph restricted to active UAVs, without self loops.
    """
    a = np.asarray(neighbours, dtype=bool) & active[:, None] & active[None, :]
    np.fill_diagonal(a, False)
    a_f = a.astype(np.float64)
    deg = a_f.sum(axis=1, keepdims=True)
    return np.divide(a_f, deg, out=np.zeros_like(a_f), where=deg > 0)


def target_propagation_matrix(
    estimates: FloatArray, eligible: BoolArray, radius: float
) -> FloatArray:
    """Per-UAV target-proximity graphs ``(n_uav, t, t)``, row-normalised (SPEC §6 option).

    For UAV i, targets j and l are linked when both are eligible for i and its own
    estimates lie within ``radius`` [m] of each other. Every eligible target is linked to
    itself, so an isolated target keeps ``P_target = I`` and ``radius -> 0`` recovers the
    identity. Rows of ineligible targets are zero.
    """
    pos = np.where(eligible[..., None], estimates, np.nan)
    diff = pos[:, :, None, :] - pos[:, None, :, :]
    with np.errstate(invalid="ignore"):
        a = np.linalg.norm(diff, axis=-1) <= radius
    a_f = a.astype(np.float64)
    deg = a_f.sum(axis=2, keepdims=True)
    return np.divide(a_f, deg, out=np.zeros_like(a_f), where=deg > 0)


def propagate(
    utility: FloatArray,
    p_uav: FloatArray,
    p_target: FloatArray | None,
    mu: float,
    nu: float,
) -> FloatArray:
    """``U~ = U - mu P_uav U + nu U P_target`` (Eq. 35 with the SPEC's minus sign).

    Args:
        utility: U ``(n_uav, t)``; NaN entries (not eligible) count as zero and stay NaN.
        p_uav: ``(n_uav, n_uav)`` row-normalised UAV graph.
        p_target: None for ``P_target = I``, a shared ``(t, t)`` matrix, or per-UAV graphs
            ``(n_uav, t, t)`` (each UAV propagates over its own estimates).
        mu: UAV-to-UAV weight (a neighbour's interest in j lowers mine).
        nu: target-to-target weight.

    Returns:
        U~ ``(n_uav, t)``, NaN where ``utility`` is NaN.
    """
    missing = np.isnan(utility)
    u = np.where(missing, 0.0, utility)
    if p_target is None:
        target_term = u
    elif p_target.ndim == 2:
        target_term = u @ p_target
    else:
        target_term = np.einsum("il,ilj->ij", u, p_target)
    out = u - mu * (p_uav @ u) + nu * target_term
    return np.where(missing, np.nan, out)


@dataclass(frozen=True)
class UtilityModel:
    """Eq. 31-35 for one step: the parts of the utility that do not change in an auction.

    Build it with :meth:`build`; :meth:`raw` and :meth:`propagated` then evaluate U and U~
    for a given load ``n_j`` (which changes from round to round).

    Attributes:
        eligible: ``(n_uav, t)`` allocatable pairs.
        base: ``(n_uav, t)`` distance part ``alpha (1 - x) + beta x^2`` (NaN if ineligible).
        p_uav: ``(n_uav, n_uav)`` UAV propagation matrix.
        p_target: None (identity) or ``(n_uav, t, t)`` target graphs.
    """

    config: AllocationConfig
    eligible: BoolArray
    base: FloatArray
    p_uav: FloatArray
    p_target: FloatArray | None

    @classmethod
    def build(
        cls,
        config: AllocationConfig,
        knowledge: Knowledge,
        tracks: Tracks,
        max_turn: float,
    ) -> UtilityModel:
        """Evaluate the step-constant parts; ``max_turn`` [rad] is the fleet's dpsi_max."""
        bearing = config.bearing
        limit = None
        if bearing.limit:
            limit = bearing.angle if bearing.angle is not None else max_turn
        eligible = eligibility(knowledge, tracks, limit)
        ratio = distance_ratio(
            knowledge.poses[:, :2], tracks.position, config.d_max, config.clip_distance
        )
        base = np.where(eligible, distance_utility(ratio, config.alpha, config.beta), np.nan)
        p_uav = uav_propagation_matrix(knowledge.neighbours, knowledge.active)
        p_target = (
            target_propagation_matrix(tracks.position, eligible, config.target_proximity.radius)
            if config.target_proximity.enabled
            else None
        )
        return cls(config, eligible, base, p_uav, p_target)

    def raw(self, n_assigned: NDArray[np.int64]) -> FloatArray:
        """U for the load ``n_assigned`` ``(t,)``."""
        c = self.config
        return utility_matrix(self.base, n_assigned, self.eligible, c.rho, c.n_max)

    def propagated(self, n_assigned: NDArray[np.int64]) -> FloatArray:
        """U~ for the load ``n_assigned`` ``(t,)``."""
        c = self.config
        return propagate(self.raw(n_assigned), self.p_uav, self.p_target, c.mu, c.nu)
