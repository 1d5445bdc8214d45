"""IMRAA: the improved multi-round auction (Eq. 36-37, Algorithm 1), SPEC §6.

One auction per step, run globally over all active UAVs on their own track estimates.
Each round:

1. U is evaluated with the current load ``n_j`` (Eq. 31) and propagated to U~ (Eq. 35).
2. Every unassigned active UAV bids ``b_ij = u~_ij - price`` on its best eligible target
   with spare capacity (Eq. 37).
3. Each target accepts its highest bidders up to its spare capacity (ties: lower UAV
   index first).

The auction stops when every active UAV is assigned, every target is full, no unassigned
UAV can bid, or after ``auction.max_rounds`` rounds. Unassigned UAVs get -1 (they explore).

Decisions (see docs/allocation.md):
- Negative bids are kept (``auction.min_bid = None``): the price is the same for every pair, so it
  shifts bids without changing any choice; with the paper's price 0.8 and utilities <= 1,
  nearly every bid is negative, and the paper still assigns.
- ``auction.fill_first``: capacity rises level by level, 1, 2, ..., n_max ("if a target is searched
  in a given round, the target drops out of the running ... until all targets have been
  assigned", §3.3.2), so every reachable target gets a UAV before any gets a second.

Example:
    >>> import numpy as np
    >>> from crsaet.config import AllocationConfig, Scenario
    >>> from crsaet.belief.tracks import Tracks
    >>> from crsaet.belief.knowledge import Knowledge
    >>> sc = Scenario.model_validate({"uavs": [{"position": [0, 0]}, {"position": [0, 0]}],
    ...                               "targets": [{"position": [0, 0]}]})
    >>> poses = np.array([[0.0, 0.0, 0.0], [3000.0, 0.0, 0.0]])
    >>> know = Knowledge(0, poses, np.ones(2, bool), ~np.eye(2, dtype=bool),
    ...                  found=np.zeros(1, bool))
    >>> tr = Tracks(np.array([[[500.0, 0.0]], [[1000.0, 0.0]]]), np.zeros((2, 1)),
    ...             np.zeros((2, 1)), np.ones((2, 1), bool))
    >>> Imraa(AllocationConfig(n_max=1), sc).allocate(know, tr).target.tolist()
    [0, -1]
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crsaet.allocation.utility import UtilityModel
from crsaet.belief.assignment import Assignment
from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.config import AllocationConfig, Scenario
from crsaet.errors import InvariantError


def check_inputs(knowledge: Knowledge, tracks: Tracks, n_targets: int | None = None) -> None:
    """Fail early when the knowledge and the tracks disagree on shapes."""
    n = knowledge.n_uavs
    if tracks.valid.shape[0] != n or tracks.position.shape[:2] != tracks.valid.shape:
        raise InvariantError(
            f"tracks have shape {tracks.position.shape} / valid {tracks.valid.shape}, "
            f"expected ({n}, n_targets, 2) / ({n}, n_targets) for {n} UAVs"
        )
    if n_targets is not None and tracks.n_targets != n_targets:
        raise InvariantError(
            f"tracks cover {tracks.n_targets} targets, the scenario has {n_targets}"
        )
    if knowledge.neighbours.shape != (n, n) or knowledge.active.shape != (n,):
        raise InvariantError(
            f"knowledge has neighbours {knowledge.neighbours.shape} and "
            f"active {knowledge.active.shape} for {n} UAVs"
        )


def goals_of(tracks: Tracks, target: NDArray[np.int64]) -> NDArray[np.float64]:
    """Each UAV's own estimate of its assigned target ``(n_uav, 2)``, NaN for -1."""
    n = target.shape[0]
    goal = np.full((n, 2), np.nan)
    has = target >= 0
    goal[has] = tracks.position[np.flatnonzero(has), target[has]]
    return goal


def auction(
    model: UtilityModel,
    price: float,
    max_rounds: int,
    min_bid: float | None,
    fill_first: bool,
    load0: NDArray[np.int64] | None = None,
) -> tuple[NDArray[np.int64], int]:
    """Run Algorithm 1 on a prepared :class:`UtilityModel`.

    ``load0`` (default zeros) is the load each target already carries from UAVs outside
    the auction (the ``heard`` scope: claims of UAVs last heard a few steps ago).

    Returns:
        ``(target, rounds)``: the assigned target per UAV (-1 for none) and the number of
        bidding rounds used. (A private helper of :class:`Imraa`, which wraps the result
        in an :class:`Assignment`.)
    """
    eligible = model.eligible
    n_uav, n_t = eligible.shape
    n_max = model.config.n_max
    target = np.full(n_uav, -1, dtype=np.int64)
    load = np.zeros(n_t, dtype=np.int64) if load0 is None else load0.astype(np.int64)
    level = 1 if fill_first else n_max
    rounds = 0
    while rounds < max_rounds:
        free = target < 0
        if not free.any() or (load >= n_max).all():
            break
        bids = model.propagated(load) - price
        open_ = eligible & free[:, None] & (load < level)[None, :]
        if min_bid is not None:
            open_ &= bids >= min_bid
        bidders = np.flatnonzero(open_.any(axis=1))
        if bidders.size == 0:
            if level >= n_max:
                break
            level += 1  # every reachable target holds `level` UAVs: open the next slot
            continue
        rounds += 1
        masked = np.where(open_[bidders], bids[bidders], -np.inf)
        choice = np.argmax(masked, axis=1)
        value = masked[np.arange(bidders.size), choice]
        # each target accepts its best bidders up to its spare capacity
        order = np.lexsort((bidders, -value, choice))
        c_sorted = choice[order]
        first = np.searchsorted(c_sorted, c_sorted, side="left")
        rank = np.arange(order.size) - first
        accept = rank < (level - load[c_sorted])
        winners = bidders[order][accept]
        won = c_sorted[accept]
        target[winners] = won
        load += np.bincount(won, minlength=n_t)
    return target, rounds


class Imraa:
    """The improved multi-round auction with graph-based utility propagation (SPEC §6).

    Args:
        config: the allocation parameters (alpha, beta, rho, n_max, d_max, mu, nu, the
            ``auction`` group and the options documented in docs/allocation.md).
        scenario: the mission; gives the fleet's dpsi_max for the bearing limit and the
            number of targets (checked against the tracks).
    """

    name = "imraa"

    def __init__(self, config: AllocationConfig, scenario: Scenario) -> None:
        self.config = config
        self.max_turn = scenario.uav.max_turn
        self.n_targets = scenario.n_targets
        n = scenario.n_uavs
        self._claim = np.full(n, -1, dtype=np.int64)
        self._heard_claim = np.full((n, n), -1, dtype=np.int64)
        self._heard_at = np.full((n, n), -(10**9), dtype=np.int64)

    def allocate(self, knowledge: Knowledge, tracks: Tracks) -> Assignment:
        """Assign each active UAV at most one target from its own track estimates."""
        check_inputs(knowledge, tracks, self.n_targets)
        c = self.config
        model = UtilityModel.build(c, knowledge, tracks, self.max_turn)
        a = c.auction
        if a.scope == "heard":
            target, rounds = self._heard_auction(knowledge, tracks)
        else:
            target, rounds = auction(model, a.price, a.max_rounds, a.min_bid, a.fill_first)
        zero = np.zeros(tracks.n_targets, dtype=np.int64)
        return Assignment(
            target=target,
            goal=goals_of(tracks, target),
            utility=model.raw(zero),
            propagated=model.propagated(zero),
            rounds=rounds,
        )

    def _heard_auction(self, knowledge: Knowledge, tracks: Tracks) -> tuple[NDArray[np.int64], int]:
        """``auction.scope = "heard"``: each UAV's own result of the auction it can run.

        UAV i auctions with the active UAVs it hears now (itself and its neighbours, each
        bidding on its own estimates, propagation over the graph among them); targets that
        other UAVs claimed when i last heard them, at most ``auction.memory`` steps ago,
        start with that load. Claims travel with the messages: heard one step later.
        """
        a = self.config.auction
        active = np.asarray(knowledge.active, dtype=bool)
        nb = np.asarray(knowledge.neighbours, dtype=bool) & active[None, :]
        np.fill_diagonal(nb, False)
        step = int(knowledge.step)
        self._heard_claim = np.where(nb, self._claim[None, :], self._heard_claim)
        self._heard_at = np.where(nb, step, self._heard_at)
        target = np.full(knowledge.n_uavs, -1, dtype=np.int64)
        rounds = 0
        for i in np.flatnonzero(active):
            hears = nb[i].copy()
            hears[i] = True
            members = np.flatnonzero(hears)  # ascending: ties go to the lower index, as globally
            sub = Knowledge(
                knowledge.step,
                knowledge.poses[members],
                knowledge.active[members],
                knowledge.neighbours[np.ix_(members, members)],
                found=knowledge.found,
            )
            sub_tracks = Tracks(
                tracks.position[members],
                tracks.heading[members],
                tracks.speed[members],
                tracks.valid[members],
            )
            fresh = (step - self._heard_at[i] <= a.memory) & (self._heard_claim[i] >= 0)
            fresh[members] = False
            load0 = np.bincount(self._heard_claim[i, fresh], minlength=tracks.n_targets)
            model = UtilityModel.build(self.config, sub, sub_tracks, self.max_turn)
            got, r = auction(model, a.price, a.max_rounds, a.min_bid, a.fill_first, load0)
            target[i] = got[np.searchsorted(members, i)]
            rounds = max(rounds, r)
        self._claim = target.copy()
        return target, rounds
