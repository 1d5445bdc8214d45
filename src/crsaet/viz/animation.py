"""Mission animations: a run replayed as a GIF (pillow) or an MP4 (imageio-ffmpeg).

Each frame shows, at one step:

- the background: one UAV's probability map, or the fleet's (the maximum over the UAVs
  active then), as recorded by ``crsaet run --record-maps N`` (the latest recorded map at or
  before the frame's step; none before the first, and none at all without recorded maps);
- the no-fly zones (radius R_w, and the cost margin R_all);
- each UAV's flown track so far, its heading (an arrow one step long) and its sensor
  footprint (radius R_s); a lost UAV is a cross where it failed;
- the targets' true positions (squares; a detected target is a gold star from its detection
  step on);
- the believed targets: the peaks of the shown map, i.e. the cells that hold the largest
  value within a window of side 2 delta_0 (the report spread) and exceed the map's uniform
  background, at most as many as targets have appeared (each appearance brings a report);
  drawn as rings, filled when the peak is a confirmation (p >= delta_p). They are what the
  shown map says, not the trackers' internal estimates;
- a step counter with the mission time and the number of targets found.

Frames are taken at steps ``every, 2 every, ...`` and always at the last step:
``ceil(steps / every)`` frames. Matplotlib is imported here only, and drawn on its Agg canvas
directly: no backend is selected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.errors import ExportError
from crsaet.outputs import replaced
from crsaet.sim.recorder import decode_maps
from crsaet.sim.rundir import RunData


def frame_steps(steps: int, every: int) -> list[int]:
    """The steps shown: ``every, 2 every, ...``, and the last one; ``ceil(steps / every)`` of them.

    Example:
        >>> frame_steps(47, 10)
        [10, 20, 30, 40, 47]
    """
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    if steps < 1:
        return [0]
    return [min(i * every, steps) for i in range(1, math.ceil(steps / every) + 1)]


def map_peaks(
    prob: NDArray[np.float64], window: int, floor: float, limit: int
) -> NDArray[np.int64]:
    """Flat indices of up to ``limit`` peaks of a 2-D map, strongest first.

    A peak holds the largest value within the ``window`` x ``window`` cells around it and
    exceeds ``floor``; peaks closer than ``window // 2`` cells to a stronger one are dropped
    (one peak per plateau).
    """
    from scipy.ndimage import maximum_filter

    if limit <= 0:
        return np.zeros(0, dtype=np.int64)
    w = max(1, int(window)) | 1
    local = maximum_filter(prob, size=w, mode="nearest")
    cand = np.flatnonzero((prob >= local) & (prob > floor))
    order = cand[np.argsort(-prob.ravel()[cand], kind="stable")]
    nx = prob.shape[1]
    kept: list[int] = []
    for c in order:
        r, q = divmod(int(c), nx)
        if all(max(abs(r - kr), abs(q - kq)) > w // 2 for kr, kq in (divmod(k, nx) for k in kept)):
            kept.append(int(c))
            if len(kept) == limit:
                break
    return np.asarray(kept, dtype=np.int64)


@dataclass(frozen=True)
class AnimationResult:
    """What :func:`animate_run` wrote."""

    path: Path
    frames: int
    steps: list[int]
    background: str
    """What the background shows ("fleet", "UAV i", or "none" without recorded maps)."""


class _Scene:
    """The matplotlib artists of one animation, updated frame by frame."""

    def __init__(self, run: RunData, uav: int | None, dpi: int, size: float) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.patches import Circle

        self.run = run
        self.uav = uav
        sc = run.scenario
        self.grid = sc.grid
        lx, ly = sc.area.size
        self.fig = Figure(figsize=(size, size), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.fig.add_axes((0.09, 0.07, 0.78, 0.85))
        cax = self.fig.add_axes((0.89, 0.07, 0.025, 0.85))
        self.ax = ax
        blank = np.full(self.grid.shape, np.nan)
        self.image = ax.imshow(
            blank, origin="lower", extent=(0, lx, 0, ly), vmin=0.0, vmax=1.0, cmap="viridis",
            interpolation="nearest",
        )  # fmt: skip
        cb = self.fig.colorbar(self.image, cax=cax)
        cb.set_label("existence probability", fontsize=8)
        cb.ax.tick_params(labelsize=7)
        for z in sc.no_fly_zones:
            ax.add_patch(Circle(z.center, z.cost_radius, fc="none", ec="tab:red", lw=0.8, ls="--"))
            ax.add_patch(Circle(z.center, z.radius, fc="tab:red", alpha=0.45, lw=0))
        n = run.n_uavs
        self.flown = [run.uav_track(i).xy for i in range(n)]
        self.tracks = [ax.plot([], [], color="white", lw=0.9, alpha=0.85)[0] for _ in range(n)]
        self.footprints = [
            Circle((0.0, 0.0), sc.uav.sensor_radius, fc="white", ec="white", alpha=0.12, lw=0.6)
            for _ in range(n)
        ]
        for circle in self.footprints:
            ax.add_patch(circle)
        zeros = np.zeros(n)
        self.headings = ax.quiver(
            zeros, zeros, zeros, zeros, angles="xy", scale_units="xy", scale=1.0,
            color="white", width=0.006, headwidth=4, headlength=4, zorder=6,
        )  # fmt: skip
        self.lost = ax.scatter([], [], marker="x", s=60, c="red", zorder=7)
        self.truth = ax.scatter(
            [], [], marker="s", s=28, facecolor="white", edgecolor="black", zorder=7,
            label="target (true)",
        )  # fmt: skip
        self.found = ax.scatter(
            [], [], marker="*", s=160, c="gold", edgecolor="black", zorder=8, label="detected",
        )  # fmt: skip
        self.believed = ax.scatter(
            [], [], marker="o", s=90, facecolor="none", edgecolor="orangered", lw=1.6, zorder=7,
            label="believed (map peak)",
        )  # fmt: skip
        self.confirmed = ax.scatter(
            [], [], marker="o", s=40, c="orangered", zorder=7, label="confirmed (p >= delta_p)"
        )
        self.text = ax.text(
            0.02, 0.98, "", transform=ax.transAxes, va="top", ha="left", fontsize=9,
            color="white", bbox={"fc": "black", "alpha": 0.55, "lw": 0},
        )  # fmt: skip
        ax.set_xlim(0, lx)
        ax.set_ylim(0, ly)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
        ax.set_xlabel("x [m]", fontsize=8)
        ax.set_ylabel("y [m]", fontsize=8)
        ax.legend(loc="lower right", fontsize=6, framealpha=0.6)
        what = "fleet (max over UAVs)" if uav is None else f"UAV {uav + 1}"
        ax.set_title(
            f"{sc.name} - {run.result.get('method', '')} - seed {run.result.get('seed', '')}"
            f"  |  map: {what}",
            fontsize=8,
        )

    def draw(self, k: int, prob: NDArray[np.float64] | None) -> NDArray[np.uint8]:
        """Update every artist to step ``k`` and return the RGB frame ``(H, W, 3)``."""
        run, sc, tr = self.run, self.run.scenario, self.run.traj
        active = tr["uav_active"][k]
        poses = tr["uav_poses"][k]
        paths = tr.get("uav_paths")
        for i, line in enumerate(self.tracks):
            if paths is not None and paths.size and k > 0:
                xy = self.flown[i]
                upto = min(len(xy), k * (paths.shape[2] - 1) + 1)
                line.set_data(xy[:upto, 0], xy[:upto, 1])
            else:
                line.set_data([], [])
        for i, circle in enumerate(self.footprints):
            circle.center = (float(poses[i, 0]), float(poses[i, 1]))
            circle.set_visible(bool(active[i]))
        d = sc.step_distance
        u = np.where(active, d * np.cos(poses[:, 2]), 0.0)
        v = np.where(active, d * np.sin(poses[:, 2]), 0.0)
        self.headings.set_offsets(poses[:, :2])
        self.headings.set_UVC(u, v)
        self.lost.set_offsets(poses[~active, :2] if (~active).any() else np.zeros((0, 2)))
        tpos, tact = tr["target_positions"][k], tr["target_active"][k]
        det = tr.get("detected")
        found = (
            det[k - 1].astype(bool)
            if det is not None and det.size and k > 0
            else np.zeros(sc.n_targets, bool)
        )
        show = tact & ~found
        self.truth.set_offsets(tpos[show] if show.any() else np.zeros((0, 2)))
        self.found.set_offsets(tpos[found] if found.any() else np.zeros((0, 2)))
        believed = np.zeros((0, 2))
        confirmed = np.zeros((0, 2))
        if prob is not None:
            img = prob.reshape(self.grid.shape)
            self.image.set_data(img)
            window = round(2.0 * sc.prior.spread / self.grid.dx)
            limit = int(tr["target_active"][: k + 1].any(axis=0).sum())
            peaks = map_peaks(img, window, sc.prior.background + 1.0 / 255.0, limit)
            if peaks.size:
                centres = self.grid.center(peaks)
                strong = prob[peaks] >= sc.uav.confirm_threshold
                believed = centres
                confirmed = centres[strong]
        else:
            self.image.set_data(np.full(self.grid.shape, np.nan))
        self.believed.set_offsets(believed)
        self.confirmed.set_offsets(confirmed)
        t = k * sc.step_seconds
        self.text.set_text(
            f"step {k} / {run.steps}   t = {int(t // 60):02d}:{int(t % 60):02d}   "
            f"found {int(found.sum())}/{sc.n_targets}"
        )
        self.canvas.draw()
        rgba = np.asarray(self.canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[..., :3])


def _background(run: RunData) -> tuple[NDArray[np.int64] | None, NDArray[np.uint8] | None]:
    maps = run.traj.get("maps")
    steps = run.traj.get("map_steps")
    if maps is None or steps is None or maps.size == 0:
        return None, None
    return np.asarray(steps, dtype=np.int64), maps


def animate_run(
    run: RunData,
    out: Path,
    *,
    fps: float = 5.0,
    every: int = 1,
    uav: int | None = None,
    dpi: int = 80,
    size: float = 6.4,
) -> AnimationResult:
    """Write the run's animation to ``out`` (``.gif`` or ``.mp4``).

    Args:
        run: the run folder's content.
        out: the file to write; its suffix picks the format.
        fps: frames per second.
        every: show every ``every``-th step (the last step always).
        uav: 0-based UAV whose map is the background; None = the fleet's maximum.
        dpi: resolution [pixels per inch] of the ``size`` x ``size`` inch frame.
        size: frame side [inch].

    Raises:
        ExportError: an unknown suffix, a bad option, or MP4 without imageio-ffmpeg.
    """
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ExportError(f"--out {out}: the file must end in .gif or .mp4")
    if not (fps > 0 and math.isfinite(fps)):
        raise ExportError(f"--fps {fps}: must be a positive number")
    if every < 1:
        raise ExportError(f"--every {every}: must be at least 1")
    if uav is not None and not 0 <= uav < run.n_uavs:
        raise ExportError(f"--uav {uav + 1}: the run has UAVs 1 to {run.n_uavs}")
    ffmpeg = _ffmpeg() if suffix == ".mp4" else None
    map_steps, maps = _background(run)
    steps = frame_steps(run.steps, every)
    scene = _Scene(run, uav, dpi, size)
    frames: list[NDArray[np.uint8]] = []
    for k in steps:
        prob = None
        if map_steps is not None and maps is not None:
            idx = np.flatnonzero(map_steps <= k)
            if idx.size:
                f = int(idx[-1])
                at = int(map_steps[f])
                m = decode_maps(maps[f])
                if uav is None:
                    alive = run.traj["uav_active"][at]
                    prob = m[alive].max(axis=0) if alive.any() else m.max(axis=0)
                else:
                    prob = m[uav]
        frames.append(scene.draw(k, prob))
    out.parent.mkdir(parents=True, exist_ok=True)
    with replaced(out) as part:  # a stopped write leaves no half a film
        if suffix == ".gif":
            _write_gif(part, frames, fps)
        else:
            assert ffmpeg is not None
            _write_mp4(part, frames, fps, ffmpeg)
    background = "none" if maps is None else ("fleet" if uav is None else f"UAV {uav + 1}")
    return AnimationResult(out, len(frames), steps, background)


def _write_gif(path: Path, frames: list[NDArray[np.uint8]], fps: float) -> None:
    from PIL import Image

    # one adaptive palette per frame (fast octree: it keeps the colour bar's gradient)
    images = [
        Image.fromarray(f).quantize(
            colors=255, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE
        )
        for f in frames
    ]
    duration = max(20, round(1000.0 / fps))
    images[0].save(
        path, save_all=True, append_images=images[1:], duration=duration, loop=0, optimize=True
    )


def _ffmpeg() -> Any:
    try:
        import imageio_ffmpeg

        imageio_ffmpeg.get_ffmpeg_exe()
    except (ModuleNotFoundError, RuntimeError):
        raise ExportError(
            "MP4 needs ffmpeg through imageio-ffmpeg: python3 -m pip install 'crs-aet[mp4]' "
            "(or write a .gif)"
        ) from None
    return imageio_ffmpeg


def _write_mp4(path: Path, frames: list[NDArray[np.uint8]], fps: float, ffmpeg: Any) -> None:
    h, w = frames[0].shape[:2]
    ph, pw = -h % 16, -w % 16  # H.264 in yuv420p wants even sizes; 16 avoids rescaling
    writer = ffmpeg.write_frames(
        str(path), (w + pw, h + ph), fps=fps, macro_block_size=1, pix_fmt_in="rgb24",
        quality=7, ffmpeg_log_level="error",
    )  # fmt: skip
    writer.send(None)
    for f in frames:
        if ph or pw:
            f = np.pad(f, ((0, ph), (0, pw), (0, 0)), constant_values=255)
        writer.send(np.ascontiguousarray(f).tobytes())
    writer.close()
