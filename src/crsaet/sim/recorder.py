"""Per-step recording of a mission: poses, paths, detections, assignments, map snapshots.

Written to ``trajectory.npz`` by :meth:`Recorder.save`; read back with :func:`load_trajectory`.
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
        return out

    def save(self, path: Path) -> None:
        np.savez_compressed(path, **self.arrays())  # type: ignore[arg-type]


def load_trajectory(path: str | Path) -> dict[str, NDArray[np.generic]]:
    """Read a ``trajectory.npz`` written by :meth:`Recorder.save`."""
    with np.load(path) as data:
        return {k: data[k] for k in data.files}
