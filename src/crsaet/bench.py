"""``crsaet bench``: decision-time benchmarks (also run by ``benchmarks/``).

Timings are measured and reported, never asserted in tests.
"""

from __future__ import annotations

import platform
import time
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

console = Console()


def bench_step(scenario: str, method: str, steps: int, seed: int = 0) -> dict[str, float]:
    """Run a mission for ``steps`` steps and summarise its per-step decision times [ms]."""
    from crsaet.scenarios import resolve
    from crsaet.sim.engine import Mission
    from crsaet.sim.methods import get_method

    sc = resolve(scenario)
    times: list[float] = []
    mission = Mission(sc, get_method(method), seed, record=False, max_steps=steps)
    t0 = time.perf_counter()
    mission.run(lambda info: times.append(info.decision_ms))
    wall = time.perf_counter() - t0
    t = np.asarray(times)
    return {
        "steps": float(t.size),
        "median_ms": float(np.median(t)),
        "p95_ms": float(np.percentile(t, 95)),
        "mean_ms": float(t.mean()),
        "wall_s_per_step": wall / max(t.size, 1),
    }


def register(app: typer.Typer) -> None:
    bench = typer.Typer(help="Speed benchmarks.", no_args_is_help=True)
    app.add_typer(bench, name="bench")

    @bench.command("step")
    def step(
        scenario: Annotated[str, typer.Argument(help="Scenario")] = "scenario1",
        method: Annotated[
            list[str] | None, typer.Option(help="Method(s); default crs-aet+, as `run`")
        ] = None,
        steps: Annotated[int, typer.Option(min=1, help="Steps per method (1 or more)")] = 60,
        seed: Annotated[int, typer.Option(min=0, help="Seed (0 or more)")] = 0,
    ) -> None:
        """Median and p95 decision time per step (prediction + allocation + planning)."""
        from crsaet.errors import MethodError
        from crsaet.scenarios import resolve
        from crsaet.sim.methods import get_method

        resolve(scenario)
        names = method or ["crs-aet+"]
        for m in names:
            try:
                get_method(m)
            except MethodError as exc:
                raise MethodError(f"--method: {exc}") from None
        table = Table(
            title=escape(
                f"decision time per step on {scenario} "
                f"({platform.processor() or platform.machine()}, "
                f"python {platform.python_version()})"
            )
        )
        for col in ("method", "steps", "median ms", "p95 ms", "mean ms", "wall s/step"):
            table.add_column(col, justify="right")
        for m in names:
            r = bench_step(scenario, m, steps, seed)
            table.add_row(
                escape(m),
                f"{r['steps']:.0f}",
                f"{r['median_ms']:.2f}",
                f"{r['p95_ms']:.2f}",
                f"{r['mean_ms']:.2f}",
                f"{r['wall_s_per_step']:.3f}",
            )
        console.print(table)
