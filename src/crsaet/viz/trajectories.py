"""Trajectory maps like the paper's Figures 6 and 8 (matplotlib, imported lazily).

Figures are built with the object-oriented API (:class:`matplotlib.figure.Figure`), never
through pyplot, so drawing neither needs nor changes a user's backend.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.config import Scenario
from crsaet.outputs import save_figure


def plot_trajectories(
    scenario: Scenario,
    traj: dict[str, NDArray[Any]],
    path: Path | None = None,
    title: str | None = None,
    ax: Any = None,
) -> Any:
    """Draw UAV paths, target paths, start points, no-fly zones and detection points.

    Args:
        scenario: the mission's scenario.
        traj: arrays of a ``trajectory.npz`` (see :class:`~crsaet.sim.recorder.Recorder`).
        path: where to save the figure (PNG); None to only return it.
        title: figure title.
        ax: an existing matplotlib axes to draw into (for panels).

    Returns:
        The matplotlib figure.
    """
    from matplotlib import colormaps
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    own = ax is None
    if own:
        fig = Figure(figsize=(8.6, 7.0), dpi=110)
        ax = fig.subplots()
    else:
        fig = ax.figure
    lx, ly = scenario.area.size
    for f, z in enumerate(scenario.no_fly_zones):
        ax.add_patch(
            Circle(
                z.center,
                z.cost_radius,
                color="tab:red",
                alpha=0.12,
                lw=0,
                label="no-fly zone margin" if f == 0 else None,
            )
        )
        ax.add_patch(
            Circle(
                z.center,
                z.radius,
                color="tab:red",
                alpha=0.35,
                lw=0,
                label="no-fly zone" if f == 0 else None,
            )
        )
    cmap = colormaps["tab10"]
    active = traj["uav_active"]
    first_lost = True
    if "uav_paths" in traj and traj["uav_paths"].size:
        paths = traj["uav_paths"]  # (T, n, s, 3)
        for i in range(paths.shape[1]):
            alive = active[1:, i] | active[:-1, i]
            pts = paths[alive, i, :, :2].reshape(-1, 2)
            ax.plot(pts[:, 0], pts[:, 1], color=cmap(i % 10), lw=1.1, label=f"UAV {i + 1}")
            if not active[-1, i]:
                last = pts[-1]
                ax.plot(
                    *last,
                    marker="x",
                    ms=10,
                    mew=2.5,
                    color=cmap(i % 10),
                    ls="none",
                    label="UAV lost" if first_lost else None,
                )
                first_lost = False
    poses = traj["uav_poses"]
    ax.scatter(poses[0, :, 0], poses[0, :, 1], marker="^", s=50, c="k", zorder=5, label="UAV start")
    tpos = traj["target_positions"]
    tact = traj["target_active"]
    first_target = first_hit = True
    for j in range(tpos.shape[1]):
        seen = tact[:, j]
        if not seen.any():
            continue
        pts = tpos[seen, j]
        ax.plot(
            pts[:, 0],
            pts[:, 1],
            color="0.2",
            lw=1.4,
            ls="--",
            label="target path" if first_target else None,
        )
        ax.scatter(
            *pts[0],
            marker="s",
            s=40,
            facecolor="white",
            edgecolor="k",
            zorder=6,
            label="target start" if first_target else None,
        )
        first_target = False
        # the label sits above and right of the marker, drawn over every marker
        ax.annotate(
            f"T{j + 1}",
            pts[0],
            textcoords="offset points",
            xytext=(7, 7),
            fontsize=9,
            fontweight="bold",
            zorder=10,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.75},
        )
    if "detected" in traj and traj["detected"].size:
        det = traj["detected"]
        for j in range(det.shape[1]):
            hit = np.flatnonzero(det[:, j])
            if hit.size:
                p = tpos[hit[0] + 1, j]
                ax.scatter(
                    *p,
                    marker="*",
                    s=220,
                    c="gold",
                    edgecolor="k",
                    zorder=7,
                    label="detection" if first_hit else None,
                )
                first_hit = False
    ax.set_xlim(0, lx)
    ax.set_ylim(0, ly)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title, fontsize=10)
    if own:
        # outside the area, so it never hides a target, a start or a zone
        ax.legend(
            loc="upper left",
            bbox_to_anchor=(1.02, 1.0),
            fontsize=8,
            markerscale=0.7,
            borderaxespad=0.0,
        )
        fig.tight_layout()
        if path is not None:
            save_figure(fig, path)  # a stop leaves the earlier file or none
    return fig
