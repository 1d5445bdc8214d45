"""``crsaet bench scale``: cost per step over fleet size x grid size (also ``benchmarks/``).

Every configuration runs in a fresh Python process (``python -m crsaet.bench.scale``), so
its peak resident memory (``resource.getrusage(...).ru_maxrss``) is its own: the
interpreter, the imports and one mission. The scenarios come from
:func:`crsaet.scenarios.generate.scale_scenario` (UAVs along the south edge heading
north, ``round(0.6 n)`` random 8 m/s targets). Timings are measured and reported, never
asserted in tests.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from crsaet import parallel
from crsaet.outputs import replaced, save_figure

UAVS = (7, 20, 50, 100, 200)
"""Fleet sizes of the full table."""
CELLS = (100, 300, 1000)
"""Cells per side of the full table (60 m cells: 6, 18 and 60 km squares)."""

COLUMNS = (
    "uavs",
    "cells_per_side",
    "uav_cells",
    "method",
    "steps",
    "threads",
    "wall_s_per_step",
    "first_step_s",
    "decision_ms_median",
    "decision_ms_mean",
    "setup_s",
    "peak_rss_mb",
    "status",
)
"""The CSV columns, in order (``uav_cells`` = UAVs x cells, the plot's axis)."""


def measure(n_uavs: int, n_cells: int, method: str, steps: int, seed: int) -> dict[str, Any]:
    """Time one configuration in this process (call it in a fresh one for its memory).

    The wall time covers the whole loop of ``Mission.run`` (every step, the first one
    included); the decision time is the engine's per-step prediction + allocation +
    planning time.
    """
    import resource

    from crsaet.scenarios.generate import scale_scenario
    from crsaet.sim.engine import Mission
    from crsaet.sim.methods import get_method

    t0 = time.perf_counter()
    scenario = scale_scenario(n_uavs, n_cells, seed=seed)
    mission = Mission(scenario, get_method(method), seed, record=False, max_steps=steps)
    setup = time.perf_counter() - t0
    decisions: list[float] = []
    stamps: list[float] = []

    def on_step(info: Any) -> None:
        decisions.append(info.decision_ms)
        stamps.append(time.perf_counter())

    t1 = time.perf_counter()
    mission.run(on_step)
    wall = time.perf_counter() - t1
    done = max(len(decisions), 1)
    ordered = sorted(decisions)
    return {
        "steps": len(decisions),
        "threads": parallel.threads(),
        "wall_s_per_step": wall / done,
        "first_step_s": (stamps[0] - t1) if stamps else float("nan"),
        "decision_ms_median": ordered[len(ordered) // 2] if ordered else float("nan"),
        "decision_ms_mean": sum(decisions) / done,
        "setup_s": setup,
        # [MiB]; ru_maxrss is in KiB on Linux
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def run_case(n_uavs: int, n_cells: int, method: str, steps: int, seed: int = 0) -> dict[str, Any]:
    """One row of the table, measured in a fresh subprocess.

    A configuration the generator refuses (UAVs that do not fit along the edge) or that
    fails is a row with its reason in ``status`` and no figures.
    """
    row: dict[str, Any] = {
        "uavs": n_uavs,
        "cells_per_side": n_cells,
        "uav_cells": n_uavs * n_cells * n_cells,
        "method": method,
    }
    cmd = [sys.executable, "-m", "crsaet.bench.scale", str(n_uavs), str(n_cells), method]
    cmd += [str(steps), str(seed)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=os.environ.copy())
    lines = proc.stdout.strip().splitlines()
    if proc.returncode == 0 and lines:
        row.update(json.loads(lines[-1]), status="ok")
    else:
        err = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[-1]
        row.update({c: "" for c in COLUMNS if c not in row}, steps=0, status=err)
    return row


def run_table(
    uavs: Sequence[int],
    cells: Sequence[int],
    method: str,
    steps: int,
    seed: int = 0,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Every (UAVs, cells) configuration, smallest grid first, each in its own process."""
    rows = []
    for c in cells:
        for n in uavs:
            row = run_case(n, c, method, steps, seed)
            rows.append(row)
            if on_row:
                on_row(row)
    return rows


def write_csv(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """The table as CSV, one configuration a line, columns :data:`COLUMNS`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with replaced(path) as part, part.open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)


def plot(rows: Sequence[dict[str, Any]], path: Path, title: str = "") -> bool:
    """Log-log plot of wall s/step and decision s/step against UAVs x cells.

    Returns False (and writes nothing) when no row has figures.
    """
    from matplotlib.figure import Figure

    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return False
    fig = Figure(figsize=(6.4, 4.4))
    ax = fig.add_subplot()
    for cells in sorted({r["cells_per_side"] for r in ok}):
        sel = sorted((r for r in ok if r["cells_per_side"] == cells), key=lambda r: r["uav_cells"])
        x = [r["uav_cells"] for r in sel]
        ax.loglog(x, [r["wall_s_per_step"] for r in sel], "o-", label=f"wall, {cells}² cells")
        ax.loglog(
            x,
            [r["decision_ms_median"] / 1e3 for r in sel],
            "s--",
            label=f"decision (median), {cells}² cells",
        )
        for r in sel:
            ax.annotate(str(r["uavs"]), (r["uav_cells"], r["wall_s_per_step"]), fontsize=7)
    ax.set_xlabel("UAVs x cells")
    ax.set_ylabel("seconds per step")
    ax.set_title(title or "cost per step (labels: UAVs)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=120)
    return True


def main(argv: Sequence[str]) -> None:
    """``python -m crsaet.bench.scale UAVS CELLS METHOD STEPS SEED``: one JSON line."""
    n, c, method, steps, seed = argv
    from crsaet.errors import CrsAetError

    try:
        out = measure(int(n), int(c), method, int(steps), int(seed))
    except CrsAetError as exc:
        print(f"refused: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1:])
