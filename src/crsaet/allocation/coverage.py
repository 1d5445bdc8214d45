"""Coverage tasks: search regions for the UAVs the target auction left without a target.

An option of the allocation stage beyond the paper (``allocation.coverage.tasks``,
docs/allocation.md). After the auction, every active UAV without a target bids on square
search regions of side ``region``, valued on its own maps:

``s_ir = v_ir exp(-d_ir / distance)``, times ``1 + hysteresis`` for the
region the UAV held at the previous step,

where ``v_ir`` is the mean over the region's cells of UAV i's predicted probability map
(``map = "probability"``: unsearched ground and reported targets weigh most) or
of its uncertainty map (``"uncertainty"``: ground not seen for a long time), and ``d_ir``
the distance from the UAV to the region's centre. With ``fixes`` a region
holding a *fix* on the UAV's predicted map (a cell with one detection's evidence over the
background, as for the tracker) comes before every other, the nearest first, and its goal
is that most probable cell: a detection that no track explains (no intel, a late target)
gets its confirming look. Regions are deconflicted like target
tasks: each region takes one UAV, the highest bidder (ties: lower UAV index), round after
round; regions whose centre lies in a no-fly zone's cost radius, or that hold the goal of a
UAV assigned to a target, are not offered. The winner's goal is its region's centre; its
``target`` stays -1 (it explores, towards a goal).

Deconfliction (``deconflict``):

- ``"global"``: one auction over every idle UAV (every bid arrives, as in IMRAA);
- ``"heard"``: each idle UAV runs the auction over the idle UAVs it hears now (itself and
  its communication neighbours) and keeps its own result; regions that other UAVs claimed
  when it last heard them, at most ``memory`` steps ago, are not offered (stale
  claims age out). Nothing assumes that a bid beyond radio range arrives.

Example:
    >>> import numpy as np
    >>> from crsaet.config import CoverageConfig, Scenario
    >>> from crsaet.belief.knowledge import Knowledge
    >>> from crsaet.belief.assignment import Assignment
    >>> sc = Scenario.model_validate({"area": {"size": [3200, 1600], "cells": [40, 20]},
    ...     "uavs": [{"position": [100, 100]}, {"position": [2000, 100]}],
    ...     "targets": [{"position": [3000, 1500]}]})
    >>> cov = CoverageTasks(CoverageConfig(tasks=True), sc)
    >>> know = Knowledge(0, np.array([[100.0, 100, 0], [2000, 100, 0]]), np.ones(2, bool),
    ...                  np.ones((2, 2), bool) & ~np.eye(2, dtype=bool))
    >>> prob = np.full((2, sc.grid.n_cells), 0.5)
    >>> a = cov.assign(Assignment.unassigned(2, 1), know, prob, prob)
    >>> a.target.tolist(), a.goal.tolist()
    ([-1, -1], [[800.0, 800.0], [2400.0, 800.0]])
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from crsaet.belief.assignment import Assignment
from crsaet.belief.knowledge import Knowledge
from crsaet.config import CoverageConfig, Scenario

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


def region_auction(score: FloatArray, open_: BoolArray) -> IntArray:
    """Capacity-one auction of regions: ``(n, R)`` scores -> region per bidder (-1: none).

    Each round every bidder without a region bids on its best open region; each region
    takes its highest bidder (ties: lower row index), which then leaves the running.
    """
    n = score.shape[0]
    won = np.full(n, -1, dtype=np.int64)
    avail = open_.copy()
    while True:
        free = won < 0
        bids = np.where(avail & free[:, None], score, -np.inf)
        rows = np.flatnonzero(np.isfinite(bids).any(axis=1))
        if rows.size == 0:
            return won
        choice = np.argmax(bids[rows], axis=1)
        value = bids[rows, choice]
        order = np.lexsort((rows, -value, choice))
        first = np.ones(order.size, dtype=bool)
        first[1:] = choice[order][1:] != choice[order][:-1]
        winners = rows[order][first]
        regions = choice[order][first]
        won[winners] = regions
        avail[:, regions] = False


class CoverageTasks:
    """Search regions for idle UAVs (see the module docstring); one object per mission.

    Args:
        config: the ``allocation.coverage`` group (region size, map, scores, deconfliction).
        scenario: the mission (grid, no-fly zones, fleet size).
    """

    def __init__(self, config: CoverageConfig, scenario: Scenario) -> None:
        self.config = config
        grid = scenario.grid
        kx = max(1, round(config.region / grid.dx))
        ky = max(1, round(config.region / grid.dy))
        nbx = -(-grid.nx // kx)
        nby = -(-grid.ny // ky)
        cx, cy = grid.cell_of_index(np.arange(grid.n_cells))
        region = (cy // ky) * nbx + (cx // kx)
        n_r = nbx * nby
        count = np.bincount(region, minlength=n_r).astype(np.float64)
        # (M, R) averaging operator: v = map @ mean_op
        self.mean_op = sparse.csr_matrix(
            (1.0 / count[region], (np.arange(grid.n_cells), region)), shape=(grid.n_cells, n_r)
        )
        centres = grid.centers
        self.centre = np.stack(
            [
                np.bincount(region, centres[:, 0], n_r) / count,
                np.bincount(region, centres[:, 1], n_r) / count,
            ],
            axis=-1,
        )
        self.region_of_cell = region
        order = np.argsort(region, kind="stable")
        self._cells = np.split(order, np.cumsum(np.bincount(region, minlength=n_r))[:-1])
        # a fix: one detection's evidence over the background (as the tracker's)
        b, pd, pf = (
            scenario.prior.background,
            scenario.uav.detection_prob,
            scenario.uav.false_alarm_prob,
        )
        self.fix_threshold = pd * b / (pd * b + pf * (1.0 - b)) - 1e-9
        self.grid = grid
        allowed = np.ones(n_r, dtype=bool)
        for z in scenario.no_fly_zones:
            d = np.hypot(self.centre[:, 0] - z.center[0], self.centre[:, 1] - z.center[1])
            allowed &= d > z.cost_radius
        self.allowed = allowed
        n = scenario.n_uavs
        self._held = np.full(n, -1, dtype=np.int64)
        self._heard_claim = np.full((n, n), -1, dtype=np.int64)
        self._heard_at = np.full((n, n), -(10**9), dtype=np.int64)

    @property
    def n_regions(self) -> int:
        return int(self.centre.shape[0])

    def fixes(self, uavs: IntArray, prior: FloatArray) -> BoolArray:
        """``(len(uavs), R)``: which regions hold a fix on each UAV's predicted map."""
        hit = (prior[uavs] >= self.fix_threshold).astype(np.float64)
        return np.asarray(self.mean_op.T @ hit.T).T > 0.0

    def scores(
        self, knowledge: Knowledge, uavs: IntArray, maps: FloatArray, fixes: BoolArray
    ) -> FloatArray:
        """``(len(uavs), R)`` region scores of the given UAVs on their own maps."""
        c = self.config
        value = np.asarray(self.mean_op.T @ maps[uavs].T).T
        xy = knowledge.poses[uavs, :2]
        d = np.hypot(
            self.centre[None, :, 0] - xy[:, None, 0], self.centre[None, :, 1] - xy[:, None, 1]
        )
        s = value * np.exp(-d / c.distance)
        held = self._held[uavs]
        has = held >= 0
        s[np.flatnonzero(has), held[has]] *= 1.0 + c.hysteresis
        if c.fixes:  # a region with a fix comes first, the nearest first
            s = np.where(fixes, 2.0 + c.hysteresis + np.exp(-d / c.distance), s)
        return s

    def assign(
        self,
        assignment: Assignment,
        knowledge: Knowledge,
        prior: FloatArray,
        unc: FloatArray,
    ) -> Assignment:
        """The assignment with a region centre as the goal of every idle active UAV."""
        c = self.config
        target = np.asarray(assignment.target)
        active = np.asarray(knowledge.active, dtype=bool)
        idle = np.flatnonzero(active & (target < 0))
        step = int(knowledge.step)
        nb = np.asarray(knowledge.neighbours, dtype=bool) & active[None, :]
        np.fill_diagonal(nb, False)
        # what each UAV hears this step: its neighbours' claims of the previous step
        self._heard_claim = np.where(nb, self._held[None, :], self._heard_claim)
        self._heard_at = np.where(nb, step, self._heard_at)
        tasked = np.flatnonzero(active & (target >= 0))
        goal_region = np.full(target.shape[0], -1, dtype=np.int64)
        if tasked.size:
            goal_region[tasked] = self.region_of_cell[self.grid.cell_at(assignment.goal[tasked])]
        held = np.full(target.shape[0], -1, dtype=np.int64)
        if idle.size:
            maps = prior if c.map == "probability" else unc
            fixes = self.fixes(idle, prior)
            score = self.scores(knowledge, idle, maps, fixes)
            if c.deconflict == "global":
                open_ = np.broadcast_to(self.allowed, score.shape).copy()
                open_[:, goal_region[tasked]] = False
                held[idle] = region_auction(score, open_)
            else:
                held[idle] = self._heard_auction(idle, score, nb, goal_region, step)
        self._held = held
        goal = assignment.goal.copy()
        got = np.flatnonzero(held >= 0)
        goal[got] = self.centre[held[got]]
        if c.fixes:  # to a fix region: its most probable cell
            for i in got:
                cells = self._cells[held[i]]
                best = cells[np.argmax(prior[i, cells])]
                if prior[i, best] >= self.fix_threshold:
                    goal[i] = self.grid.center(best)
        return dataclasses.replace(assignment, goal=goal)

    def _heard_auction(
        self, idle: IntArray, score: FloatArray, nb: BoolArray, goal_region: IntArray, step: int
    ) -> IntArray:
        """Each idle UAV's own result of the auction among the idle UAVs it hears."""
        c = self.config
        row = {int(u): r for r, u in enumerate(idle)}
        is_idle = np.zeros(nb.shape[0], dtype=bool)
        is_idle[idle] = True
        out = np.full(idle.size, -1, dtype=np.int64)
        for r, i in enumerate(idle):
            members = np.concatenate([[i], np.flatnonzero(nb[i] & is_idle)])
            fresh = (step - self._heard_at[i] <= c.memory) & (self._heard_claim[i] >= 0)
            fresh[members] = False
            heard_goals = goal_region[nb[i] & (goal_region >= 0)]
            open_ = self.allowed.copy()
            open_[self._heard_claim[i, fresh]] = False
            open_[heard_goals] = False
            rows = np.array([row[int(u)] for u in members])
            won = region_auction(score[rows], np.broadcast_to(open_, (rows.size, open_.size)))
            out[r] = won[0]
        return out
