"""Angle helpers. Headings are counter-clockwise from +x, wrapped to (-pi, pi] (SPEC §0)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def wrap(angle: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles [rad] to (-pi, pi].

    Example:
        >>> float(wrap(3 * np.pi / 2))
        -1.5707963267948966
        >>> float(wrap(-np.pi))
        3.141592653589793
    """
    a = np.asarray(angle, dtype=np.float64)
    out = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    return out


def mod2pi(angle: ArrayLike) -> NDArray[np.float64]:
    """Angles [rad] reduced to [0, 2 pi)."""
    return np.mod(np.asarray(angle, dtype=np.float64), 2.0 * np.pi)
