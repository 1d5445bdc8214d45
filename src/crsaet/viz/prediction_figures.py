"""Figures of the prediction study: the spatial effect of DG-Prediction (paper Fig. 5) and
the diffusion patterns of the kernel configurations (paper Fig. 15).

Matplotlib is imported lazily and only through its object API with the Agg canvas, so
importing this module or drawing never changes a user's pyplot backend.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.reports import Report, apply_report, report_bump
from crsaet.belief.tracks import Tracks
from crsaet.config import PredictionConfig, Scenario
from crsaet.outputs import save_figure
from crsaet.prediction.directional import DirectionalPredictor, stretch

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure


class StudySnapshots(Protocol):
    """What the figures read of a prediction study's result
    (:class:`crsaet.experiments.prediction_study.PredictionStudyResult`): viz sits below
    experiments, so it names the attribute, not the class."""

    snapshots: dict[str, dict[tuple[int, int], dict[str, Any]]]
    """Per variant label and (seed, step): records of the first seeds for Fig. 15."""


FIG15_PANELS = (  # labels of crsaet.experiments.prediction_study.FIGURE_VARIANTS
    ("isotropic", "(a) isotropic"),
    ("directional pi/4", "(b) directional, σθ = π/4"),
    ("directional pi/6", "(c) directional, σθ = π/6"),
    ("adaptive pi/6", "(d) adaptive"),
)


def _figure(width: float, height: float) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _window(ax: Axes, centre: NDArray[np.float64], half: float, size: tuple[float, float]) -> None:
    ax.set_xlim(max(centre[0] - half, 0.0), min(centre[0] + half, size[0]))
    ax.set_ylim(max(centre[1] - half, 0.0), min(centre[1] + half, size[1]))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def figure_dg_effect(
    path: Path, sigma_theta: float = math.pi / 18, heading: float = math.pi / 4
) -> Path:
    """Paper Fig. 5: the fan of Eq. 20 and its effect on a report's bump.

    Panels: (a) the stretching gain ``min(lambda_d d(m), 1)`` over the influence disc with
    the ``3 sigma_theta`` sector and the escape heading; (b) the change made by stretching,
    ``p~ - p``; (c) the change made by one full DG-Prediction step (stretching + directional
    diffusion), ``p_s - p``; on a peak of 0.9 (150 m wide) over a swept background of 0.05.
    """
    from matplotlib.patches import Wedge

    scen = Scenario.model_validate(
        {"uavs": [{"position": [100.0, 100.0]}], "targets": [{"position": [3000.0, 3000.0]}]}
    )
    grid = scen.grid
    cfg = PredictionConfig(sigma_theta=sigma_theta)
    pred = DirectionalPredictor(cfg, scen)
    peak = grid.center(grid.cell_at([3000.0, 3000.0]))
    rep = Report(0, 0, (float(peak[0]), float(peak[1])), heading, 8.0)
    # a sharp posterior-like peak (0.9 on a swept 0.05 background) shows the shape best
    p = apply_report(np.full((1, grid.n_cells), 0.05), report_bump(rep, grid, 150.0, 0.9))
    tracks = Tracks.empty(1, 1)
    tracks.position[0, 0] = peak
    tracks.heading[0, 0] = heading
    tracks.speed[0, 0] = 8.0
    tracks.valid[0, 0] = True
    know = Knowledge(
        step=0,
        poses=np.array([[100.0, 100.0, 0.0]]),
        active=np.array([True]),
        neighbours=np.zeros((1, 1), dtype=bool),
        reports=(rep,),
    )
    f = pred.fields(tracks, np.array([0]))
    stretched = stretch(p.reshape(1, *grid.shape), f.gain, grid).reshape(1, -1)
    predicted = pred.predict(p, know, tracks)
    fig = _figure(13.5, 4.4)
    axes = fig.subplots(1, 3)
    ext = (0.0, grid.size[0], 0.0, grid.size[1])
    r = pred.influence_radius
    panels: list[tuple[NDArray[np.float64], str, str, bool]] = [
        (f.gain[0], "(a) stretching gain λd·d(m)", "viridis", False),
        ((stretched - p)[0].reshape(grid.shape), "(b) stretching: p~ − p", "RdBu_r", True),
        ((predicted - p)[0].reshape(grid.shape), "(c) DG-Prediction: p_s − p", "RdBu_r", True),
    ]
    for ax, (img, title, cmap, signed) in zip(axes, panels, strict=True):
        lim = float(np.abs(img).max()) or 1.0
        im = ax.imshow(
            img,
            origin="lower",
            extent=ext,
            cmap=cmap,
            vmin=-lim if signed else 0.0,
            vmax=lim,
            interpolation="nearest",
        )
        fig.colorbar(im, ax=ax, shrink=0.8)
        half = math.degrees(3 * sigma_theta)
        ax.add_patch(
            Wedge(
                (peak[0], peak[1]),
                r,
                math.degrees(heading) - half,
                math.degrees(heading) + half,
                facecolor="none",
                edgecolor="0.3",
                linestyle="--",
                linewidth=1.0,
            )
        )
        ax.add_patch(
            Wedge((peak[0], peak[1]), r, 0, 360, facecolor="none", edgecolor="0.6", linewidth=0.8)
        )
        ax.annotate(
            "",
            xy=(peak[0] + 0.8 * r * math.cos(heading), peak[1] + 0.8 * r * math.sin(heading)),
            xytext=(peak[0], peak[1]),
            arrowprops={"arrowstyle": "->", "color": "red", "lw": 2},
        )
        _window(ax, peak, 1.3 * r, grid.size)
        ax.set_title(title)
    fig.suptitle(
        f"Spatial effect of DG-Prediction (σθ = π/{round(math.pi / sigma_theta)}, "
        f"φ = {heading:.2f} rad; R_inf = {r:.0f} m, dashed: 3σθ sector)"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=130)  # a stop leaves the earlier file or none
    return path


def pick_step(
    snaps: dict[str, dict[tuple[int, int], dict[str, Any]]], labels: list[str]
) -> tuple[int, int]:
    """The recorded (seed, step) at which the worst of the panels' track errors is smallest.

    A figure shows one moment; this picks one at which the tracks, and so the directional
    kernels, sit as close to the target as they get in the recorded chases.
    """
    steps = sorted(set.intersection(*(set(snaps[lab]) for lab in labels)))

    def worst(k: tuple[int, int]) -> float:
        return max(
            float(np.hypot(*(np.asarray(snaps[lab][k]["peak"]) - snaps[lab][k]["truth_prev"])))
            for lab in labels
        )

    return min(steps, key=worst)


def figure_patterns(result: StudySnapshots, path: Path) -> Path | None:
    """Paper Fig. 15: prior maps of the kernel configurations at one step of one chase.

    Every panel is UAV 1's prior map at the (seed, step) chosen by :func:`pick_step` among
    the study's first chases; the star is the target's true position, the black arrow its true
    next move (x5), the red arrow the predicting UAV's track heading (directional variants)
    drawn from its track peak, the crosses the UAVs.
    """
    snaps = result.snapshots
    panels = [(lab, title) for lab, title in FIG15_PANELS if snaps.get(lab)]
    if not panels:
        return None
    k = pick_step(snaps, [lab for lab, _ in panels])
    first: dict[str, Any] = snaps[panels[0][0]][k]
    truth = np.asarray(first["truth_prev"], dtype=float)
    grid = first["grid"]
    ext = (0.0, float(grid.size[0]), 0.0, float(grid.size[1]))
    fig = _figure(4.2 * len(panels), 4.4)
    axes = np.atleast_1d(fig.subplots(1, len(panels)))
    im = None
    for ax, (lab, title) in zip(axes, panels, strict=True):
        s = snaps[lab][k]
        img = np.asarray(s["prior"]).reshape(grid.shape)
        im = ax.imshow(
            img, origin="lower", extent=ext, cmap="jet", vmin=0.0, vmax=1.0, interpolation="nearest"
        )
        tp = np.asarray(s["truth_prev"])
        mv = np.asarray(s["truth"]) - tp
        ax.plot(*tp, marker="*", markersize=16, color="yellow", markeredgecolor="k")
        if lab != "isotropic":
            pk, h = np.asarray(s["peak"]), float(s["heading"])
            ax.annotate(
                "",
                xy=(pk[0] + 300 * math.cos(h), pk[1] + 300 * math.sin(h)),
                xytext=tuple(pk),
                arrowprops={"arrowstyle": "->", "color": "red", "lw": 3},
            )
        ax.annotate(
            "",
            xy=tuple(tp + 5 * mv),
            xytext=tuple(tp),
            arrowprops={"arrowstyle": "->", "color": "k", "lw": 1.5},
        )
        uavs = np.asarray(s["uavs"])
        ax.plot(uavs[:, 0], uavs[:, 1], "x", color="w", markersize=8, mew=2)
        _window(ax, truth, 600.0, grid.size)
        ax.set_title(title)
    if im is not None:
        fig.colorbar(im, ax=list(axes), shrink=0.8, label="prior probability")
    ev = "evading" if first["evading"] else "routine motion"
    fig.suptitle(
        f"Prior maps at step {k[1]} of chase seed {k[0]} ({ev}); star: "
        "target, black: its next move x5, red: predicted heading, x: UAVs"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=130)  # a stop leaves the earlier file or none
    return path


def write_figures(result: StudySnapshots, figures_dir: Path) -> list[Path]:
    """Write ``fig05_dg_effect.png`` and ``fig15_diffusion_patterns.png``."""
    out = [figure_dg_effect(figures_dir / "fig05_dg_effect.png")]
    p15 = figure_patterns(result, figures_dir / "fig15_diffusion_patterns.png")
    if p15 is not None:
        out.append(p15)
    return out
