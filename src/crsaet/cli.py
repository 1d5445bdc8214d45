"""The ``crsaet`` command: a thin shell that builds the same objects as the library."""

from __future__ import annotations

import json
import sys
import tomllib
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from crsaet.errors import CrsAetError, MethodError

app = typer.Typer(
    name="crsaet",
    help="Cooperative search for evasive targets by fixed-wing UAV swarms (CRS-AET).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()
err_console = Console(stderr=True)


def parse_overrides(items: list[str] | None) -> dict[str, Any]:
    """``["planner.w_assign=20", "prediction.kind=isotropic"]`` -> nested dict.

    Values are read as TOML values (numbers, booleans, strings, arrays); a bare word is a
    string.
    """
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise MethodError(f"--set {item!r}: expected KEY=VALUE, e.g. planner.w_assign=20")
        key, raw = item.split("=", 1)
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        node = out
        parts = key.strip().split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return out


ScenarioArg = Annotated[str, typer.Argument(help="Built-in scenario name or path to a .toml")]
SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", help="Method override KEY=VALUE, e.g. planner.w_assign=20"),
]


@app.command()
def run(
    scenario: ScenarioArg,
    method: Annotated[str, typer.Option(help="Method preset (see `crsaet methods`)")] = "crs-aet+",
    seed: Annotated[int, typer.Option(help="Run seed")] = 0,
    out: Annotated[Path, typer.Option(help="Output folder")] = Path("runs/latest"),
    max_steps: Annotated[int | None, typer.Option(help="Override max_steps")] = None,
    overrides: SetOpt = None,
    plot: Annotated[bool, typer.Option(help="Write trajectories.png")] = True,
) -> None:
    """Simulate one mission and write result.json, trajectory.npz and trajectories.png."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from crsaet.scenarios import resolve
    from crsaet.sim.engine import Mission, StepInfo
    from crsaet.sim.methods import get_method

    sc = resolve(scenario)
    m = get_method(method, parse_overrides(overrides))
    mission = Mission(sc, m, seed, record=True, max_steps=max_steps)
    out.mkdir(parents=True, exist_ok=True)
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        console=err_console,
        transient=True,
        disable=not sys.stderr.isatty(),
    ) as prog:
        task = prog.add_task(
            f"{sc.name} / {m.name} / seed {seed}", total=mission.max_steps, info=""
        )

        def on_step(info: StepInfo) -> None:
            prog.update(
                task,
                advance=1,
                info=f"found {info.detected}/{sc.n_targets}  coverage {100 * info.coverage:.1f}%",
            )

        result = mission.run(on_step)
    (out / "result.json").write_text(json.dumps(result.to_dict(), indent=2) + "\n")
    assert mission.recorder is not None
    mission.recorder.save(out / "trajectory.npz")
    if plot:
        from crsaet.sim.recorder import load_trajectory
        from crsaet.viz.trajectories import plot_trajectories

        plot_trajectories(
            sc,
            load_trajectory(out / "trajectory.npz"),
            out / "trajectories.png",
            title=f"{sc.name} - {m.name} - seed {seed}",
        )
    table = Table(
        title=f"{sc.name} / {m.name} / seed {seed}"
        + (" (reference: reads the truth)" if result.reference else "")
    )
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_row("found all", str(result.found_all))
    table.add_row("steps to all", str(result.steps_to_all))
    table.add_row("detection steps", ", ".join(str(s) for s in result.detection_steps))
    table.add_row("coverage", f"{100 * result.coverage_final:.2f} %")
    table.add_row(
        "decision time (median / p95)",
        f"{result.step_time_ms['median']:.1f} / {result.step_time_ms['p95']:.1f} ms",
    )
    sep = result.min_separation_m
    table.add_row("min separation", "-" if sep is None else f"{sep:.0f} m")
    table.add_row("no-fly-zone entries", str(result.nfz_entries))
    table.add_row("assignment conflicts", str(result.assignment_conflicts))
    console.print(table)
    console.print(
        f"wrote {out}/result.json, trajectory.npz" + (", trajectories.png" if plot else "")
    )


@app.command()
def scenarios() -> None:
    """List the built-in scenarios."""
    from crsaet.scenarios import builtin_names, resolve

    table = Table(title="built-in scenarios")
    for col in ("name", "UAVs", "targets", "zones", "description"):
        table.add_column(col)
    for name in builtin_names():
        s = resolve(name)
        table.add_row(
            name, str(s.n_uavs), str(s.n_targets), str(len(s.no_fly_zones)), s.description
        )
    console.print(table)


@app.command()
def validate(path: Annotated[Path, typer.Argument(help="Scenario TOML file")]) -> None:
    """Check a scenario file; print "ok" or every problem with its key path."""
    from crsaet.config import load_scenario

    s = load_scenario(path)
    console.print(
        f"ok: {s.name} ({s.n_uavs} UAVs, {s.n_targets} targets, {len(s.no_fly_zones)} no-fly zones)"
    )


@app.command()
def methods() -> None:
    """List the method presets with their stages."""
    from crsaet.sim.methods import PRESETS

    table = Table(title="method presets")
    for col in ("name", "prediction", "allocation", "planner", "description"):
        table.add_column(col)
    for name, m in PRESETS.items():
        table.add_row(
            name,
            m.prediction.kind.value,
            m.allocation.kind.value,
            m.planner.kind.value,
            m.description,
        )
    console.print(table)


def _register_optional() -> None:
    """Commands contributed by subpackages."""
    from importlib import import_module

    for mod in (
        "crsaet.prediction.cli",
        "crsaet.experiments.cli",
        "crsaet.experiments.suite_cli",
        "crsaet.bench",
    ):
        try:
            module = import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:
                raise
            continue
        module.register(app)


_register_optional()


def main() -> None:
    """Entry point: user errors print one clear message and exit 2."""
    try:
        app(standalone_mode=False)
    except CrsAetError as exc:
        err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
        raise SystemExit(2) from None
    except typer.Abort:
        raise SystemExit(130) from None
    except Exception as exc:  # click usage errors
        import click

        if isinstance(exc, click.ClickException):
            exc.show()
            raise SystemExit(exc.exit_code) from None
        raise


if __name__ == "__main__":
    main()
