"""Small allocation problems built without the engine, for tests, benchmarks and examples.

The engine builds :class:`~crsaet.belief.knowledge.Knowledge` and
:class:`~crsaet.belief.tracks.Tracks` from a running mission; these helpers build them
directly from arrays (or at random, from an injected generator) so an allocator can be
exercised and timed on its own.

Example:
    >>> import numpy as np
    >>> know, tr = random_case(np.random.default_rng(0), n_uavs=7, n_targets=6)
    >>> know.n_uavs, tr.n_targets
    (7, 6)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.config import Scenario


def counts_scenario(n_uavs: int, n_targets: int) -> Scenario:
    """A scenario with ``n_uavs`` UAVs and ``n_targets`` targets (positions are placeholders:
    allocators read only the counts and the fleet parameters)."""
    return Scenario.model_validate(
        {
            "uavs": [{"position": [100.0 + 10.0 * i, 100.0]} for i in range(n_uavs)],
            "targets": [{"position": [3000.0, 3000.0]} for _ in range(n_targets)],
        }
    )


def make_knowledge(
    poses: NDArray[np.float64],
    active: NDArray[np.bool_] | None = None,
    comm_radius: float | None = 2000.0,
    neighbours: NDArray[np.bool_] | None = None,
    n_targets: int = 0,
) -> Knowledge:
    """Knowledge for poses ``(n, 3)``.

    Args:
        poses: UAV poses (x [m], y [m], heading [rad]).
        active: ``(n,)`` bool, all True when None.
        comm_radius: R_comm [m] for the neighbour graph (None = complete graph); ignored
            when ``neighbours`` is given.
        neighbours: an explicit ``(n, n)`` adjacency (self loops are removed).
        n_targets: length of ``found`` (all False).
    """
    n = poses.shape[0]
    act = np.ones(n, dtype=bool) if active is None else np.asarray(active, dtype=bool)
    if neighbours is None:
        d = np.linalg.norm(poses[:, None, :2] - poses[None, :, :2], axis=-1)
        nb = d <= (np.inf if comm_radius is None else comm_radius)
    else:
        nb = np.asarray(neighbours, dtype=bool).copy()
    nb &= act[:, None] & act[None, :]
    np.fill_diagonal(nb, False)
    return Knowledge(0, poses, act, nb, reports=(), found=np.zeros(n_targets, dtype=bool))


def make_tracks(estimates: NDArray[np.float64], valid: NDArray[np.bool_] | None = None) -> Tracks:
    """Tracks from per-UAV estimates ``(n, t, 2)`` [m]; invalid entries become NaN."""
    n, t = estimates.shape[:2]
    ok = np.ones((n, t), dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    pos = np.where(ok[..., None], estimates, np.nan)
    return Tracks(pos, np.zeros((n, t)), np.full((n, t), 8.0), ok)


def random_case(
    rng: np.random.Generator,
    n_uavs: int,
    n_targets: int,
    *,
    size: tuple[float, float] = (6000.0, 6000.0),
    noise: float = 200.0,
    p_inactive: float = 0.0,
    p_invalid: float = 0.0,
    comm_radius: float | None = 2000.0,
) -> tuple[Knowledge, Tracks]:
    """UAVs and targets uniform over the area, each UAV's estimate = truth + N(0, noise^2).

    Args:
        rng: the random generator (injected, never global).
        n_uavs, n_targets: problem size.
        size: (L_x, L_y) [m].
        noise: per-axis standard deviation [m] of each UAV's own estimate.
        p_inactive: probability that a UAV has failed.
        p_invalid: probability that a UAV's track of a target is invalid.
        comm_radius: R_comm [m] (None = complete graph).
    """
    lim = np.asarray(size, dtype=np.float64)
    xy = rng.uniform(0.0, 1.0, (n_uavs, 2)) * lim
    poses = np.column_stack([xy, rng.uniform(-np.pi, np.pi, n_uavs)])
    truth = rng.uniform(0.0, 1.0, (n_targets, 2)) * lim
    est = truth[None] + rng.normal(0.0, noise, (n_uavs, n_targets, 2))
    active = rng.random(n_uavs) >= p_inactive
    valid = rng.random((n_uavs, n_targets)) >= p_invalid
    know = make_knowledge(poses, active, comm_radius, n_targets=n_targets)
    return know, make_tracks(est, valid)
