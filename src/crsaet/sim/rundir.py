"""A finished run folder (``crsaet run --out DIR``) read back for export and animation.

A run folder holds ``result.json`` (the metrics), ``trajectory.npz`` (the per-step record of
:class:`~crsaet.sim.recorder.Recorder`) and ``scenario.toml`` (the scenario as run). Folders
written before ``scenario.toml`` existed are read through the built-in scenario named in
``result.json``, accepted only when its content hash matches the run's.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.config import Scenario
from crsaet.errors import CrsAetError, ExportError


@dataclass(frozen=True)
class Track:
    """One vehicle's flown path, sampled."""

    xy: NDArray[np.float64]
    """Positions ``(n, 2)`` [m]."""
    heading: NDArray[np.float64]
    """Headings ``(n,)`` [rad], counter-clockwise from +x (NaN where unknown)."""
    t: NDArray[np.float64]
    """Mission time ``(n,)`` [s] of each sample."""


@dataclass(frozen=True)
class Detection:
    """A target's first detection."""

    target: int
    """0-based target index."""
    step: int
    """Steps flown at the detection (the paper's count)."""
    xy: NDArray[np.float64]
    """The target's position [m] at the end of that step."""


@dataclass
class RunData:
    """Scenario, record and metrics of one run folder."""

    path: Path
    scenario: Scenario
    traj: dict[str, NDArray[Any]]
    result: dict[str, Any]

    @property
    def steps(self) -> int:
        """Steps simulated."""
        return int(self.traj["uav_poses"].shape[0] - 1)

    @property
    def n_uavs(self) -> int:
        return int(self.traj["uav_poses"].shape[1])

    def uav_track(self, i: int) -> Track:
        """UAV ``i``'s executed path over the steps it flew (every path sample once)."""
        ts = self.scenario.step_seconds
        poses = self.traj["uav_poses"]
        active = self.traj["uav_active"]
        paths = self.traj.get("uav_paths")
        if paths is None or paths.size == 0:
            xy = poses[:1, i, :2]
            return Track(xy, poses[:1, i, 2], np.zeros(1))
        n_samples = paths.shape[2] - 1
        chunks: list[NDArray[np.float64]] = [paths[0, i, :1]]
        times: list[NDArray[np.float64]] = [np.zeros(1)]
        for k in range(paths.shape[0]):
            if not active[k + 1, i]:
                break
            chunks.append(paths[k, i, 1:])
            times.append((k + np.arange(1, n_samples + 1) / n_samples) * ts)
        pts = np.concatenate(chunks)
        return Track(pts[:, :2].copy(), pts[:, 2].copy(), np.concatenate(times))

    def target_track(self, j: int) -> Track | None:
        """Target ``j``'s true positions at the step ends while it was active."""
        act = self.traj["target_active"][:, j]
        if not act.any():
            return None
        k = np.flatnonzero(act)
        xy = self.traj["target_positions"][k, j].astype(float)
        return Track(
            xy,
            np.full(k.size, np.nan),
            np.asarray(k * self.scenario.step_seconds, dtype=np.float64),
        )

    def detections(self) -> list[Detection]:
        """Every detected target with its detection step and position."""
        det = self.traj.get("detected")
        out: list[Detection] = []
        if det is None or det.size == 0:
            return out
        for j in range(det.shape[1]):
            hit = np.flatnonzero(det[:, j])
            if hit.size:
                k = int(hit[0])
                out.append(Detection(j, k + 1, self.traj["target_positions"][k + 1, j].copy()))
        return out


def load_run(run_dir: str | Path) -> RunData:
    """Read a run folder.

    Raises:
        ExportError: when the folder, its ``trajectory.npz`` or its scenario is missing or
            unreadable.
    """
    from crsaet.config import load_scenario
    from crsaet.sim.recorder import load_trajectory

    d = Path(run_dir)
    if not d.is_dir():
        raise ExportError(
            f"{d}: no such run folder; write one with `crsaet run SCENARIO --out DIR`"
        )
    tpath = d / "trajectory.npz"
    if not tpath.is_file():
        raise ExportError(
            f"{d}: no trajectory.npz in this folder; is it a folder written by `crsaet run`?"
        )
    try:
        traj = load_trajectory(tpath)
    except (OSError, ValueError) as exc:
        raise ExportError(f"{tpath}: not a readable trajectory file ({exc})") from None
    for key in ("uav_poses", "uav_active", "target_positions", "target_active"):
        if key not in traj:
            raise ExportError(f"{tpath}: not a trajectory record (no {key!r} array)")
    rpath = d / "result.json"
    result: dict[str, Any] = {}
    if rpath.is_file():
        try:
            result = json.loads(rpath.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ExportError(f"{rpath}: not valid JSON ({exc})") from None
    spath = d / "scenario.toml"
    scenario = load_scenario(spath) if spath.is_file() else _builtin_for(result, d)
    n_uav = traj["uav_poses"].shape[1]
    if n_uav != scenario.n_uavs or traj["target_positions"].shape[1] != scenario.n_targets:
        raise ExportError(
            f"{d}: trajectory.npz has {n_uav} UAVs and {traj['target_positions'].shape[1]} "
            f"targets but the scenario {scenario.name!r} has {scenario.n_uavs} and "
            f"{scenario.n_targets}"
        )
    return RunData(d, scenario, traj, result)


def _builtin_for(result: dict[str, Any], d: Path) -> Scenario:
    from crsaet.scenarios import resolve

    name = result.get("scenario")
    if not name:
        raise ExportError(
            f"{d}: no scenario.toml and no result.json naming the scenario; rerun "
            "`crsaet run`, which writes both"
        )
    try:
        scenario = resolve(str(name))
    except CrsAetError:
        raise ExportError(
            f"{d}: no scenario.toml, and {name!r} (from result.json) is not a built-in "
            "scenario; rerun `crsaet run`, which writes scenario.toml"
        ) from None
    want = result.get("config_hash")
    if want and scenario.config_hash() != want:
        raise ExportError(
            f"{d}: no scenario.toml, and the built-in {name!r} has changed since this run "
            f"(hash {scenario.config_hash()} != {want}); rerun `crsaet run`"
        )
    return scenario
