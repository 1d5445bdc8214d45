"""Per-step recording of a mission: poses, paths, detections, assignments, map snapshots.

Written to ``trajectory.npz`` by :meth:`Recorder.save`; read back with :func:`load_trajectory`.

Arrays (T = steps simulated, n UAVs, m targets, s + 1 path samples per step, M cells):
``uav_poses`` (T+1, n, 3), ``uav_active`` (T+1, n), ``target_positions`` (T+1, m, 2),
``target_active`` (T+1, m), ``uav_paths`` (T, n, s+1, 3), ``assignments`` (T, n),
``detected`` (T, m), ``prob_k{K}`` (n, M) float32 snapshots at the ``snapshot_steps``.

Per-step maps, on request (``map_every`` = N > 0, ``crsaet run --record-maps N``): every UAV's
probability map after steps N, 2N, ... and after the last step, as ``maps`` (F, n, M) uint8
with p quantised to ``round(255 p)`` (decode with :func:`decode_maps`; a resolution of
1/255, 0.004, is below what a picture shows and keeps a 300-step, 7-UAV, 10 000-cell record
at a few MB before compression) and ``map_steps`` (F,) the step after which each was taken.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray


@dataclass
class Recorder:
    """Accumulates what happened at each step."""

    snapshot_steps: tuple[int, ...] = (10, 30, 50)
    uav_poses: list[NDArray[np.float64]] = field(default_factory=list)
    uav_active: list[NDArray[np.bool_]] = field(default_factory=list)
    uav_paths: list[NDArray[np.float64]] = field(default_factory=list)
    target_positions: list[NDArray[np.float64]] = field(default_factory=list)
    target_active: list[NDArray[np.bool_]] = field(default_factory=list)
    assignments: list[NDArray[np.int64]] = field(default_factory=list)
    detected: list[NDArray[np.bool_]] = field(default_factory=list)
    snapshots: dict[int, NDArray[np.float32]] = field(default_factory=dict)
    map_every: int = 0
    """Record every UAV's map each ``map_every`` steps (0: never)."""
    maps: list[NDArray[np.uint8]] = field(default_factory=list)
    map_steps: list[int] = field(default_factory=list)
    _last_map: tuple[int, NDArray[np.uint8]] | None = None

    def start(
        self,
        uav_poses: NDArray[np.float64],
        uav_active: NDArray[np.bool_],
        target_positions: NDArray[np.float64],
        target_active: NDArray[np.bool_],
    ) -> None:
        """Record the initial state (index 0 of the pose arrays)."""
        self.uav_poses.append(uav_poses.copy())
        self.uav_active.append(uav_active.copy())
        self.target_positions.append(target_positions.copy())
        self.target_active.append(target_active.copy())

    def step(
        self,
        k: int,
        uav_poses: NDArray[np.float64],
        uav_active: NDArray[np.bool_],
        uav_paths: NDArray[np.float64],
        target_positions: NDArray[np.float64],
        target_active: NDArray[np.bool_],
        assignment: NDArray[np.int64],
        detected: NDArray[np.bool_],
        prob: NDArray[np.float64],
    ) -> None:
        """Record the state at the end of step ``k``."""
        self.uav_poses.append(uav_poses.copy())
        self.uav_active.append(uav_active.copy())
        self.uav_paths.append(uav_paths.copy())
        self.target_positions.append(target_positions.copy())
        self.target_active.append(target_active.copy())
        self.assignments.append(assignment.copy())
        self.detected.append(detected.copy())
        if k + 1 in self.snapshot_steps:
            self.snapshots[k + 1] = prob.astype(np.float32)
        if self.map_every > 0:
            q = quantise_maps(prob)
            self._last_map = (k + 1, q)
            if (k + 1) % self.map_every == 0:
                self.maps.append(q)
                self.map_steps.append(k + 1)

    def arrays(self) -> dict[str, NDArray[np.generic]]:
        """All records as arrays (steps first)."""
        out: dict[str, NDArray[np.generic]] = {
            "uav_poses": np.array(self.uav_poses),
            "uav_active": np.array(self.uav_active),
            "target_positions": np.array(self.target_positions),
            "target_active": np.array(self.target_active),
        }
        if self.uav_paths:
            out["uav_paths"] = np.array(self.uav_paths)
            out["assignments"] = np.array(self.assignments)
            out["detected"] = np.array(self.detected)
        for k, m in self.snapshots.items():
            out[f"prob_k{k}"] = m
        if self.map_every > 0 and self._last_map is not None:
            maps, steps = list(self.maps), list(self.map_steps)
            if not steps or steps[-1] != self._last_map[0]:
                steps.append(self._last_map[0])
                maps.append(self._last_map[1])
            out["maps"] = np.array(maps, dtype=np.uint8)
            out["map_steps"] = np.array(steps, dtype=np.int64)
        return out

    def save(self, path: Path) -> None:
        np.savez_compressed(path, **self.arrays())  # type: ignore[arg-type]


def quantise_maps(prob: NDArray[np.floating]) -> NDArray[np.uint8]:
    """Probabilities in [0, 1] -> uint8 ``round(255 p)``."""
    return np.asarray(np.rint(np.clip(prob, 0.0, 1.0) * 255.0), dtype=np.uint8)


def decode_maps(maps: NDArray[np.uint8]) -> NDArray[np.float64]:
    """uint8 maps of :func:`quantise_maps` -> probabilities (error at most 1/510)."""
    return np.asarray(maps, dtype=np.float64) / 255.0


def load_trajectory(path: str | Path) -> dict[str, NDArray[np.generic]]:
    """Read a ``trajectory.npz`` written by :meth:`Recorder.save`."""
    with np.load(path) as data:
        return {k: data[k] for k in data.files}
