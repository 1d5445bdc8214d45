"""``crsaet bench``: decision-time, env and scale benchmarks (also run by ``benchmarks/``).

Timings are measured and reported, never asserted in tests.
"""

from __future__ import annotations

import platform
import time
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from crsaet import parallel
from crsaet.config import DEFAULT_METHOD

console = Console()


def bench_step(scenario: str, method: str, steps: int, seed: int = 0) -> dict[str, float]:
    """Run a mission for ``steps`` steps and summarise its per-step decision times [ms].

    ``first_ms`` is the first step's: in a fresh process it includes importing numba and
    loading (or, on a first run on the machine, compiling) the diffusion kernel.
    """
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
        "first_ms": float(t[0]),
        "median_ms": float(np.median(t)),
        "p95_ms": float(np.percentile(t, 95)),
        "mean_ms": float(t.mean()),
        "wall_s_per_step": wall / max(t.size, 1),
    }


def env_scenario(n_uavs: int, cells: int, n_targets: int = 5, cell_size: float = 60.0) -> Any:
    """A square scenario of ``cells x cells`` cells for the throughput benchmark.

    The UAVs start evenly spaced along the southern border heading north (as in the paper's
    layouts); the targets sit at fixed, evenly spread positions, moving at 8 m/s. No zones.
    """
    from crsaet.config import Scenario

    side = cells * cell_size
    xs = np.linspace(0.05 * side, 0.95 * side, n_uavs) if n_uavs > 1 else [0.5 * side]
    golden = 0.6180339887498949
    targets = [
        {
            "position": [
                side * (0.15 + 0.7 * ((j * golden) % 1.0)),
                side * (0.3 + 0.6 * j / max(n_targets, 1)),
            ],
            "speed": 8.0,
            "heading": float(j),
        }
        for j in range(n_targets)
    ]
    return Scenario.model_validate(
        {
            "name": f"bench-{n_uavs}uav-{cells}x{cells}",
            "area": {"size": [side, side], "cells": [cells, cells]},
            "uavs": [{"position": [float(x), 100.0], "heading": np.pi / 2} for x in xs],
            "targets": targets,
        }
    )


ENV_WARMUP = 100
"""Untimed env steps before :func:`bench_env`'s clocks start."""


class EnvKind(StrEnum):
    """The envs ``crsaet bench env --kind`` times."""

    PARALLEL = "parallel"
    """PettingZoo's parallel env, one agent per UAV."""
    GYM = "gym"
    """The centralised Gymnasium env."""


def bench_env(
    scenario: Any,
    steps: int,
    seed: int = 0,
    kind: EnvKind | str = EnvKind.PARALLEL,
    warmup: int = ENV_WARMUP,
    options: dict[str, Any] | None = None,
) -> dict[str, float]:
    """Env steps per second with uniformly random turn commands.

    The step includes the world step, sensing, fusion, communication and the observations
    (no planner: the actions come from the agent); resets between episodes are included in
    the totals and also reported on their own. ``warmup`` untimed steps come first, on the
    same env (a process's first steps load more of the compiled kernels from their cache
    and fill the step model's tables, once).

    Args:
        scenario: a name, path or :class:`~crsaet.config.Scenario`.
        steps: env steps to time.
        seed: seeds the random actions and the first episode (episode ``e`` has seed
            ``seed + e``).
        kind: ``"parallel"`` (PettingZoo, one agent per UAV) or ``"gym"`` (centralised).
        warmup: untimed steps before the clocks start (episode seeds after the timed ones).
        options: the env's options (docs/env.md, "Options"), e.g. ``{"safety": False}``.
    """
    from crsaet.env import parallel_env
    from crsaet.env.search import SearchEnv

    kind = EnvKind(kind)  # a ValueError names the value
    if steps < 1 or warmup < 0:
        raise ValueError(f"steps must be at least 1 and warmup at least 0, got {steps}, {warmup}")
    rng = np.random.default_rng(seed)
    opts = options or {}
    env: Any = (
        parallel_env(scenario, **opts) if kind is EnvKind.PARALLEL else SearchEnv(scenario, **opts)
    )
    mt = env.core.max_turn
    n = env.core.n_uavs

    def run(total: int, first_seed: int) -> tuple[int, int, float]:
        done, episodes, reset_s = 0, 0, 0.0
        while done < total:
            t = time.perf_counter()
            env.reset(seed=first_seed + episodes)
            reset_s += time.perf_counter() - t
            episodes += 1
            if kind is EnvKind.PARALLEL:
                while env.agents and done < total:
                    env.step({a: rng.uniform(-mt, mt, 1) for a in env.agents})
                    done += 1
            else:
                end = False
                while not end and done < total:
                    _, _, term, trunc, _ = env.step(rng.uniform(-mt, mt, n))
                    end = term or trunc
                    done += 1
        return done, episodes, reset_s

    if warmup:
        run(warmup, seed + 1_000_000)
    t_wall, t_cpu = time.perf_counter(), time.process_time()
    done, episodes, reset_s = run(steps, seed)
    wall = time.perf_counter() - t_wall
    cpu = time.process_time() - t_cpu
    return {
        "steps": float(done),
        "episodes": float(episodes),
        "steps_per_s": done / wall,
        "steps_per_cpu_s": done / cpu,
        "steps_per_s_without_resets": done / max(wall - reset_s, 1e-12),
        "reset_ms": reset_s / episodes * 1e3,
    }


ENV_SIZES: dict[str, tuple[str | tuple[int, int, int], int]] = {
    "7x1e4": ("scenario1", 3000),
    "50x1e6": ((50, 1000, 5), 30),
    "4x40x40": ((4, 40, 1), 3000),
}
"""The benchmark's sizes: (built-in scenario, or (UAVs, cells per side, targets)), steps."""


def load_average() -> str:
    try:
        import os

        one, five, fifteen = os.getloadavg()
        return f"load {one:.2f} {five:.2f} {fifteen:.2f} on {os.cpu_count()} cores"
    except OSError:  # pragma: no cover - platforms without getloadavg
        return "load unknown"


def register(app: typer.Typer) -> None:
    bench = typer.Typer(help="Speed benchmarks.", no_args_is_help=True)
    app.add_typer(bench, name="bench")

    @bench.command("step")
    def step(
        scenario: Annotated[str, typer.Argument(help="Scenario")] = "scenario1",
        method: Annotated[
            list[str] | None, typer.Option(help=f"Method(s); default {DEFAULT_METHOD}, as `run`")
        ] = None,
        steps: Annotated[int, typer.Option(min=1, help="Steps per method (1 or more)")] = 60,
        seed: Annotated[int, typer.Option(min=0, help="Seed (0 or more)")] = 0,
    ) -> None:
        """Median and p95 decision time per step (prediction + allocation + planning)."""
        from crsaet.errors import MethodError
        from crsaet.scenarios import resolve
        from crsaet.sim.methods import get_method

        resolve(scenario)
        names = method or [DEFAULT_METHOD]
        for m in names:
            try:
                get_method(m)
            except MethodError as exc:
                raise MethodError(f"--method: {exc}") from None
        table = Table(
            title=escape(
                f"decision time per step on {scenario}, {parallel.threads()} threads "
                f"({platform.processor() or platform.machine()}, "
                f"python {platform.python_version()}, {load_average()})"
            )
        )
        cols = ("method", "steps", "first ms", "median ms", "p95 ms", "mean ms", "wall s/step")
        for col in cols:
            table.add_column(col, justify="right")
        for m in names:
            r = bench_step(scenario, m, steps, seed)
            table.add_row(
                escape(m),
                f"{r['steps']:.0f}",
                f"{r['first_ms']:.2f}",
                f"{r['median_ms']:.2f}",
                f"{r['p95_ms']:.2f}",
                f"{r['mean_ms']:.2f}",
                f"{r['wall_s_per_step']:.3f}",
            )
        console.print(table)

    @bench.command("env")
    def env(
        size: Annotated[
            list[str] | None, typer.Option(help=f"Sizes: {', '.join(ENV_SIZES)} (default all)")
        ] = None,
        steps: Annotated[
            int | None, typer.Option(min=1, help="Steps per size (default per size)")
        ] = None,
        kind: Annotated[
            EnvKind, typer.Option(help="parallel (PettingZoo) or gym (centralised)")
        ] = EnvKind.PARALLEL,
        seed: Annotated[int, typer.Option(min=0, help="Seed")] = 0,
    ) -> None:
        """Env steps per second with random actions (world, sensing, fusion, comms,
        observations; no planner)."""
        for name in size or []:
            if name not in ENV_SIZES:
                raise typer.BadParameter(
                    f"unknown size {name!r}; choose from {', '.join(ENV_SIZES)}",
                    param_hint="'--size'",
                )
        table = Table(
            title=f"{kind.value} env steps/s, random actions after {ENV_WARMUP} untimed steps "
            f"({platform.processor() or platform.machine()}, "
            f"python {platform.python_version()}, {load_average()})"
        )
        for col in (
            "size",
            "UAVs",
            "cells",
            "steps",
            "steps/s",
            "steps/cpu-s",
            "w/o resets",
            "reset ms",
        ):
            table.add_column(col, justify="right")
        for name in size or list(ENV_SIZES):
            spec, default_steps = ENV_SIZES[name]
            if isinstance(spec, str):
                from crsaet.scenarios import resolve

                sc = resolve(spec)
            else:
                sc = env_scenario(*spec)
            r = bench_env(sc, steps or default_steps, seed, kind)
            table.add_row(
                name,
                str(sc.n_uavs),
                f"{sc.grid.n_cells:.3g}",
                f"{r['steps']:.0f}",
                f"{r['steps_per_s']:.0f}",
                f"{r['steps_per_cpu_s']:.0f}",
                f"{r['steps_per_s_without_resets']:.0f}",
                f"{r['reset_ms']:.1f}",
            )
        console.print(table)

    @bench.command("scale")
    def scale(
        uavs: Annotated[
            list[int] | None,
            typer.Option(help="Fleet size(s) (default 7 20 50 100 200)"),
        ] = None,
        cells: Annotated[
            list[int] | None,
            typer.Option(help="Cells per side, 60 m each (default 100 300 1000)"),
        ] = None,
        steps: Annotated[int, typer.Option(min=1, help="Steps per configuration")] = 5,
        method: Annotated[str, typer.Option(help="Method preset")] = DEFAULT_METHOD,
        seed: Annotated[int, typer.Option(min=0, help="Scenario and run seed")] = 0,
        out: Annotated[Path, typer.Option(help="Folder for scale.csv and scale.png")] = Path(
            "runs/bench-scale"
        ),
    ) -> None:
        """Wall s/step, decision ms/step and peak memory over UAVs x grid, each
        configuration in a fresh process; writes scale.csv and a log-log plot scale.png."""
        from crsaet.bench.scale import CELLS, UAVS, plot, run_table, write_csv
        from crsaet.errors import MethodError
        from crsaet.sim.methods import get_method

        try:
            get_method(method)
        except MethodError as exc:
            raise MethodError(f"--method: {exc}") from None
        for name, values in (("--uavs", uavs), ("--cells", cells)):
            bad = [v for v in values or [] if v < 1]
            if bad:
                raise typer.BadParameter(f"{name} {bad[0]}: give 1 or more")
        table = Table(
            title=escape(
                f"{method}, {steps} steps per configuration, "
                f"{parallel.threads()} threads per mission "
                f"({platform.processor() or platform.machine()}, {load_average()})"
            )
        )
        for col in ("UAVs", "cells", "wall s/step", "1st step s", "decision ms", "peak MB"):
            table.add_column(col, justify="right")
        table.add_column("status")

        def show(r: dict[str, Any]) -> None:
            ok = r["status"] == "ok"
            console.print(
                f"{r['uavs']} UAVs x {r['cells_per_side']}^2 cells: "
                + (
                    f"{r['wall_s_per_step']:.3f} s/step, {r['peak_rss_mb']:.0f} MB"
                    if ok
                    else escape(r["status"])
                )
            )
            table.add_row(
                str(r["uavs"]),
                f"{r['cells_per_side']}^2",
                f"{r['wall_s_per_step']:.3f}" if ok else "",
                f"{r['first_step_s']:.3f}" if ok else "",
                f"{r['decision_ms_median']:.1f}" if ok else "",
                f"{r['peak_rss_mb']:.0f}" if ok else "",
                "ok" if ok else escape(r["status"].split(":")[0]),
            )

        rows = run_table(uavs or list(UAVS), cells or list(CELLS), method, steps, seed, show)
        write_csv(rows, out / "scale.csv")
        drawn = plot(rows, out / "scale.png", f"{method}, {steps} steps, {load_average()}")
        console.print(table)
        console.print(f"wrote {out / 'scale.csv'}" + (f" and {out / 'scale.png'}" if drawn else ""))
