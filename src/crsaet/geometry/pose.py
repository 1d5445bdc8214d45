"""Pose composition: moving a pose by a displacement given in its own frame.

Every place that moves a pose (the world's step, the planners' rollouts, the DC-RTO turn
seed, the loiter centres) composes through :func:`compose`, so they all round alike.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from crsaet.geometry.angles import wrap

F = TypeVar("F", float, NDArray[np.float64])
"""Positions, sines and displacements: floats or arrays of them."""

__all__ = ["compose", "transform"]


def transform(poses: NDArray[np.float64], local: NDArray[np.float64]) -> NDArray[np.float64]:
    """Compose world poses with local displacements.

    Args:
        poses: ``(..., 3)`` world poses (x [m], y [m], heading [rad]).
        local: ``(..., 3)`` displacements (dx [m], dy [m], dheading [rad]) in each pose's frame
            (x forward, y to the left), broadcastable with ``poses``.

    Returns:
        ``(..., 3)`` world poses, heading wrapped to (-pi, pi].
    """
    c = np.cos(poses[..., 2])
    s = np.sin(poses[..., 2])
    x, y = compose(poses[..., 0], poses[..., 1], c, s, local[..., 0], local[..., 1])
    return np.stack([x, y, wrap(poses[..., 2] + local[..., 2])], axis=-1)


def compose(x: F, y: F, c: F, s: F, dx: F, dy: F) -> tuple[F, F]:
    """Position after a displacement given in a pose's own frame: the pose composition.

    ``(x, y) + R(psi) (dx, dy)`` with ``c = cos psi`` and ``s = sin psi`` (passed in, since
    callers reuse them). Every place that moves a pose (the world's step, the planners'
    rollouts, the loiter centres) composes through this one function, so they all round
    alike.

    Args:
        x, y: world positions [m] (arrays or floats, broadcastable).
        c, s: cosine and sine of the headings.
        dx, dy: displacements [m] in each pose's frame (x forward, y to the left).

    Returns:
        The world positions ``(x', y')`` [m]; the heading change is the caller's to add.

    Example:
        >>> compose(1.0, 2.0, 0.0, 1.0, 3.0, 0.0)  # heading pi/2: forward is +y
        (1.0, 5.0)
    """
    return x + c * dx - s * dy, y + s * dx + c * dy
