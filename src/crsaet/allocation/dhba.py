"""DHBA baseline (ref. [42], SPEC §6): one-hop distributed Hungarian assignment.

Every active UAV i gathers the utility rows of itself and its one-hop neighbours (each row
computed by its owner on its own track estimates; one message over one hop), solves a
maximum-utility assignment with :func:`scipy.optimize.linear_sum_assignment`, and keeps
its own row. Overlapping neighbourhoods solve different problems, so the fleet-wide
result can exceed a target's capacity: that is the baseline's known weakness (it forms
local sub-teams, paper §4.3).

Capacity n_max by column replication: target j appears n_max times. **Decision:** the
load term of Eq. 31 is kept as the value of the slot, ``rho (1 - k / n_max)`` for the k-th
copy (k = 0 .. n_max - 1), which is exactly Eq. 31 with ``n_j`` = UAVs already on j; the
Hungarian method then spreads UAVs over targets before doubling up
(``dhba.load_term = False`` drops the term). No utility propagation: DHBA is the
paper's comparison without it.

Example:
    >>> import numpy as np
    >>> u = np.array([[0.9, 0.5], [0.8, 0.1]])
    >>> hungarian(u, np.ones((2, 2), bool), n_max=1, slot_values=np.zeros(1)).tolist()
    [1, 0]
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from crsaet.allocation.imraa import check_inputs, goals_of
from crsaet.allocation.utility import UtilityModel
from crsaet.belief.assignment import Assignment
from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.config import AllocationConfig, Scenario

_FORBIDDEN = -1.0e6
"""Utility of an ineligible (UAV, slot) pair; such a match is dropped after solving."""


def slot_values(config: AllocationConfig) -> NDArray[np.float64]:
    """Value of the k-th copy of a target, ``rho (1 - k / n_max)`` (zeros without load)."""
    k = np.arange(config.n_max, dtype=np.float64)
    if not config.dhba.load_term:
        return np.zeros(config.n_max)
    return config.rho * (1.0 - k / config.n_max)


def hungarian(
    base: NDArray[np.float64],
    eligible: NDArray[np.bool_],
    n_max: int,
    slot_values: NDArray[np.float64],
) -> NDArray[np.int64]:
    """Maximum-utility assignment of rows to targets with capacity ``n_max``.

    Args:
        base: ``(g, t)`` utility without the load term (any value where not eligible).
        eligible: ``(g, t)`` allowed pairs.
        n_max: copies of each target.
        slot_values: ``(n_max,)`` utility added to the k-th copy of every target.

    Returns:
        ``(g,)`` target per row, -1 when the row is unassigned.
    """
    g, t = base.shape
    out = np.full(g, -1, dtype=np.int64)
    rows = np.flatnonzero(eligible.any(axis=1))
    if rows.size == 0 or t == 0:
        return out
    value = base[rows][:, :, None] + slot_values[None, None, :]
    value = np.where(eligible[rows][:, :, None], value, _FORBIDDEN).reshape(rows.size, -1)
    r, col = linear_sum_assignment(value, maximize=True)
    tgt = col // n_max
    ok = eligible[rows[r], tgt]
    out[rows[r[ok]]] = tgt[ok]
    return out


class Dhba:
    """Distributed Hungarian-based allocation over one-hop neighbourhoods.

    Args:
        config: the allocation parameters (alpha, beta, rho, n_max, d_max, bearing limit).
        scenario: the mission (the fleet's dpsi_max and the target count).
    """

    name = "dhba"

    def __init__(self, config: AllocationConfig, scenario: Scenario) -> None:
        self.config = config
        self.max_turn = scenario.uav.max_turn
        self.n_targets = scenario.n_targets

    def allocate(self, knowledge: Knowledge, tracks: Tracks) -> Assignment:
        """Each active UAV solves its neighbourhood's assignment and keeps its own row."""
        check_inputs(knowledge, tracks, self.n_targets)
        c = self.config
        model = UtilityModel.build(c, knowledge, tracks, self.max_turn)
        slots = slot_values(c)
        adj = knowledge.neighbours & knowledge.active[:, None] & knowledge.active[None, :]
        target = np.full(knowledge.n_uavs, -1, dtype=np.int64)
        for i in np.flatnonzero(knowledge.active):
            group = np.flatnonzero(adj[i] | (np.arange(knowledge.n_uavs) == i))
            local = hungarian(model.base[group], model.eligible[group], c.n_max, slots)
            target[i] = local[np.searchsorted(group, i)]
        zero = np.zeros(tracks.n_targets, dtype=np.int64)
        used = model.raw(zero) if c.dhba.load_term else model.base.copy()
        return Assignment(
            target=target,
            goal=goals_of(tracks, target),
            utility=used,
            propagated=used.copy(),  # no propagation: the utility used is the raw one
            rounds=0,
        )
