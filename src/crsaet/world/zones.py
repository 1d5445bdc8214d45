"""No-fly zones (SPEC §7, C3): circles of radius R_w with a soft margin R_m.

The ground truth only needs the hard test "did an executed path enter R_w"; the planners
use :func:`segment_distance` for the C3 cost and :func:`clearance` for the hard guarantee.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from crsaet.config import NoFlyZoneConfig


def zone_arrays(zones: Sequence[NoFlyZoneConfig]) -> tuple[NDArray[np.float64], ...]:
    """Centres ``(F, 2)``, hard radii R_w ``(F,)`` and cost radii R_all ``(F,)`` [m]."""
    centers = np.array([z.center for z in zones], dtype=np.float64).reshape(-1, 2)
    radius = np.array([z.radius for z in zones], dtype=np.float64)
    cost_radius = np.array([z.cost_radius for z in zones], dtype=np.float64)
    return centers, radius, cost_radius


def segment_distance(
    centers: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Distance [m] from each zone centre to segments ``a -> b`` (Eq. 15).

    Args:
        centers: ``(F, 2)`` zone centres.
        a, b: segment end points ``(..., 2)``.

    Returns:
        ``(..., F)`` distances, using the foot of the perpendicular clamped to [0, 1].
    """
    ab = (b - a)[..., None, :]
    ao = centers - a[..., None, :]
    denom = np.sum(ab * ab, axis=-1)
    t = np.where(denom > 0.0, np.sum(ao * ab, axis=-1) / np.where(denom > 0, denom, 1.0), 0.0)
    t = np.minimum(np.maximum(t, 0.0), 1.0)  # np.clip, cheaper
    foot = a[..., None, :] + t[..., None] * ab
    r = centers - foot
    return np.asarray(np.sqrt(np.add.reduce(r * r, axis=-1)))  # np.linalg.norm's computation


def clearance(
    points: NDArray[np.float64], centers: NDArray[np.float64], radius: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Minimum over zones and over the point axis of ``|p - O_f| - R_w`` [m].

    Args:
        points: ``(..., n, 2)`` sampled path points.
        centers: ``(F, 2)``; radius: ``(F,)``.

    Returns:
        ``(...)`` clearance; negative means the path entered a zone. ``+inf`` with no zone.
    """
    if centers.shape[0] == 0:
        return np.full(points.shape[:-2], np.inf)
    r = points[..., :, None, :] - centers
    d = np.sqrt(np.add.reduce(r * r, axis=-1)) - radius  # np.linalg.norm's computation
    return np.asarray(d.min(axis=(-1, -2)))
