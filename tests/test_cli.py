"""The `crsaet` command: outputs, determinism of result.json, clear errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from crsaet.cli import parse_overrides
from crsaet.sim.methods import METHODS


def crsaet(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "crsaet.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_run_writes_result_trajectory_and_picture(tmp_path: Path) -> None:
    out = tmp_path / "s1"
    r = crsaet(
        "run",
        "scenario1",
        "--method",
        "sweep",
        "--seed",
        "0",
        "--out",
        str(out),
        "--max-steps",
        "25",
    )
    assert r.returncode == 0, r.stderr
    res = json.loads((out / "result.json").read_text())
    for key in (
        "scenario",
        "method",
        "seed",
        "steps",
        "steps_to_all",
        "found_all",
        "detection_steps",
        "coverage_final",
        "coverage_curve",
        "detected_curve",
        "step_time_ms",
        "min_separation_m",
        "nfz_entries",
        "path_length_m",
        "version",
        "config_hash",
    ):
        assert key in res
    assert res["steps"] == 25 and len(res["coverage_curve"]) == 25
    assert len(res["detection_steps"]) == 5 and len(res["path_length_m"]) == 7
    assert set(res["step_time_ms"]) == {"mean", "median", "p95"}
    assert (out / "trajectory.npz").stat().st_size > 0
    assert (out / "trajectories.png").read_bytes()[:4] == b"\x89PNG"
    assert "steps to all" in r.stdout
    again = tmp_path / "again"
    crsaet(
        "run",
        "scenario1",
        "--method",
        "sweep",
        "--seed",
        "0",
        "--out",
        str(again),
        "--max-steps",
        "25",
        "--no-plot",
    )
    res2 = json.loads((again / "result.json").read_text())
    res.pop("step_time_ms")
    res2.pop("step_time_ms")
    assert res == res2


def test_user_scenario_file_and_listing(tmp_path: Path) -> None:
    p = tmp_path / "mine.toml"
    p.write_text(
        "max_steps = 5\n[[uavs]]\nposition = [100.0, 100.0]\n"
        "[[targets]]\nposition = [3000.0, 1500.0]\n"
    )
    r = crsaet("run", str(p), "--method", "sweep", "--out", str(tmp_path / "o"), "--no-plot")
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "o" / "result.json").read_text())["scenario"] == "mine"
    r = crsaet("scenarios")
    assert r.returncode == 0 and "scenario3" in r.stdout and "multi-entry" in r.stdout
    # piped, at the default 80 columns: every method's name whole in the first column
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES")}
    r = subprocess.run(
        [sys.executable, "-m", "crsaet.cli", "methods"],
        capture_output=True, text=True, timeout=300, env=env,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    first = {line.split("│")[1].strip() for line in r.stdout.splitlines() if line.startswith("│")}
    names = {n.removesuffix(" (default)") for n in first}
    assert set(METHODS.names()) <= names, set(METHODS.names()) - names
    assert "…" not in r.stdout  # nothing cut off: long words fold onto the next line
    r = crsaet("validate", str(p))
    assert r.returncode == 0 and r.stdout.startswith("ok")


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        (
            "[[uavs]]\nposition = [1.0, 1.0]\nheadng = 0.0\n[[targets]]\nposition = [5.0, 5.0]\n",
            "uavs.0.headng: unknown key",
        ),
        (
            "[uav]\nsensor_radius = -1.0\n[[uavs]]\nposition = [1.0, 1.0]\n"
            "[[targets]]\nposition = [5.0, 5.0]\n",
            "uav.sensor_radius",
        ),
        (
            "[[uavs]]\nposition = [1.0, 1.0]\n[[targets]]\nposition = [9000.0, 5.0]\n",
            "outside the area",
        ),
    ],
)
def test_bad_scenarios_exit_nonzero_with_one_clear_message(
    tmp_path: Path, body: str, needle: str
) -> None:
    p = tmp_path / "bad.toml"
    p.write_text(body)
    for cmd in (["validate", str(p)], ["run", str(p), "--out", str(tmp_path / "o")]):
        r = crsaet(*cmd)
        assert r.returncode == 2
        assert needle in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o" / "result.json").exists()


def test_missing_file_and_unknown_method(tmp_path: Path) -> None:
    r = crsaet("validate", str(tmp_path / "nope.toml"))
    assert r.returncode == 2 and "no such scenario file" in r.stderr
    r = crsaet("run", "scenario1", "--method", "teleport", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "unknown method 'teleport'" in r.stderr
    r = crsaet("run", "scenario1", "--set", "planner.particles=1", "--out", str(tmp_path))
    assert r.returncode == 2 and "planner.particles" in r.stderr


def test_parse_overrides() -> None:
    assert parse_overrides(
        ["planner.w_assign=20", "prediction.kind=isotropic", "allocation.bearing.limit=true"]
    ) == {
        "planner": {"w_assign": 20},
        "prediction": {"kind": "isotropic"},
        "allocation": {"bearing": {"limit": True}},
    }


def test_methods_marks_the_default_and_its_stages() -> None:
    """`crsaet methods` names the default once, with its prediction options."""
    import os

    from crsaet.config import DEFAULT_METHOD

    r = subprocess.run(
        [sys.executable, "-m", "crsaet.cli", "methods"],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "COLUMNS": "250"},
    )
    assert r.returncode == 0, r.stderr
    rows = [line for line in r.stdout.splitlines() if "(default)" in line]
    assert len(rows) == 1 and f"{DEFAULT_METHOD} (default)" in rows[0]
    assert "directional +escape +peak-hold" in rows[0]
    plus = [line for line in r.stdout.splitlines() if line.startswith("│ crs-aet+ ")]
    assert len(plus) == 1 and "directional +peak-hold" in plus[0] and "+escape" not in plus[0]


@pytest.mark.parametrize("kind", ["parallel", "gym"])
def test_bench_env_times_the_steps_asked_for(kind: str, crsaet_cmd: list[str]) -> None:
    r = subprocess.run(
        [*crsaet_cmd, "bench", "env", "--size", "4x40x40", "--steps", "25", "--kind", kind],
        capture_output=True,
        text=True,
        timeout=300,
    )  # the installed entry point
    assert r.returncode == 0, r.stderr
    assert f"{kind} env steps/s" in r.stdout and "untimed" in r.stdout
    row = next(line for line in r.stdout.splitlines() if "4x40x40" in line)
    cells = [c.strip() for c in row.strip("│ ").split("│")]
    assert cells[:4] == ["4x40x40", "4", "1.6e+03", "25"]
    assert float(cells[4]) > 0 and float(cells[7]) > 0  # steps/s, reset ms


def test_bench_env_counts_steps_and_episodes_after_the_warm_up() -> None:
    from crsaet.bench import bench_env, env_scenario

    r = bench_env(env_scenario(4, 40, n_targets=1), 40, warmup=10)
    assert r["steps"] == 40 and r["episodes"] >= 1  # the steps counted in the timed loop
    assert r["steps_per_s_without_resets"] >= r["steps_per_s"] > 0
    with pytest.raises(ValueError, match="vector"):
        bench_env("scenario1", 5, kind="vector")
    from crsaet.errors import MethodError

    with pytest.raises(MethodError, match="window"):  # the options reach the env
        bench_env("scenario1", 2, warmup=0, options={"window": -1})
