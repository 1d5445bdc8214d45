"""`crsaet export` through the installed entry point: files written, clear user errors."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest


def _run(cmd: list[str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize(
    ("fmt", "expected"),
    [
        ("waypoints", "uav1.waypoints"),
        ("qgc", "uav1.plan"),
        ("geojson", "mission.geojson"),
        ("kml", "mission.kml"),
    ],
)
def test_export_formats(
    crsaet_cmd: list[str], mission_run: Path, tmp_path: Path, fmt: str, expected: str
) -> None:
    out = tmp_path / fmt
    r = _run(
        crsaet_cmd,
        "export",
        str(mission_run),
        "--format",
        fmt,
        "--out",
        str(out),
        "--origin",
        "47.3977,8.5456",
        "--altitude",
        "110",
    )
    assert r.returncode == 0, r.stderr
    assert (out / expected).is_file()
    if fmt == "qgc":
        plan = json.loads((out / expected).read_text())
        assert plan["mission"]["items"][0]["Altitude"] == 110.0


def test_export_uses_the_scenario_geo_table(
    crsaet_cmd: list[str], mission_run: Path, tmp_path: Path
) -> None:
    run = tmp_path / "placed"
    shutil.copytree(mission_run, run)
    toml = run / "scenario.toml"
    toml.write_text(toml.read_text() + "\n[geo]\norigin = [-33.8688, 151.2093]\n")
    r = _run(crsaet_cmd, "export", str(run), "--format", "qgc", "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    plan = json.loads((tmp_path / "o" / "uav1.plan").read_text())
    lat, lon = plan["mission"]["plannedHomePosition"][:2]
    assert lat == pytest.approx(-33.8688, abs=0.01) and lon == pytest.approx(151.2093, abs=0.01)


def _error(r: subprocess.CompletedProcess[str]) -> str:
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert lines and lines[0].startswith("error:")
    return r.stderr


def test_export_errors(crsaet_cmd: list[str], mission_run: Path, tmp_path: Path) -> None:
    out = str(tmp_path / "o")
    msg = _error(_run(crsaet_cmd, "export", str(mission_run), "--format", "kml", "--out", out))
    assert "--origin" in msg and "geo" in msg
    msg = _error(
        _run(crsaet_cmd, "export", str(tmp_path / "none"), "--format", "kml", "--out", out)
    )
    assert "no such run folder" in msg
    empty = tmp_path / "empty"
    empty.mkdir()
    msg = _error(_run(crsaet_cmd, "export", str(empty), "--format", "kml", "--out", out))
    assert "trajectory.npz" in msg
    for bad in ("47.1", "north,east", "91,0", "0,-181"):
        msg = _error(
            _run(
                crsaet_cmd,
                "export",
                str(mission_run),
                "--format",
                "kml",
                "--out",
                out,
                "--origin",
                bad,
            )
        )
        assert "--origin" in msg
    blocker = tmp_path / "file"
    blocker.write_text("x")
    msg = _error(
        _run(
            crsaet_cmd,
            "export",
            str(mission_run),
            "--format",
            "kml",
            "--out",
            str(blocker),
            "--origin",
            "1,1",
        )
    )
    assert "--out" in msg
    msg = _error(
        _run(
            crsaet_cmd,
            "export",
            str(mission_run),
            "--format",
            "kml",
            "--out",
            out,
            "--origin",
            "1,1",
            "--start-time",
            "yesterday",
        )
    )
    assert "--start-time" in msg
