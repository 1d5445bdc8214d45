"""Test configuration: property tests are derandomised under CI so a run is reproducible."""

from __future__ import annotations

import os
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


def crsaet_command() -> list[str]:
    """The installed ``crsaet`` entry point (``python -m crsaet.cli`` when not on PATH)."""
    import shutil
    import sys

    exe = shutil.which("crsaet")
    return [exe] if exe else [sys.executable, "-m", "crsaet.cli"]


@pytest.fixture(scope="session")
def mission_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One real run folder: scenario1, crs-aet+, seed 0, maps recorded every step."""
    out = tmp_path_factory.mktemp("runs") / "scenario1"
    r = subprocess.run(
        [
            *crsaet_command(),
            "run",
            "scenario1",
            "--seed",
            "0",
            "--max-steps",
            "40",
            "--record-maps",
            "1",
            "--no-plot",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture(scope="session")
def crsaet_cmd() -> list[str]:
    return crsaet_command()


def write_sdd_root(root: Path, videos: int = 2, tracks: int = 6, seconds: float = 20.0) -> Path:
    """A small copy of the SDD layout, written here: ``<scene>/<video>/annotations.txt`` with
    curved walks (pixels, 30 frames per second, every third frame, some frames lost) and an
    ``estimated_scales.yaml``."""
    import math

    scales = []
    for v in range(videos):
        scene, video = f"scene{v}", f"video{v}"
        d = root / scene / video
        d.mkdir(parents=True, exist_ok=True)
        lines = []
        for i in range(tracks):
            for frame in range(0, int(seconds * 30) + 1, 3):
                t = frame / 30.0
                x = 100 + 30 * t + 40 * math.sin(t / (2 + i))
                y = 200 + 25 * i * math.cos(t / 4) + 10 * t
                lost = 1 if frame % 90 == 45 else 0
                lines.append(
                    f"{i} {x - 10:.0f} {y - 15:.0f} {x + 10:.0f} {y + 15:.0f} {frame} {lost} 0 0 "
                    f'"Pedestrian"'
                )
        (d / "annotations.txt").write_text("\n".join(lines) + "\n")
        scales.append(f"{scene}:\n   {video}:\n      scale: 0.04\n      certainty: 1.0\n")
    (root / "estimated_scales.yaml").write_text("\n".join(scales))
    return root


@pytest.fixture
def sdd_root(tmp_path: Path) -> Path:
    """A small SDD-format root written by the test (the dataset itself is not used)."""
    return write_sdd_root(tmp_path / "sdd")


@pytest.fixture(params=[1, 2, 3], ids=lambda n: f"{n}-threads")
def threads(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> Iterator[int]:
    """The kernels' batches and DC-RTO's swarms split over 1, 2 or 3 threads, whatever
    their size (:mod:`crsaet.parallel`)."""
    from crsaet import parallel
    from crsaet.planning import pso

    monkeypatch.setattr(parallel, "MIN_CELLS", 0)
    monkeypatch.setattr(pso, "SWARM_WORK", 0)
    parallel.set_threads(int(request.param))
    yield int(request.param)
    parallel.set_threads(None)


Check = Callable[[Callable[[], object], Path], None]


@pytest.fixture
def stop_each_write(monkeypatch: pytest.MonkeyPatch) -> Check:
    """``check(write, folder)``: run ``write`` once per file of ``folder``, stopping it
    (``KeyboardInterrupt``) as that file's hidden copy, half written, is renamed into place;
    after each stop the folder must be as it was (every earlier file whole, no partial
    file). A file written without :func:`crsaet.outputs.replaced` is never stopped, and
    fails the check."""
    real = os.replace

    def check(write: Callable[[], object], folder: Path) -> None:
        before = {p.name: p.read_bytes() for p in folder.iterdir()}
        assert before, f"{folder} holds no file to check"
        for name in sorted(before):
            stopped: list[str] = []

            def stop(
                src: str | Path, dst: str | Path, name: str = name, stopped: list[str] = stopped
            ) -> None:
                if Path(dst).name != name:
                    real(src, dst)
                    return
                data = Path(src).read_bytes()
                Path(src).write_bytes(data[: len(data) // 2])
                stopped.append(name)
                raise KeyboardInterrupt

            monkeypatch.setattr(os, "replace", stop)
            try:
                write()
            except KeyboardInterrupt:
                pass
            finally:
                monkeypatch.setattr(os, "replace", real)
            assert stopped, f"{name} is not written through crsaet.outputs.replaced"
            assert {p.name: p.read_bytes() for p in folder.iterdir()} == before, name

    return check
