"""Rendering of the environments through matplotlib (imported lazily; no backend is set)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.env.core import SearchCore


class Renderer:
    """Draws frames of a :class:`SearchCore` episode.

    Args:
        core: the episode.
        human: show a pyplot window (``"human"``) instead of returning RGB arrays.
    """

    def __init__(self, core: SearchCore, *, human: bool = False, dpi: int = 80) -> None:
        self.core = core
        self.human = human
        self.dpi = dpi
        self._fig: Any = None
        self._ax: Any = None
        self._trails: list[NDArray[np.float64]] = []

    def reset(self) -> None:
        self._trails = []
        self.note()

    def note(self) -> None:
        """Add the UAVs' positions of the open step to the trails (once per step)."""
        m = self.core.live
        if not self._trails or m.step + 1 > len(self._trails):
            self._trails.append(m.world.uav_poses[:, :2].copy())

    def _figure(self) -> tuple[Any, Any]:
        if self._fig is None:
            if self.human:
                import matplotlib.pyplot as plt

                self._fig, self._ax = plt.subplots(figsize=(5, 5), dpi=self.dpi)
            else:
                from matplotlib.backends.backend_agg import FigureCanvasAgg
                from matplotlib.figure import Figure

                self._fig = Figure(figsize=(5, 5), dpi=self.dpi)
                FigureCanvasAgg(self._fig)
                self._ax = self._fig.add_subplot()
        return self._fig, self._ax

    def draw(self) -> NDArray[np.uint8] | None:
        from crsaet.viz.env_frame import draw_frame

        m = self.core.live
        w, sc = m.world, self.core.scenario
        self.note()
        fig, ax = self._figure()
        act = w.uav_active
        shown = m.beliefs.prob[act].max(axis=0) if act.any() else m.beliefs.prob.max(axis=0)
        draw_frame(
            ax,
            shown,
            sc.grid.shape,
            sc.area.size,
            np.array(self._trails),
            act,
            sc.uav.sensor_radius,
            w.zone_centers,
            w.zone_radius,
            w.targets.position,
            w.targets.active,
            w.detected,
            f"{sc.name}  step {m.step}  found {int(w.detected.sum())}/{sc.n_targets}",
        )
        if self.human:
            import matplotlib.pyplot as plt

            fig.canvas.draw_idle()
            plt.pause(0.001)
            return None
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[..., :3])

    def close(self) -> None:
        if self._fig is not None and self.human:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
        self._fig = None
        self._ax = None


class RenderedEpisode:
    """What both environments share on top of their :class:`SearchCore`: rendering, closing
    and the episode's metrics (a mixin; the env sets ``core``, ``render_mode`` and
    ``_renderer = None``)."""

    core: SearchCore
    render_mode: str | None
    _renderer: Renderer | None

    def render(self) -> NDArray[np.uint8] | None:
        """An RGB frame (``rgb_array``), or a matplotlib window (``human``)."""
        if self.render_mode is None:
            return None
        return self._rendering().draw()

    def _rendering(self) -> Renderer:
        if self._renderer is None:
            self._renderer = Renderer(self.core, human=self.render_mode == "human")
        return self._renderer

    def _note_trails(self, reset: bool = False) -> None:
        """With a render mode, the trails follow every step, rendered or not (called by
        the env's reset and step; matplotlib is only imported by a frame)."""
        if self.render_mode is not None:
            r = self._rendering()
            if reset:
                r.reset()
            else:
                r.note()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    @property
    def mission_result(self) -> Any:
        """The episode's metrics, as ``crsaet run`` writes them to ``result.json``."""
        return self.core.result()
