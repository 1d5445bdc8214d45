"""One frame of a search episode: the fleet's fused belief, the UAVs, zones and targets.

Used by the environments' ``render()``. The frame shows the ground truth of the targets
(crosses, green once confirmed) for the person watching; the agents never observe it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


def draw_frame(
    ax: Any,
    prob: NDArray[np.float64],
    shape: tuple[int, int],
    size: tuple[float, float],
    trails: NDArray[np.float64],
    active: NDArray[np.bool_],
    sensor_radius: float,
    zones: NDArray[np.float64],
    zone_radius: NDArray[np.float64],
    targets: NDArray[np.float64],
    target_active: NDArray[np.bool_],
    detected: NDArray[np.bool_],
    title: str,
) -> None:
    """Draw on a matplotlib axes.

    Args:
        prob: ``(M,)`` map shown (the fleet's largest probability per cell).
        shape: ``(N_y, N_x)``; size: ``(L_x, L_y)`` [m].
        trails: ``(T, n_uav, 2)`` past positions [m].
        active: ``(n_uav,)``; sensor_radius: R_s [m].
        zones: ``(Z, 2)`` centres and ``(Z,)`` radii R_w [m].
        targets: ``(n_targets, 2)`` true positions [m], ``target_active``, ``detected``.
    """
    from matplotlib.patches import Circle

    ax.clear()
    ax.imshow(
        prob.reshape(shape),
        origin="lower",
        extent=(0.0, size[0], 0.0, size[1]),
        cmap="viridis",
        vmin=0.0,
        vmax=1.0,
        interpolation="nearest",
    )
    for c, r in zip(zones, zone_radius, strict=True):
        ax.add_patch(Circle((c[0], c[1]), r, fill=False, color="red", lw=1.5))
    for i in range(trails.shape[1]):
        colour = "white" if active[i] else "grey"
        ax.plot(trails[:, i, 0], trails[:, i, 1], color=colour, lw=0.8)
        ax.plot(trails[-1, i, 0], trails[-1, i, 1], "o", color=colour, ms=4)
        if active[i]:
            ax.add_patch(
                Circle(tuple(trails[-1, i]), sensor_radius, fill=False, color="white", lw=0.4)
            )
    shown = target_active
    colours = np.where(detected[shown], "lime", "orange")
    ax.scatter(targets[shown, 0], targets[shown, 1], marker="x", c=list(colours), s=40)
    ax.set_xlim(0.0, size[0])
    ax.set_ylim(0.0, size[1])
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
