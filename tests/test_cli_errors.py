"""The error policy of the installed ``crsaet`` command (docs/user-guide.md, "Errors").

Every probe runs the entry point in a subprocess and checks the exit status, that no
traceback is shown, and that the message names the key path or the option to fix.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from crsaet.errors import StoreError
from crsaet.experiments.store import ResultStore, RunKey

BASE = """max_steps = 50
[[uavs]]
position = [100.0, 100.0]
[[targets]]
position = [3000.0, 1500.0]
"""


def command() -> list[str]:
    """The installed console script when it runs this checkout, else ``python -m crsaet``."""
    exe = shutil.which("crsaet")
    return [exe] if exe else [sys.executable, "-m", "crsaet"]


def crsaet(
    *args: str, cwd: Path | None = None, env: dict[str, str] | None = None, timeout: float = 300
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*command(), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        env={**os.environ, **(env or {})},
    )


def scenario_file(tmp_path: Path, body: str, name: str = "bad.toml") -> str:
    p = tmp_path / name
    p.write_text(body, encoding="utf-8")
    return str(p)


def test_the_entry_point_runs_this_checkout() -> None:
    r = subprocess.run(
        [*command(), "--help"], capture_output=True, text=True, timeout=60, env=os.environ
    )
    assert r.returncode == 0 and "experiment" in r.stdout
    r = subprocess.run(
        [sys.executable, "-m", "crsaet", "methods"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0 and "crs-aet+" in r.stdout
    assert r.stdout.count("(default)") == 1  # the preset `crsaet run` flies


# (arguments, scenario body or None, what the message must name)
SCENARIO_PROBES: list[tuple[str, str, list[str]]] = [
    (
        "heading-nan",
        BASE.replace("position = [100.0, 100.0]", "position = [100.0, 100.0]\nheading = nan"),
        ["uavs.0.heading", "finite"],
    ),
    (
        "target-speed-inf",
        BASE + "speed = inf\n",
        ["targets.0.speed", "finite"],
    ),
    ("sensor-radius-inf", BASE + "[uav]\nsensor_radius = inf\n", ["uav.sensor_radius", "finite"]),
    ("step-seconds-inf", "step_seconds = inf\n" + BASE, ["step_seconds", "finite"]),
    (
        "area-size-inf",
        BASE + "[area]\nsize = [inf, 6000.0]\n",
        ["area.size.0", "finite"],
    ),
    (
        "huge-grid",
        BASE + "[area]\ncells = [100000, 100000]\n",
        ["area.cells", "GiB", "--memory-limit", "CRSAET_MEMORY_LIMIT"],
    ),
    ("one-cell", BASE + "[area]\ncells = [1, 1]\n", ["area.cells", "sensor radius"]),
    ("speed-true", BASE + "[uav]\nspeed = true\n", ["uav.speed", "boolean"]),
    ("speed-string", BASE + '[uav]\nspeed = "8.0"\n', ["uav.speed", "string"]),
    ("evade-number", BASE + "[target_model]\nevade = 1\n", ["target_model.evade", "true or false"]),
    ("probability-above-1", BASE + "[uav]\ndetection_prob = 1.5\n", ["uav.detection_prob"]),
    ("probability-below-0", BASE + "[prior]\nbackground = -0.1\n", ["prior.background"]),
    (
        "same-start",
        BASE + "[[uavs]]\nposition = [100.0, 100.0]\n",
        ["uavs.1.position", "safe_distance"],
    ),
    (
        "start-circles-unseparated",  # head-on, 150 m apart: no planner can keep D_safe / 2
        BASE + "[[uavs]]\nposition = [100.0, 250.0]\nheading = -1.5707963267948966\n",
        ["uavs.1.position", "uavs.0.position", "needs 427.2 m", "move the two starts"],
    ),
    (
        "start-in-margin",
        BASE + "[[no_fly_zones]]\ncenter = [400.0, 100.0]\nradius = 200.0\n",
        ["uavs.0.position", "margin"],
    ),
    (
        "start-in-zone",
        BASE + "[[no_fly_zones]]\ncenter = [150.0, 100.0]\nradius = 200.0\n",
        ["uavs.0.position", "inside no_fly_zones.0"],
    ),
    ("appears-late", BASE + "appears_at = 50\n", ["targets.0.appears_at", "max_steps"]),
    (
        "fails-late",
        BASE.replace("position = [100.0, 100.0]", "position = [100.0, 100.0]\nfails_at = 80"),
        ["uavs.0.fails_at", "max_steps"],
    ),
    (
        "outside-area",
        BASE.replace("3000.0, 1500.0", "7000.0, 1500.0"),
        ["targets.0.position", "[7000.0, 1500.0]", "outside the area"],
    ),
    (
        "method-table-nan",
        BASE + "[method.planner.weights]\nw_assign = nan\n",
        ["method.planner.weights.w_assign"],
    ),
    ("method-table-key", BASE + "[method.planner]\nhorizn = 3\n", ["method.planner.horizn"]),
    ("unknown-key", BASE + "[uav]\nsensor_radus = 3.0\n", ["uav.sensor_radus", "sensor_radius"]),
    ("missing-targets", "[[uavs]]\nposition = [100.0, 100.0]\n", ["targets", "missing"]),
    ("not-toml", "this is = not toml [", ["not valid TOML"]),
]


RUN_TOO = {"heading-nan", "sensor-radius-inf", "huge-grid", "speed-true", "same-start"}
"""Probes also sent through ``run`` (the ones that once passed validation and then crashed)."""


@pytest.mark.parametrize(("name", "body", "needles"), SCENARIO_PROBES, ids=lambda v: str(v)[:20])
def test_bad_scenario_is_one_error_line_naming_the_key(
    tmp_path: Path, name: str, body: str, needles: list[str]
) -> None:
    path = scenario_file(tmp_path, body)
    commands = [["validate", path]]
    if name in RUN_TOO:
        commands.append(["run", path, "--out", str(tmp_path / "o"), "--no-plot"])
    for args in commands:
        r = crsaet(*args)
        assert r.returncode == 2, (name, r.stdout, r.stderr)
        assert "Traceback" not in r.stderr + r.stdout
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
        for n in needles:
            assert n in lines[0], (n, lines[0])
    assert not (tmp_path / "o" / "result.json").exists()


def test_non_utf8_scenario(tmp_path: Path) -> None:
    p = tmp_path / "latin.toml"
    p.write_bytes(BASE.encode() + b'description = "caf\xe9"\n')
    r = crsaet("validate", str(p))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.startswith("error: ") and "UTF-8" in r.stderr


CLI_PROBES: list[tuple[list[str], list[str]]] = [
    (["run", "scenario1", "--seed", "abc"], ["--seed"]),
    (["run"], ["scenario"]),
    (["run", "scenario1", "--bogus"], ["--bogus"]),
    (["nosuchcmd"], ["nosuchcmd"]),
    (["eval-prediction", "--seeds", "0"], ["--seeds"]),
    (["eval-prediction", "--workers", "0"], ["--workers"]),
    (["eval-prediction", "--targets", "sdd", "--sdd-root", "nothere"], ["--sdd-root", "nothere"]),
    (["eval-prediction", "--targets", "recorded"], ["--targets"]),
    (["run", "scenario1", "--seed", "-1"], ["--seed"]),
    (["run", "scenario1", "--max-steps", "-5"], ["--max-steps"]),
    (["run", "scenario1", "--max-steps", "0"], ["--max-steps"]),
    (["run", "scenario1", "--method", "teleport"], ["--method", "teleport"]),
    (["run", "scenario1", "--set", "planner.pso.inertia=inf"], ["--set", "planner.pso.inertia"]),
    (
        ["run", "scenario1", "--set", "planner.weights.w_assign=nan"],
        ["--set", "planner.weights.w_assign"],
    ),
    (["run", "scenario1", "--set", "planner.pso.particles=1"], ["--set", "planner.pso.particles"]),
    (["run", "scenario1", "--set", "allocation.mu=true"], ["--set", "allocation.mu"]),
    (["run", "scenario1", "--set", "noequals"], ["--set", "KEY=VALUE"]),
    (["run", "nosuchscenario"], ["nosuchscenario", "built-in"]),
    (["experiment", "prediction", "--runs", "1", "--first-seed", "-1"], ["--first-seed"]),
    (["experiment", "scenario1", "--runs", "0"], ["--runs"]),
    (["experiment", "scenario1", "--runs", "-2"], ["--runs"]),
    (["experiment", "scenario1", "--jobs", "0"], ["--jobs"]),
    (["experiment", "nosuchstudy"], ["unknown study", "nosuchstudy"]),
    (["experiment", "scenario1", "--executor", "dask"], ["--address"]),
    (["experiment", "scenario1", "--executor", "cluster"], ["--executor"]),
    (["bench", "step", "--steps", "0"], ["--steps"]),
    (["bench", "step", "--method", "teleport"], ["--method", "teleport"]),
    (["bench", "scale", "--method", "teleport"], ["--method", "teleport"]),
    (["bench", "scale", "--uavs", "0"], ["--uavs"]),
    (["bench", "env", "--steps", "-5"], ["--steps"]),
    (["bench", "env", "--steps", "0"], ["--steps"]),
    (["bench", "env", "--kind", "vector"], ["--kind", "vector", "parallel", "gym"]),
    (["bench", "env", "--seed", "-1"], ["--seed"]),
    (["bench", "env", "--size", "4x40x40", "--size", "huge"], ["--size", "huge", "7x1e4"]),
    (["report", "--db", "nothere.sqlite"], ["--db", "nothere.sqlite"]),
    (["export", "nothere"], ["--format", "waypoints, geojson, kml, qgc"]),
    (["--memory-limit", "lots", "validate", "scenario1"], ["--memory-limit"]),
    (["--threads", "0", "validate", "scenario1"], ["--threads"]),
    (["--threads", "two", "validate", "scenario1"], ["--threads"]),
    (["--memory-limit", "1KiB", "validate", "scenario1"], ["area.cells", "--memory-limit"]),
]


@pytest.mark.parametrize(("args", "needles"), CLI_PROBES, ids=lambda v: " ".join(v)[:40])
def test_usage_error_is_one_line_and_status_2(
    tmp_path: Path, args: list[str], needles: list[str]
) -> None:
    r = crsaet(*args, cwd=tmp_path)
    assert r.returncode == 2, (args, r.stdout, r.stderr)
    out = r.stdout + r.stderr
    assert "Traceback" not in out
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    for n in needles:
        # click spells an argument SCENARIO in some versions and 'scenario' in others
        assert n.lower() in lines[0].lower(), (n, lines[0])
    assert not list(tmp_path.iterdir()), "a refused command must write nothing"


def test_validate_takes_builtin_names_and_the_memory_limit_can_be_raised(tmp_path: Path) -> None:
    r = crsaet("validate", "scenario1")
    assert r.returncode == 0 and r.stdout.startswith("ok: scenario1")
    marked = scenario_file(tmp_path, 'name = "[bold]s[/bold] [nan, 1.0]"\n' + BASE)
    r = crsaet("validate", marked)
    assert r.returncode == 0 and "ok: [bold]s[/bold] [nan, 1.0]" in r.stdout  # no markup
    big = scenario_file(tmp_path, BASE + "[area]\ncells = [2000, 2000]\n")
    r = crsaet("--memory-limit", "64MiB", "validate", big)
    assert r.returncode == 2 and "122 MiB" in r.stderr and "64 MiB" in r.stderr
    assert crsaet("--memory-limit", "1GiB", "validate", big).returncode == 0
    r = crsaet("validate", big, env={"CRSAET_MEMORY_LIMIT": "64MiB"})
    assert r.returncode == 2 and "area.cells" in r.stderr


@pytest.mark.parametrize("raw", ["0", "lots"])
def test_a_bad_thread_count_in_the_environment_is_one_error_line(tmp_path: Path, raw: str) -> None:
    r = crsaet("run", "scenario1", "--out", str(tmp_path / "r"), env={"CRSAET_THREADS": raw})
    assert r.returncode == 2 and "Traceback" not in r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert lines == [
        f"error: $CRSAET_THREADS='{raw}': the threads per mission must be a whole number >= 1"
    ]
    assert not list(tmp_path.iterdir())


def test_experiment_refuses_jobs_whose_missions_do_not_fit_in_memory(tmp_path: Path) -> None:
    """One scenario1 mission is estimated at 164 MiB: two at once exceed a 200 MiB limit."""
    db = tmp_path / "r.sqlite"
    args = ["experiment", "scenario1", "--runs", "1", "--jobs", "2", "--db", str(db)]
    r = crsaet("--memory-limit", "200MiB", *args, cwd=tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "Traceback" not in r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --jobs 2: "), r.stderr
    assert "scenario1" in lines[0] and "164 MiB" in lines[0] and "use --jobs 1" in lines[0]
    assert not db.exists(), "a refused study must write nothing"
    r = crsaet(*args, cwd=tmp_path, env={"CRSAET_MEMORY_LIMIT": "100MiB"})
    assert r.returncode == 2 and "use fewer UAVs or cells" in r.stderr
    assert not db.exists()


def test_bench_scale_writes_the_table_and_the_plot(tmp_path: Path) -> None:
    """Two fleets on a 40 x 40 grid, each in its own process; 90 UAVs do not fit the edge."""
    out = tmp_path / "scale"
    r = crsaet(
        "--threads", "3", "bench", "scale", "--uavs", "2", "--uavs", "3", "--uavs", "90",
        "--cells", "40", "--steps", "2", "--out", str(out), cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "3 threads per mission" in r.stdout
    import csv

    rows = list(csv.DictReader((out / "scale.csv").open(encoding="utf-8")))
    assert [(row["uavs"], row["uav_cells"]) for row in rows] == [
        ("2", "3200"),
        ("3", "4800"),
        ("90", "144000"),
    ]
    for row in rows[:2]:
        assert row["status"] == "ok" and row["steps"] == "2" and row["threads"] == "3"
        assert float(row["wall_s_per_step"]) > 0 and float(row["decision_ms_median"]) > 0
        assert 30 < float(row["peak_rss_mb"]) < 2000  # a whole process: interpreter and imports
    assert "do not fit" in rows[2]["status"] and rows[2]["wall_s_per_step"] == ""
    assert (out / "scale.png").read_bytes()[:4] == b"\x89PNG"


def out_probes(tmp_path: Path) -> list[tuple[str, list[str]]]:
    """``--out`` values that cannot be used: a file, a path under a file, unwritable."""
    afile = tmp_path / "afile"
    afile.write_text("x")
    return [
        (str(afile), ["--out", "is a file"]),
        (str(afile / "sub"), ["--out", "is a file"]),
        ("/proc/crsaet-out", ["--out", "cannot write"]),
    ]


@pytest.mark.parametrize(
    "cmd",
    [
        ["run", "scenario1", "--max-steps", "2"],
        ["experiment", "connectivity", "--runs", "1", "--no-figures"],
        ["report"],
        ["eval-prediction", "--seeds", "1"],
    ],
    ids=lambda v: v[0],
)
def test_unusable_out_is_refused_before_any_work(tmp_path: Path, cmd: list[str]) -> None:
    db = tmp_path / "r.sqlite"
    if cmd[0] == "report":
        ResultStore(db).close()
    for out, needles in out_probes(tmp_path):
        t0 = time.perf_counter()
        db_args = ["--db", str(db)] if cmd[0] in ("experiment", "report") else []
        r = crsaet(*cmd, *db_args, "--out", out)
        assert r.returncode == 2, (out, r.stderr)
        assert "Traceback" not in r.stderr
        line = r.stderr.strip().splitlines()
        assert len(line) == 1 and all(n in line[0] for n in needles), r.stderr
        assert time.perf_counter() - t0 < 30, "refused before any mission ran"
    if cmd[0] == "experiment":
        assert not db.exists(), "no results database was started"


def test_unwritable_results_database_is_refused_up_front(tmp_path: Path) -> None:
    r = crsaet("experiment", "connectivity", "--runs", "1", "--db", "/proc/crsaet.sqlite")
    assert r.returncode == 2 and "--db" in r.stderr and "Traceback" not in r.stderr
    db = tmp_path / "ro.sqlite"
    with ResultStore(db) as store:
        store.put_ok(RunKey("s", "scenario1", "h", "sweep", "m", 0, "0"), {"steps": 1})
    if subprocess.run(["chattr", "+i", str(db)], capture_output=True).returncode != 0:
        pytest.skip("cannot make a file read-only here (chattr +i)")
    try:
        t0 = time.perf_counter()
        r = crsaet("experiment", "connectivity", "--runs", "1", "--db", str(db))
        assert r.returncode == 2, r.stderr
        assert "Traceback" not in r.stderr
        assert "--db" in r.stderr and "not writable" in r.stderr
        assert time.perf_counter() - t0 < 30, "refused before any mission ran"
    finally:
        subprocess.run(["chattr", "-i", str(db)], check=True)
    # a writable file in a folder where SQLite cannot create its journal
    folder = tmp_path / "frozen"
    folder.mkdir()
    inner = folder / "r.sqlite"
    ResultStore(inner).close()
    subprocess.run(["chattr", "+i", str(folder)], check=True)
    try:
        r = crsaet("experiment", "connectivity", "--runs", "1", "--db", str(inner))
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert f"--db {folder}" in r.stderr and "cannot write" in r.stderr
        with ResultStore(inner) as store, pytest.raises(StoreError, match="not writable"):
            store.check_writable()  # the library's own check, behind the command's
    finally:
        subprocess.run(["chattr", "-i", str(folder)], check=True)


def test_unreachable_dask_scheduler_fails_fast(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    t0 = time.perf_counter()
    r = crsaet(
        "experiment",
        "connectivity",
        "--runs",
        "1",
        "--executor",
        "dask",
        "--address",
        "tcp://127.0.0.1:1",
        "--db",
        str(tmp_path / "r.sqlite"),
    )
    took = time.perf_counter() - t0
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "--address tcp://127.0.0.1:1" in r.stderr
    assert took < 25


def default_sigint() -> None:
    """In a child before it starts: Ctrl-C as in a terminal. A suite started in the
    background (``cmd &`` in a script) passes an ignored SIGINT on, which the child would
    keep, so the tests that stop a command with SIGINT would see it ignored."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def run_python(code: str, tmp_path: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
        env=os.environ,
        preexec_fn=default_sigint,
    )


def run_main(patch: str, args: str, tmp_path: Path) -> subprocess.CompletedProcess[str]:
    """``crsaet ARGS`` through ``crsaet.cli.main`` in a fresh interpreter, after the code
    ``patch`` ran (``args``: a command line, split as a shell would)."""
    argv = shlex.split(args)
    return run_python(patch + f"from crsaet.cli import main\nmain({argv!r})\n", tmp_path)


def test_a_broken_invariant_is_shown_as_a_bug(tmp_path: Path) -> None:
    code = (
        "import crsaet.scenarios as s\n"
        "from crsaet.errors import InvariantError\n"
        "def broken():\n"
        "    raise InvariantError('IMRAA assigned a UAV twice')\n"
        "s.builtin_names = broken\n"
    )
    r = run_main(code, "scenarios", tmp_path)
    assert r.returncode == 1
    assert "Traceback" in r.stderr and "InvariantError" in r.stderr
    assert "this is a bug in crs-aet" in r.stderr


def test_an_unexpected_exception_is_shown_as_a_bug(tmp_path: Path) -> None:
    code = (
        "import crsaet.scenarios as s\ndef broken():\n    return [][1]\ns.builtin_names = broken\n"
    )
    r = run_main(code, "scenarios", tmp_path)
    assert r.returncode == 1
    assert "IndexError" in r.stderr and "this is a bug in crs-aet" in r.stderr


def test_a_study_with_failed_runs_writes_its_report_and_exits_1(tmp_path: Path) -> None:
    code = (
        "import crsaet.sim.engine as e\n"
        "def broken(self, on_step=None):\n"
        "    raise RuntimeError('planner exploded')\n"
        "e.Mission.run = broken\n"
    )
    r = run_main(
        code,
        "experiment connectivity --runs 2 --jobs 1 --db r.sqlite --out rep --no-figures",
        tmp_path,
    )
    assert r.returncode == 1, r.stderr
    assert "2 methods x 2 seeds = 4 missions" in r.stderr
    assert "4 of 4 runs failed" in r.stderr
    assert (tmp_path / "rep" / "report.md").is_file()
    with sqlite3.connect(tmp_path / "r.sqlite") as c:
        tb = c.execute("SELECT traceback FROM runs WHERE status='failed'").fetchall()
    assert len(tb) == 4 and all("planner exploded" in t[0] for t in tb)


def interrupt_in_kernel(at: int) -> str:
    """Code that makes the ``at``-th mission run raise what numba raises when a
    KeyboardInterrupt reaches Python code it calls back (seen inside the fusion kernel's
    unpickling of a constant): a SystemError caused by the KeyboardInterrupt."""
    return (
        "import crsaet.sim.engine as e\n"
        "real, calls = e.Mission.run, []\n"
        "def run(self, on_step=None):\n"
        "    calls.append(1)\n"
        f"    if len(calls) == {at}:\n"
        "        try:\n"
        "            raise KeyboardInterrupt\n"
        "        except KeyboardInterrupt as stop:\n"
        "            raise SystemError('returned a result with an exception set') from stop\n"
        "    return real(self, on_step)\n"
        "e.Mission.run = run\n"
    )


def test_a_signal_wrapped_by_compiled_code_stops_the_study_and_is_not_a_failed_run(
    tmp_path: Path,
) -> None:
    """Ctrl-C inside compiled code reaches Python as a SystemError caused by the
    KeyboardInterrupt: the study stops as interrupted (130), keeps its finished run and
    stores no failed run; `crsaet run` says it was interrupted, not that it is a bug."""
    args = "experiment connectivity --runs 2 --jobs 1 --db r.sqlite"
    r = run_main(interrupt_in_kernel(2), args, tmp_path)
    assert r.returncode == 130, r.stderr
    assert "1 of 4 runs are stored" in r.stderr and "run the same command again" in r.stderr
    assert "Traceback" not in r.stderr and "bug" not in r.stderr
    with sqlite3.connect(tmp_path / "r.sqlite") as c:
        rows = c.execute("SELECT status FROM runs").fetchall()
    assert rows == [("ok",)]
    r = run_main(interrupt_in_kernel(1), "run scenario1 --out o", tmp_path)
    assert r.returncode == 130, r.stderr
    assert r.stderr.startswith("interrupted: the mission was stopped") and "bug" not in r.stderr
    assert "nothing was written to o" in r.stderr


@pytest.mark.parametrize(("sig", "status"), [("SIGINT", 130), ("SIGTERM", 143)])
def test_a_command_without_its_own_handler_says_it_was_interrupted(
    tmp_path: Path, sig: str, status: int
) -> None:
    """typer turns an uncaught KeyboardInterrupt into a silent exit 130: every command
    still prints the interrupted line, with 143 for SIGTERM (the signal is real here)."""
    code = (
        "import os, signal\n"
        "import crsaet.bench as b\n"
        "def stopped(*a, **k):\n"
        f"    os.kill(os.getpid(), signal.{sig})\n"
        "    raise AssertionError('the signal did not stop the command')\n"
        "b.bench_env = stopped\n"
    )
    r = run_main(code, "bench env --size 7x1e4 --steps 5", tmp_path)
    assert r.returncode == status, r.stderr
    assert r.stderr.strip().splitlines()[-1].startswith("interrupted: the command stopped")
    assert "Traceback" not in r.stderr


def test_a_user_error_caused_by_a_stop_is_reported_as_the_stop(tmp_path: Path) -> None:
    """A plugin whose import was stopped is re-raised as a MethodError from the
    KeyboardInterrupt: the command was interrupted (130), it is not the user's mistake (2)."""
    code = (
        "import crsaet.scenarios as s\n"
        "from crsaet.errors import MethodError\n"
        "def stopped():\n"
        "    try:\n"
        "        raise KeyboardInterrupt\n"
        "    except KeyboardInterrupt as exc:\n"
        "        raise MethodError('cannot load predictor fake') from exc\n"
        "s.builtin_names = stopped\n"
    )
    r = run_main(code, "scenarios", tmp_path)
    assert r.returncode == 130, r.stderr
    assert r.stderr.startswith("interrupted:") and "error:" not in r.stderr


def test_a_run_folder_holds_one_run_even_when_writing_is_stopped(tmp_path: Path) -> None:
    """A rerun into a folder drops the earlier run's files first: `--no-plot` leaves no
    stale picture, and a stop while writing names what is missing (nothing mixed)."""
    r = crsaet("run", "scenario1", "--max-steps", "3", "--out", "o", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "o" / "trajectories.png").is_file()
    r = crsaet("run", "scenario1", "--max-steps", "3", "--out", "o", "--no-plot", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert sorted(f.name for f in (tmp_path / "o").iterdir()) == [
        "result.json",
        "scenario.toml",
        "trajectory.npz",
    ]
    # a stop between two files, then one in the middle of a file's write (its partial
    # bytes must not be taken for the file)
    stops = (
        "import crsaet.sim.recorder as rec\n"
        "def stopped(self, path):\n"
        "    raise KeyboardInterrupt\n"
        "rec.Recorder.save = stopped\n",
        "import numpy as np\n"
        "def partial(path, **arrays):\n"
        "    open(path, 'wb').write(b'PK half a zip')\n"
        "    raise KeyboardInterrupt\n"
        "np.savez_compressed = partial\n",
    )
    for seed, code in enumerate(stops, start=1):
        r = run_main(code, f"run scenario1 --max-steps 2 --seed {seed} --out o", tmp_path)
        assert r.returncode == 130, r.stderr
        assert "trajectory.npz, trajectories.png not written" in r.stderr
        names = sorted(f.name for f in (tmp_path / "o").iterdir())
        assert names == ["result.json", "scenario.toml"]
        assert json.loads((tmp_path / "o" / "result.json").read_text())["seed"] == seed


def test_a_signal_the_caller_ignores_stays_ignored(tmp_path: Path) -> None:
    """A background job's SIGINT is ignored (a Ctrl-C meant for the foreground): the
    command line leaves it so, and still handles SIGTERM."""
    code = (
        "import signal\n"
        "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
        "import crsaet.scenarios as s\n"
        "real = s.builtin_names\n"
        "def names():\n"
        "    print('SIGINT ignored:', signal.getsignal(signal.SIGINT) is signal.SIG_IGN)\n"
        "    print('SIGTERM default:', signal.getsignal(signal.SIGTERM) is signal.SIG_DFL)\n"
        "    return real()\n"
        "s.builtin_names = names\n"
    )
    r = run_main(code, "scenarios", tmp_path)
    assert r.returncode == 0, r.stderr
    assert "SIGINT ignored: True" in r.stdout and "SIGTERM default: False" in r.stdout


def stored_runs(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(f"{db.resolve().as_uri()}?mode=ro", uri=True, timeout=1) as c:
            return int(c.execute("SELECT COUNT(*) FROM runs").fetchone()[0])
    except sqlite3.OperationalError:
        return 0


@pytest.mark.parametrize(
    ("sig", "status", "jobs"), [(signal.SIGINT, 130, "1"), (signal.SIGTERM, 143, "2")]
)
def test_interrupted_study_says_what_was_kept_and_how_to_resume(
    tmp_path: Path, sig: signal.Signals, status: int, jobs: str
) -> None:
    db = tmp_path / "r.sqlite"
    proc = subprocess.Popen(
        [*command(), "experiment", "scenario1", "--runs", "3", "--jobs", jobs, "--db", str(db)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
        env=os.environ,
        preexec_fn=default_sigint,
    )
    deadline = time.monotonic() + 240
    while stored_runs(db) < 1 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    assert proc.poll() is None, "the study ended before it could be interrupted"
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == status, err
    assert "Traceback" not in out + err
    assert "9 methods x 3 seeds = 27 missions" in err
    kept = stored_runs(db)
    assert kept >= 1
    assert f"{kept} of 27 runs are stored in {db}" in err
    assert "run the same command again to resume" in err


def test_report_pairs_the_suite_against_a_chosen_baseline(tmp_path: Path) -> None:
    """`crsaet report --baseline M` pairs the leaderboard against M; a method the reported
    suite studies do not have is refused with one error line, before anything is written."""
    from crsaet.experiments.paper import resolve_studies
    from crsaet.experiments.runner import RunSpec
    from crsaet.experiments.store import ResultStore

    study = resolve_studies("suite:cluttered")[0]
    with ResultStore(tmp_path / "r.sqlite") as store:
        for (label, method), steps in zip(study.methods[:2], (40, 55), strict=True):
            store.put_ok(
                RunSpec(study.name, study.scenario, label, method, 0).key,
                {"found_all": True, "steps_to_all": steps, "steps": steps},
            )
    second = study.methods[1][0]
    args = ("report", "--db", "r.sqlite", "--study", "suite:cluttered", "--no-figures")
    r = crsaet(*args, "--baseline", "teleport", "--out", "bad", cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --baseline teleport"), r.stderr
    assert second in lines[0] and not (tmp_path / "bad").exists()
    r = crsaet(*args, "--baseline", second, "--out", "rep", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "rep" / "report.md").read_text()
    assert f"vs {second} [95% CI]" in text and f"| {second} | 1 |" in text
