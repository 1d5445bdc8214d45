"""Replayed target motion: targets that follow recorded trajectories (``target_model.replay``).

Mapping a recorded track onto a scenario (docs/prediction.md, "Replayed target motion"):

* **time**: one scenario step is ``time_scale * step_seconds`` recorded seconds; the track is
  linearly interpolated at those instants from a start drawn by the seed;
* **space**: the segment's per-step displacements are laid from the target's configured
  position; with ``preserve_speed`` off they are multiplied by one factor per segment so
  that the mean step length is ``speed * step_seconds`` (the shape is kept, the speed is the
  target's); with it on the recorded metres are kept;
* **segments**: the tracks long enough for ``min(max_steps, 20)`` steps and moving at
  ``min_speed`` or more are shuffled by ``seed``; target j takes the (index + j)-th (tracks
  are reused, cyclically, only past the last one); a segment lasts up to ``max_steps`` steps,
  after which the target continues with the SPEC §3 random walk;
* **evasion** (``evade``): a step on which UAVs are within R_t is the Eq. 6 move, as for the
  simulated targets; the replay goes on from wherever the target then is;
* **border**: a replayed step across the border is clipped to it (the target slides).

Every random draw of the SPEC model is still made (one normal per target per step), so the
target stream stays aligned with unreplayed runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crsaet.config import ReplayConfig, Scenario, TargetModelConfig
from crsaet.errors import ScenarioError
from crsaet.world.recorded import RecordedTrack, load_tracks
from crsaet.world.targets import TargetState, step_targets

MIN_SEGMENT_STEPS = 20
"""A track must last this many steps (or the whole mission, if shorter) to be replayed."""


@dataclass(frozen=True)
class Segment:
    """One target's replayed steps: ``displacements`` ``(n, 2)`` [m per step]."""

    track: str
    start: float
    """Recorded time [s] of the segment's first position."""
    displacements: NDArray[np.float64]
    scale: float
    """Spatial factor applied to the recorded metres."""

    @property
    def steps(self) -> int:
        return int(self.displacements.shape[0])

    def extent(self) -> NDArray[np.float64]:
        """Width and height [m] of the replayed path's bounding box."""
        path = np.vstack([np.zeros((1, 2)), np.cumsum(self.displacements, axis=0)])
        return np.asarray(path.max(axis=0) - path.min(axis=0))


def segment_of(
    track: RecordedTrack, start: float, steps: int, step_recorded: float, scale: float
) -> Segment:
    """The ``steps`` displacements of ``track`` from ``start``, one per ``step_recorded`` s."""
    times = np.asarray(start + step_recorded * np.arange(steps + 1), dtype=np.float64)
    disp = np.diff(track.at(times), axis=0) * scale
    return Segment(track.name, float(start), disp, float(scale))


def choose_segments(
    tracks: tuple[RecordedTrack, ...] | list[RecordedTrack],
    n: int,
    config: ReplayConfig,
    steps: int,
    step_seconds: float,
    speeds: list[float],
) -> list[Segment]:
    """``n`` segments drawn by ``config.seed`` (target j gets the j-th); see the module doc."""
    dt = config.time_scale * step_seconds
    need = min(steps, MIN_SEGMENT_STEPS)
    eligible = [
        tr
        for tr in tracks
        if math.floor(tr.duration / dt + 1e-9) >= need and tr.mean_speed >= config.min_speed
    ]
    if not eligible:
        longest = max((tr.duration for tr in tracks), default=0.0)
        raise ScenarioError(
            f"target_model.replay: no track of {config.source!r} lasts {need} steps of "
            f"{dt:g} recorded s ({need * dt:g} s) while moving at >= {config.min_speed:g} m/s "
            f"(longest track {longest:g} s); lower target_model.replay.time_scale"
        )
    rng = np.random.default_rng(config.seed)
    order = rng.permutation(len(eligible))
    out = []
    for j in range(n):
        tr = eligible[int(order[(config.index + j) % len(eligible)])]
        k = min(steps, math.floor(tr.duration / dt + 1e-9))
        start = float(tr.t[0] + rng.uniform(0.0, max(tr.duration - k * dt, 0.0)))
        raw = segment_of(tr, start, k, dt, 1.0)
        if config.preserve_speed:
            seg = raw
        else:
            mean_step = float(np.mean(np.hypot(*raw.displacements.T)))
            factor = speeds[j] * step_seconds / mean_step if mean_step > 0.0 else 1.0
            seg = Segment(raw.track, raw.start, raw.displacements * factor, factor)
        out.append(seg)
    return out


def scenario_segments(scenario: Scenario) -> list[Segment]:
    """The segments of every target of a scenario whose ``target_model.replay`` is set.

    Raises:
        ScenarioError: the source is missing or does not parse, no track is long enough,
            or a segment's path is larger than the area.
    """
    cfg = scenario.target_model.replay
    if cfg is None:
        raise ScenarioError("target_model.replay is not set")
    tracks = load_tracks(cfg.source, cfg.format, cfg.pixel_scale)
    segs = choose_segments(
        tracks,
        scenario.n_targets,
        cfg,
        scenario.max_steps,
        scenario.step_seconds,
        [t.speed for t in scenario.targets],
    )
    size = np.asarray(scenario.area.size)
    for j, seg in enumerate(segs):
        ext = seg.extent()
        if np.any(ext > size):
            raise ScenarioError(
                f"target_model.replay: target {j} replays {seg.track} over "
                f"{ext[0]:.0f} x {ext[1]:.0f} m, larger than the area "
                f"{size[0]:g} x {size[1]:g} m; lower the speed, time_scale or max_steps"
            )
    return segs


def step_replayed(
    state: TargetState,
    uav_xy: NDArray[np.float64],
    model: TargetModelConfig,
    segments: list[Segment],
    counters: NDArray[np.int64],
    sensor_radius: float,
    step_seconds: float,
    size: tuple[float, float],
    rng: np.random.Generator,
) -> tuple[TargetState, NDArray[np.bool_]]:
    """One step of replayed targets; ``counters`` (steps replayed so far) is advanced in place.

    The SPEC step (:func:`~crsaet.world.targets.step_targets`) is taken first, so evasion and
    the random draws are the simulated targets' own; a moving target that did not evade and
    has replayed steps left then takes its next recorded displacement instead of the walk.
    """
    old = state.position.copy()
    new, evading = step_targets(state, uav_xy, model, sensor_radius, step_seconds, size, rng)
    moving = state.active & (state.speed > 0.0)
    for j in np.flatnonzero(moving & ~evading):
        k = int(counters[j])
        if k >= segments[j].steps:
            continue
        d = segments[j].displacements[k]
        new.position[j] = np.clip(old[j] + d, 0.0, np.asarray(size))
        if float(np.hypot(d[0], d[1])) > 0.0:
            new.heading[j] = math.atan2(d[1], d[0])
    counters[moving] += 1
    return new, evading


__all__ = [
    "MIN_SEGMENT_STEPS",
    "Segment",
    "choose_segments",
    "scenario_segments",
    "segment_of",
    "step_replayed",
]
