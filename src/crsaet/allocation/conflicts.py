"""Assignment conflicts, the metric of the paper's Fig. 16 (conflicts over mu, nu), SPEC §8.

Definition, per step, over active UAVs with an assigned target (c_j = number of active UAVs
assigned to target j, S_j their set):

``conflicts = sum_j max(0, c_j - n_max) + sum_j #{ {i, i2} in S_j : i ~ i2 }``

- the first term counts UAVs beyond a target's capacity (zero for IMRAA by construction;
  DHBA's overlapping neighbourhoods can produce it);
- the second counts unordered pairs of UAVs that are communication neighbours (``i ~ i2``
  in ``knowledge.neighbours``) and chase the same target: they could see each other, and
  they will sweep the same ground from the same side. A target shared by two UAVs that
  are out of range of each other (approaching from different sides) is no conflict.

This is what utility propagation acts on: ``- mu P_uav U`` lowers a UAV's utility for the
targets its neighbours want, so the count responds to mu and nu even when every target is
covered (a count of over-capacity alone would be zero for IMRAA at every mu, nu). The
mission metric is the per-step count summed or averaged over the steps.

Example:
    >>> import numpy as np
    >>> from crsaet.belief.assignment import Assignment
    >>> from crsaet.belief.knowledge import Knowledge
    >>> nb = np.array([[0, 1, 0], [1, 0, 0], [0, 0, 0]], bool)
    >>> know = Knowledge(0, np.zeros((3, 3)), np.ones(3, bool), nb, found=np.zeros(2, bool))
    >>> a = Assignment(np.array([0, 0, 0]), np.zeros((3, 2)))
    >>> conflict_terms(a, know, n_max=2)
    Conflicts(over_capacity=1, neighbour_pairs=1)
    >>> count_conflicts(a, know, n_max=2)
    2
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crsaet.belief.assignment import Assignment
from crsaet.belief.knowledge import Knowledge


@dataclass(frozen=True)
class Conflicts:
    """The two terms of the conflict count of one step."""

    over_capacity: int
    """UAVs assigned beyond a target's capacity n_max."""
    neighbour_pairs: int
    """Pairs of communication neighbours assigned the same target."""

    @property
    def total(self) -> int:
        return self.over_capacity + self.neighbour_pairs


def conflict_terms(assignment: Assignment, knowledge: Knowledge, n_max: int) -> Conflicts:
    """Both terms of the conflict count (see the module docstring)."""
    target = np.asarray(assignment.target, dtype=np.int64)
    live = knowledge.active & (target >= 0)
    idx = np.flatnonzero(live)
    if idx.size == 0:
        return Conflicts(0, 0)
    counts = np.bincount(target[idx])
    over = int(np.maximum(counts - n_max, 0).sum())
    same = target[idx][:, None] == target[idx][None, :]
    near = np.asarray(knowledge.neighbours, dtype=bool)[np.ix_(idx, idx)]
    pairs = int(np.triu(same & near, k=1).sum())
    return Conflicts(over, pairs)


def count_conflicts(assignment: Assignment, knowledge: Knowledge, n_max: int) -> int:
    """Assignment conflicts of one step: over-capacity UAVs + same-target neighbour pairs.

    Args:
        assignment: the step's assignment (rows of inactive UAVs are ignored).
        knowledge: gives the active UAVs and the communication graph.
        n_max: the targets' capacity.

    Returns:
        The conflict count (an int >= 0).
    """
    return conflict_terms(assignment, knowledge, n_max).total
