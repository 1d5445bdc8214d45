"""Paper Fig. 14: the fleet's probability map at a few steps of two missions side by side.

Each column is one mission (e.g. grid-only against the graph-enhanced prediction on the same
scenario and seed), each row one step; a panel is the fleet's maximum map over the UAVs (blue
0 to red 1), the UAVs (black triangles) and the targets' true positions (white circles).
Drawn with matplotlib's object API on the Agg canvas (no pyplot backend is touched).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from crsaet.geometry.grid import Grid
from crsaet.outputs import save_figure


@dataclass(frozen=True)
class MapFrame:
    """One panel: the maps of one mission after one step."""

    step: int
    """The step after which the maps were taken."""
    requested: int
    """The step asked for (larger than ``step`` when the mission ended before it)."""
    prob: NDArray[np.float64]
    """``(n_uavs, n_cells)`` every UAV's probability map."""
    uavs: NDArray[np.float64]
    """``(n_active, 2)`` UAV positions [m]."""
    targets: NDArray[np.float64]
    """``(m_active, 2)`` positions [m] of the targets present (found or not)."""


def frame_title(frame: MapFrame) -> str:
    """``k = 30``, or ``k = 36 (mission over; 50 asked)`` when the mission ended first.

    Example:
        >>> z = np.zeros((1, 1))
        >>> frame_title(MapFrame(36, 50, z, z, z))
        'k = 36 (mission over; 50 asked)'
    """
    if frame.step == frame.requested:
        return f"k = {frame.step}"
    return f"k = {frame.step} (mission over; {frame.requested} asked)"


def figure_map_evolution(
    columns: Sequence[tuple[str, Sequence[MapFrame]]],
    grid: Grid,
    path: Path,
    title: str = "",
) -> Path:
    """Draw ``columns`` (label, one frame per row) as a rows x columns grid of heat maps."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if not columns or not columns[0][1]:
        raise ValueError("figure_map_evolution needs at least one column with one frame")
    rows = len(columns[0][1])
    if any(len(frames) != rows for _, frames in columns):
        raise ValueError("every column needs the same number of frames")
    n_cols = len(columns)
    fig = Figure(figsize=(4.2 * n_cols + 0.8, 3.9 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, n_cols, squeeze=False)
    lx, ly = grid.size
    ext = (0.0, lx, 0.0, ly)
    im = None
    for c, (label, frames) in enumerate(columns):
        for r, frame in enumerate(frames):
            ax = axes[r, c]
            img = frame.prob.max(axis=0).reshape(grid.shape)
            im = ax.imshow(
                img,
                origin="lower",
                extent=ext,
                cmap="jet",
                vmin=0.0,
                vmax=1.0,
                interpolation="nearest",
            )
            if frame.uavs.size:
                ax.scatter(*frame.uavs.T, marker="^", s=46, c="black", label="UAVs")
            if frame.targets.size:
                ax.scatter(
                    *frame.targets.T,
                    marker="o",
                    s=52,
                    facecolors="none",
                    edgecolors="white",
                    linewidths=1.6,
                    label="targets (true)",
                )
            ax.set_title(f"{label}, {frame_title(frame)}", fontsize=10)
            ax.set_xlim(0.0, lx)
            ax.set_ylim(0.0, ly)
            ax.set_aspect("equal")
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
    if im is not None:
        fig.colorbar(im, ax=axes, shrink=0.6, label="probability of target presence")
    axes[0, 0].legend(loc="upper right", fontsize=8, framealpha=0.7)
    if title:
        fig.suptitle(title, fontsize=11)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=110)  # a stop leaves the earlier file or none
    return path
