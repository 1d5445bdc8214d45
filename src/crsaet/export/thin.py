"""Thinning a flown path into waypoints (Ramer-Douglas-Peucker with a zone guard).

A fixed-wing autopilot flies straight legs between waypoints, so a flight plan needs far
fewer points than the simulation samples. :func:`thin_path` keeps the fewest points (by the
Ramer-Douglas-Peucker recursion) such that

- every sample of the flown path lies within ``tolerance`` [m] of the thinned polyline
  (the cross-track error), and
- no leg of the thinned polyline enters a no-fly zone's radius R_w unless the flown path's
  own chord between the same two samples does (a leg that would cut a zone is split).

The first and last samples are always kept.

Example:
    >>> import numpy as np
    >>> pts = np.array([[0, 0], [1, 0.01], [2, 0], [3, 5]], dtype=float)
    >>> thin_path(pts, tolerance=0.1).tolist()
    [0, 2, 3]
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crsaet.config import NoFlyZoneConfig


def point_segment_distance(
    points: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Distance [m] of each of ``points`` ``(n, 2)`` to the segment from ``a`` to ``b``."""
    ab = b - a
    den = float(ab @ ab)
    if den == 0.0:
        return np.asarray(np.linalg.norm(points - a, axis=1), dtype=float)
    t = np.clip((points - a) @ ab / den, 0.0, 1.0)
    proj = a + t[:, None] * ab
    return np.asarray(np.linalg.norm(points - proj, axis=1), dtype=float)


def _enters_zone(
    a: NDArray[np.float64], b: NDArray[np.float64], zones: Sequence[NoFlyZoneConfig]
) -> bool:
    for z in zones:
        c = np.asarray(z.center, dtype=float)
        if point_segment_distance(c[None, :], a, b)[0] < z.radius:
            return True
    return False


def thin_path(
    points: ArrayLike,
    tolerance: float,
    zones: Sequence[NoFlyZoneConfig] = (),
) -> NDArray[np.int64]:
    """Indices of the samples to keep as waypoints (see the module docstring).

    Args:
        points: the flown path ``(n, 2)`` [m], in flight order.
        tolerance: largest cross-track error [m] allowed between a sample and the thinned
            polyline (> 0).
        zones: no-fly zones whose radius R_w a thinned leg must not enter.

    Returns:
        Sorted indices into ``points``, first and last included.
    """
    if tolerance <= 0.0:
        raise ValueError(f"tolerance must be > 0, got {tolerance}")
    p = np.asarray(points, dtype=float)
    n = p.shape[0]
    if n <= 2:
        return np.arange(n, dtype=np.int64)
    keep = np.zeros(n, dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        d = point_segment_distance(p[i + 1 : j], p[i], p[j])
        far = int(np.argmax(d))
        if d[far] > tolerance or (zones and _enters_zone(p[i], p[j], zones)):
            m = i + 1 + far
            keep[m] = True
            stack.append((i, m))
            stack.append((m, j))
    return np.flatnonzero(keep).astype(np.int64)


def cross_track_error(points: ArrayLike, kept: ArrayLike) -> float:
    """Largest distance [m] from a sample of ``points`` to the polyline through ``kept``.

    Each sample is measured against the leg that spans it (between the kept indices on
    either side), the error a flight along the thinned legs makes.
    """
    p = np.asarray(points, dtype=float)
    k = np.asarray(kept, dtype=np.int64)
    worst = 0.0
    for a, b in itertools.pairwise(k):
        if b - a >= 2:
            d = point_segment_distance(p[a + 1 : b], p[a], p[b])
            worst = max(worst, float(d.max()))
    return worst
