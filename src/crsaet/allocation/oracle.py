"""Oracle: IMRAA on ground-truth target positions, a reference bound (SPEC §6).

The oracle is the only allocator that works on the truth, and it reads it only through
the :class:`~crsaet.belief.tracks.Tracks` it is given: the engine builds those with
:func:`truth_tracks` (every UAV "estimates" every visible target exactly) and passes them
to :meth:`Oracle.allocate`, the same protocol as every other allocator. The class holds no
reference to the world, and its results are marked as a reference (``reference = True``).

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

from crsaet.allocation.imraa import Imraa
from crsaet.belief.assignment import Assignment
from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.config import AllocationConfig, Scenario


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


class Oracle:
    """IMRAA on ground-truth tracks (built by :func:`truth_tracks`); a reference bound.

    Args:
        config: the allocation parameters (the same as IMRAA's).
        scenario: the mission (only the fleet's dpsi_max and the target count are used;
            target positions in the scenario are never read).
    """

    name = "oracle"
    reference = True

    def __init__(self, config: AllocationConfig, scenario: Scenario) -> None:
        self._imraa = Imraa(config, scenario)
        self.config = config

    def allocate(self, knowledge: Knowledge, tracks: Tracks) -> Assignment:
        """IMRAA on ``tracks``, which the engine builds from the truth."""
        return self._imraa.allocate(knowledge, tracks)
