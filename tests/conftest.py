"""Test configuration: property tests are derandomised under CI so a run is reproducible."""

from __future__ import annotations

import os
import subprocess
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
