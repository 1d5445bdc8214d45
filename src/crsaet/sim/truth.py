"""The truth-fed tracker: the one way a reference method reads the targets' true states.

A method that chooses ``allocation.tracks = "truth"`` (the ``oracle`` preset; such a method
must be marked ``reference = true``) allocates on tracks that :class:`TruthTracker` builds
from the world at decision time, instead of on the UAVs' own tracks. Everything else of the
method (its prediction, its planner, its maps) stays on the beliefs. The tracker is chosen
when the stages are built (:func:`crsaet.sim.methods.build_stages`); the engine does not
know which one it holds.

Example:
    >>> import numpy as np
    >>> tr = truth_tracks(np.array([[100.0, 200.0], [300.0, 400.0]]), np.zeros(2),
    ...                   np.full(2, 8.0), np.array([True, False]), n_uavs=3)
    >>> tr.valid.tolist()
    [[True, False], [True, False], [True, False]]
    >>> tr.position[2, 0].tolist(), bool(np.isnan(tr.position[0, 1]).all())
    ([100.0, 200.0], True)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.world.world import World


def truth_tracks(
    positions: ArrayLike,
    headings: ArrayLike,
    speeds: ArrayLike,
    visible: ArrayLike,
    n_uavs: int,
) -> Tracks:
    """Tracks in which every UAV knows every visible target's true state.

    Args:
        positions: ``(n_targets, 2)`` true positions [m].
        headings: ``(n_targets,)`` true headings [rad].
        speeds: ``(n_targets,)`` true speeds [m/s].
        visible: ``(n_targets,)`` bool: the target has appeared and is not yet found
            (invisible targets become invalid tracks with NaN positions).
        n_uavs: number of UAVs (rows of the tracks).

    Returns:
        :class:`Tracks` of shape ``(n_uavs, n_targets)``, identical for every UAV.
    """
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    n_t = pos.shape[0]
    hdg = np.broadcast_to(np.asarray(headings, dtype=np.float64), (n_t,))
    spd = np.broadcast_to(np.asarray(speeds, dtype=np.float64), (n_t,))
    vis = np.broadcast_to(np.asarray(visible, dtype=bool), (n_t,))
    shown = np.where(vis[:, None], pos, np.nan)
    return Tracks(
        position=np.repeat(shown[None], n_uavs, axis=0),
        heading=np.repeat(hdg[None], n_uavs, axis=0),
        speed=np.repeat(spd[None], n_uavs, axis=0),
        valid=np.repeat(vis[None], n_uavs, axis=0),
    )


class BeliefTracks:
    """The allocation tracks of every ordinary method: the UAVs' own tracks, unchanged."""

    reads_truth = False

    def tracks(self, believed: Tracks, knowledge: Knowledge) -> Tracks:
        return believed


class TruthTracker:
    """Allocation tracks fed with the truth: every visible, unfound target's true state.

    Args:
        world: the mission's ground truth, read at each call (the only reference to the
            world that any stage object holds).
    """

    reads_truth = True

    def __init__(self, world: World) -> None:
        self._world = world

    def tracks(self, believed: Tracks, knowledge: Knowledge) -> Tracks:
        t, w = self._world.targets, self._world
        return truth_tracks(
            t.position, t.heading, t.speed, t.active & ~w.detected, knowledge.n_uavs
        )
