"""Mission metrics (SPEC §8) and the result object of one run.

Definitions:
- ``detection_steps[j]``: the number of steps flown when target j was first detected, i.e.
  ``k + 1`` for a detection at the end of step k (0-based); the paper's "Steps" count.
- ``steps_to_all``: the largest detection step when every target was detected, else None.
- ``coverage_curve[k]``: fraction of cells that have been inside some active UAV's
  footprint by the end of step k; ``coverage_final`` its last value.
- ``detected_curve[k]``: number of targets detected by the end of step k.
- ``step_time_ms``: wall time of the decision (prediction + allocation + planning) per step.
- ``min_separation_m``: the smallest distance between two active UAVs over the mission,
  over the executed paths sampled every 7.8 m of flight (16 pieces per step, not only the
  step ends).
- ``separation_violations``: instants below D_safe: (pair of active UAVs, path sample)
  pairs closer than D_safe, over the samples 1..16 of every step (each instant once).
- ``separation_unsafe_steps``: (UAV, step) pairs where the separation guarantee found no
  plan proven clear, or flew one its neighbours do not know (its assumptions were broken);
  ``separation_interventions``: (UAV, step) pairs where it replaced the planner's preferred
  command.
- ``nfz_entries``: (UAV, step) pairs whose executed path entered a zone's radius R_w.
- ``unsafe_steps``: (UAV, step) pairs where the planner found no safe candidate.
- ``path_length_m``: distance flown by each UAV while active.
- ``assignment_conflicts``: summed over steps; see ``crsaet.allocation.conflicts``.
- ``unread_detections``: detections credited at a step at which no active UAV read the
  target's cell (SPEC §8 counts a map holding p >= delta_p in that cell, read or not: a cell
  raised by prediction or left high by false alarms "detects" a target that walks into it).
- ``first_read_steps[j]``: the number of steps flown when target j's cell was first inside
  an active UAV's footprint (read, whatever the reading), in the convention of
  ``detection_steps``; None if it never was. Under SPEC §8 a target may be detected before
  its cell is read (then it is read later, or never). ``max(min(first read, detection))``
  over targets is the figure to set beside ``crsaet bound``, the time to bring every
  target inside a footprint.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray


def time_summary(times_ms: list[float]) -> dict[str, float]:
    """Mean, median and 95th percentile [ms] of per-step decision times."""
    if not times_ms:
        return {"mean": 0.0, "median": 0.0, "p95": 0.0}
    t = np.asarray(times_ms)
    return {
        "mean": float(t.mean()),
        "median": float(np.median(t)),
        "p95": float(np.percentile(t, 95)),
    }


@lru_cache(maxsize=64)
def pair_indices(n: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """``np.triu_indices(n, 1)``, built once per ``n`` (read-only arrays)."""
    iu, ju = np.triu_indices(n, 1)
    iu.flags.writeable = False
    ju.flags.writeable = False
    return iu, ju


@dataclass(frozen=True)
class StepSeparation:
    """The separation of one step's paths (:func:`separation_stats`)."""

    min_distance: float
    """The minimum over pairs and samples [m] (``inf`` with fewer than two UAVs)."""
    below: int
    """(pair, sample) instants closer than D_safe over samples 1..S (sample 0 is the
    previous step's last)."""
    closest: NDArray[np.float64]
    """``(n,)`` each UAV's smallest distance [m] to another over samples 0..S."""


def separation_stats(points: NDArray[np.float64], distance: float) -> StepSeparation:
    """Smallest pairwise distance [m], instants closer than ``distance``, closest per UAV.

    Args:
        points: ``(n, S + 1, 2)`` positions of n UAVs at matching sample times (one step,
            sample 0 the step's start).
        distance: D_safe [m].

    Example:
        >>> p = np.array([[[0.0, 0.0], [0.0, 0.0]], [[300.0, 0.0], [50.0, 0.0]]])
        >>> s = separation_stats(p, 100.0)
        >>> s.min_distance, s.below, s.closest.tolist()
        (50.0, 1, [50.0, 50.0])
    """
    n = points.shape[0]
    if n < 2:
        return StepSeparation(float("inf"), 0, np.full(n, np.inf))
    iu, ju = pair_indices(n)
    d = np.linalg.norm(points[iu] - points[ju], axis=-1)  # (pairs, S + 1)
    pair_min = d.min(axis=1)
    full = np.full((n, n), np.inf)
    full[iu, ju] = pair_min
    full[ju, iu] = pair_min
    return StepSeparation(float(d.min()), int(np.sum(d[:, 1:] < distance)), full.min(axis=1))


@dataclass
class MissionResult:
    """Everything ``result.json`` holds about one mission (timing fields marked)."""

    scenario: str
    method: str
    seed: int
    steps: int
    steps_to_all: int | None
    found_all: bool
    detection_steps: list[int | None]
    coverage_final: float
    coverage_curve: list[float]
    detected_curve: list[int]
    step_time_ms: dict[str, float]
    min_separation_m: float | None
    nfz_entries: int
    unsafe_steps: int
    path_length_m: list[float]
    assignment_conflicts: int
    reference: bool
    version: str
    config_hash: str
    method_config: dict[str, Any] = field(default_factory=dict)
    coverage_at: dict[str, float] = field(default_factory=dict)
    """Coverage at each UAV-failure step (key: step), as Table 6 reports."""
    separation_violations: int = 0
    separation_unsafe_steps: int = 0
    separation_interventions: int = 0
    unread_detections: int = 0
    """Detections credited while no active UAV read the target's cell at that step."""
    first_read_steps: list[int | None] = field(default_factory=list)
    """Per target: the step its cell was first inside a footprint (empty in older runs)."""

    TIMING_FIELDS = ("step_time_ms",)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def deterministic_dict(self) -> dict[str, Any]:
        """The result without its timing fields: equal for equal (scenario, method, seed)."""
        d = self.to_dict()
        for k in self.TIMING_FIELDS:
            d.pop(k, None)
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MissionResult:
        return cls(**data)


@dataclass
class MetricsAccumulator:
    """The running sums and curves of one mission, filled step by step by the engine.

    Attributes:
        times: decision time of each step [ms].
        coverage_curve: coverage fraction at the end of each step.
        detected_curve: targets detected by the end of each step.
        coverage_at: coverage at each UAV-failure step (key: step).
        nfz_entries, unsafe, conflicts: counts summed over steps.
        min_sep: smallest distance between two active UAVs so far [m] (+inf before any),
            on the continuous paths.
        separation_violations: (pair of active UAVs, path sample) instants closer than D_safe.
        separation_unsafe, gave_way: (UAV, step) pairs where the separation guarantee found
            no safe command, and where a UAV gave way to a higher-priority one.
        path_length: ``(n_uav,)`` distance flown by each UAV while active [m].
        unread_detections: detections of a target whose cell no UAV read at that step.
    """

    path_length: NDArray[np.float64]
    times: list[float] = field(default_factory=list)
    coverage_curve: list[float] = field(default_factory=list)
    detected_curve: list[int] = field(default_factory=list)
    coverage_at: dict[str, float] = field(default_factory=dict)
    nfz_entries: int = 0
    unsafe: int = 0
    conflicts: int = 0
    min_sep: float = float("inf")
    separation_violations: int = 0
    separation_unsafe: int = 0
    gave_way: int = 0
    unread_detections: int = 0

    @classmethod
    def start(cls, n_uavs: int) -> MetricsAccumulator:
        """Empty sums for a fleet of ``n_uavs``."""
        return cls(path_length=np.zeros(n_uavs))
