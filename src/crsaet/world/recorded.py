"""Recorded trajectories: loaders for the Stanford Drone Dataset (SDD) and plain CSV files.

A :class:`RecordedTrack` is one agent's path in metres and seconds, in a right-handed frame
(x right, y up). Two formats are read:

* SDD annotations (``annotations.txt``; one line per agent and frame:
  ``track_id xmin ymin xmax ymax frame lost occluded generated "label"``, pixels, 30 frames
  per second). A position is the centre of the box; frames with ``lost = 1`` are dropped;
  pixels become metres with the video's scale (metres per pixel, from the dataset's
  ``estimated_scales.yaml`` or given), and the image's downward y axis is flipped.
* CSV ``t, id, x, y`` (seconds, any id, metres), with or without that header line.

The dataset itself is not part of crs-aet (licence CC BY-NC-SA 3.0): point ``source`` at a
copy obtained from its authors (docs/prediction.md).

Example:
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp(); f = os.path.join(d, "tracks.csv")
    >>> _ = open(f, "w").write("t,id,x,y\\n0,7,0,0\\n1,7,1.5,0\\n2,7,3,0\\n")
    >>> [(t.name, t.duration, t.mean_speed) for t in load_csv(f)]
    [('tracks.csv#7', 2.0, 1.5)]
"""

from __future__ import annotations

import csv
import functools
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from crsaet.errors import ScenarioError

SDD_FPS = 30.0
"""Frames per second of the SDD videos."""
SDD_ROOT_ENV = "CRSAET_SDD_ROOT"
"""Environment variable naming a local copy of the SDD (its root folder)."""


@dataclass(frozen=True)
class RecordedTrack:
    """One recorded path: ``t`` [s] strictly increasing, ``xy`` [m] ``(n, 2)``."""

    name: str
    t: NDArray[np.float64]
    xy: NDArray[np.float64]
    label: str = ""

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def mean_speed(self) -> float:
        """Path length over duration [m/s]."""
        if self.duration <= 0.0:
            return 0.0
        return float(np.sum(np.hypot(*np.diff(self.xy, axis=0).T)) / self.duration)

    def at(self, times: NDArray[np.float64]) -> NDArray[np.float64]:
        """Positions at ``times`` [s] (linear interpolation; times inside the track)."""
        return np.stack(
            [np.interp(times, self.t, self.xy[:, 0]), np.interp(times, self.t, self.xy[:, 1])], 1
        )


def resolve_source(source: str | Path) -> Path:
    """``source`` with ``$VARS`` and ``~`` expanded; a clear error when it does not exist."""
    raw = str(source)
    expanded = os.path.expanduser(os.path.expandvars(raw))
    if "$" in expanded:
        raise ScenarioError(
            f"target_model.replay.source {raw!r}: the variable in it is not set "
            f"(set {SDD_ROOT_ENV} to the folder of your SDD copy, or give a path)"
        )
    path = Path(expanded)
    if not path.exists():
        raise ScenarioError(
            f"target_model.replay.source {raw!r}: no such file or folder ({path}); "
            "the Stanford Drone Dataset is not shipped with crs-aet, see docs/prediction.md"
        )
    return path


def read_sdd_scales(path: str | Path) -> dict[tuple[str, str], float]:
    """``{(scene, video): metres per pixel}`` from an SDD ``estimated_scales.yaml``.

    The file is three levels of ``key:`` lines (scene, video, then ``scale:`` and
    ``certainty:``); this reads exactly that layout.
    """
    scales: dict[tuple[str, str], float] = {}
    scene = video = None
    text = Path(path).read_text(encoding="utf-8")
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        indent = len(line) - len(line.lstrip())
        key, _, value = line.strip().partition(":")
        value = value.strip()
        if indent == 0:
            scene, video = key, None
        elif not value:
            video = key
        elif key == "scale":
            if scene is None or video is None:
                raise ScenarioError(f"{path}:{n}: 'scale' outside a scene/video entry")
            try:
                scales[(scene, video)] = float(value)
            except ValueError:
                raise ScenarioError(f"{path}:{n}: scale {value!r} is not a number") from None
    return scales


_SDD_LINE = re.compile(
    r'^\s*(\d+)\s+(-?\d+)\s+(-?\d+)\s+(-?\d+)\s+(-?\d+)\s+(\d+)\s+([01])\s+([01])\s+([01])\s+"([^"]*)"\s*$'
)


def load_sdd_file(path: str | Path, pixel_scale: float) -> list[RecordedTrack]:
    """Every track of one SDD ``annotations.txt`` [m, s] (lost frames dropped)."""
    p = Path(path)
    rows: list[tuple[int, float, float, int]] = []
    labels: dict[int, str] = {}
    with p.open(encoding="utf-8") as fh:
        for n, line in enumerate(fh, 1):
            if not line.strip():
                continue
            m = _SDD_LINE.match(line)
            if m is None:
                raise ScenarioError(
                    f"{p}:{n}: not an SDD annotation line (expected 'track_id xmin ymin xmax "
                    f'ymax frame lost occluded generated "label"\'): {line.strip()[:80]!r}'
                )
            if m.group(7) == "1":
                continue
            tid = int(m.group(1))
            xmin, ymin, xmax, ymax = (int(m.group(i)) for i in range(2, 6))
            rows.append((tid, 0.5 * (xmin + xmax), 0.5 * (ymin + ymax), int(m.group(6))))
            labels.setdefault(tid, m.group(10))
    if not rows:
        raise ScenarioError(f"{p}: holds no visible annotation (every line lost or empty file)")
    a = np.asarray(rows, dtype=np.float64)
    out = []
    for tid in np.unique(a[:, 0]).astype(int):
        r = a[a[:, 0] == tid]
        r = r[np.argsort(r[:, 3], kind="stable")]
        keep = np.concatenate([[True], np.diff(r[:, 3]) > 0])
        r = r[keep]
        if r.shape[0] < 2:
            continue
        xy = np.stack([r[:, 1], -r[:, 2]], 1) * pixel_scale
        out.append(
            RecordedTrack(
                f"{p.parent.parent.name}/{p.parent.name}#{tid}", r[:, 3] / SDD_FPS, xy, labels[tid]
            )
        )
    return out


def load_csv(path: str | Path) -> list[RecordedTrack]:
    """Every track of a CSV file ``t, id, x, y`` [s, -, m, m] (a header line is optional)."""
    p = Path(path)
    per: dict[str, list[tuple[float, float, float]]] = {}
    with p.open(encoding="utf-8", newline="") as fh:
        for n, row in enumerate(csv.reader(fh), 1):
            if not row or all(not c.strip() for c in row):
                continue
            if n == 1 and [c.strip().lower() for c in row] == ["t", "id", "x", "y"]:
                continue
            if len(row) != 4:
                raise ScenarioError(f"{p}:{n}: expected 4 columns t, id, x, y, found {len(row)}")
            try:
                t, x, y = float(row[0]), float(row[2]), float(row[3])
            except ValueError:
                raise ScenarioError(
                    f"{p}:{n}: t, x and y must be numbers: {','.join(row)!r}"
                ) from None
            if not all(math.isfinite(v) for v in (t, x, y)):
                raise ScenarioError(f"{p}:{n}: t, x and y must be finite: {','.join(row)!r}")
            per.setdefault(row[1].strip(), []).append((t, x, y))
    if not per:
        raise ScenarioError(f"{p}: holds no track (expected lines t, id, x, y)")
    out = []
    for tid, pts in per.items():
        a = np.asarray(sorted(pts), dtype=np.float64)
        if np.any(np.diff(a[:, 0]) == 0.0):
            raise ScenarioError(f"{p}: track {tid!r} has two positions at the same time")
        if a.shape[0] >= 2:
            out.append(RecordedTrack(f"{p.name}#{tid}", a[:, 0], a[:, 1:3]))
    return out


def sdd_files(root: Path) -> list[Path]:
    """The ``<scene>/<video>/annotations.txt`` files under an SDD root, sorted."""
    return sorted(root.glob("*/*/annotations.txt"))


@functools.lru_cache(maxsize=8)
def _load_cached(
    path: str, fmt: str, pixel_scale: float | None, mtime: float
) -> tuple[RecordedTrack, ...]:
    p = Path(path)
    if fmt == "csv":
        if p.is_dir():
            raise ScenarioError(f"target_model.replay.source {p}: a CSV source must be a file")
        return tuple(load_csv(p))
    files = [p] if p.is_file() else sdd_files(p)
    if not files:
        raise ScenarioError(
            f"target_model.replay.source {p}: no <scene>/<video>/annotations.txt under it "
            "(is it the root of an SDD copy?)"
        )
    tracks: list[RecordedTrack] = []
    for f in files:
        scale = pixel_scale
        if scale is None:
            yaml = next(
                (
                    d / "estimated_scales.yaml"
                    for d in (f.parents[2], f.parents[1], f.parent)
                    if (d / "estimated_scales.yaml").exists()
                ),
                None,
            )
            if yaml is None:
                raise ScenarioError(
                    f"{f}: no estimated_scales.yaml beside the SDD root to give metres per "
                    "pixel; set target_model.replay.pixel_scale"
                )
            key = (f.parent.parent.name, f.parent.name)
            scales = read_sdd_scales(yaml)
            if key not in scales:
                raise ScenarioError(
                    f"{yaml}: no scale for {key[0]}/{key[1]}; set target_model.replay.pixel_scale"
                )
            scale = scales[key]
        tracks.extend(load_sdd_file(f, scale))
    return tuple(tracks)


def load_tracks(
    source: str | Path, fmt: str = "sdd", pixel_scale: float | None = None
) -> tuple[RecordedTrack, ...]:
    """Every track of a source (file or SDD root), loaded once per process and file version."""
    p = resolve_source(source)
    return _load_cached(str(p.resolve()), str(fmt), pixel_scale, p.stat().st_mtime)


__all__ = [
    "SDD_FPS",
    "SDD_ROOT_ENV",
    "RecordedTrack",
    "load_csv",
    "load_sdd_file",
    "load_tracks",
    "read_sdd_scales",
    "resolve_source",
    "sdd_files",
]
