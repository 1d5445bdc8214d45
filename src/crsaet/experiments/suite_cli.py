"""``crsaet generate`` (scenario families) and ``crsaet bound`` (perfect-information bound)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from crsaet.outputs import write_text

console = Console()
err_console = Console(stderr=True)


def register(app: typer.Typer) -> None:
    @app.command()
    def generate(
        family: Annotated[
            str | None, typer.Argument(help="Scenario family (see --list)", show_default=False)
        ] = None,
        seed: Annotated[int, typer.Option(help="Generator seed")] = 0,
        out: Annotated[Path | None, typer.Option(help="Write the scenario TOML here")] = None,
        list_: Annotated[
            bool, typer.Option("--list", help="Print the families, one per line")
        ] = False,
        uavs: Annotated[int, typer.Option(help="scale family: UAVs")] = 20,
        cells: Annotated[int, typer.Option(help="scale family: cells per side (60 m)")] = 300,
        targets: Annotated[
            int | None, typer.Option(help="scale family: targets (default 0.6 x UAVs)")
        ] = None,
    ) -> None:
        """Write one scenario of a family; the same family and seed give the same file."""
        from crsaet.config import dump_scenario
        from crsaet.errors import ScenarioError
        from crsaet.scenarios.generate import FAMILIES, generate, scale_scenario

        if list_:
            for name, fam in FAMILIES.items():
                typer.echo(f"{name}\t{fam.description}")
            typer.echo(
                "scale\tparametric scale layout: --uavs along the south edge heading north, "
                "--cells x --cells cells of 60 m, random 8 m/s targets"
            )
            return
        if family is None:
            raise ScenarioError("give a FAMILY (list them with `crsaet generate --list`)")
        if family == "scale":
            scenario = scale_scenario(uavs, cells, n_targets=targets, seed=seed)
        else:
            scenario = generate(family, seed)
        text = dump_scenario(scenario)
        if out is None:
            typer.echo(text, nl=False)
            return
        out.parent.mkdir(parents=True, exist_ok=True)
        write_text(out, text)  # a stop leaves the earlier file or none
        err_console.print(
            f"wrote {out}: {scenario.name} ({scenario.n_uavs} UAVs, {scenario.n_targets} "
            f"targets, {len(scenario.no_fly_zones)} no-fly zones)"
        )

    @app.command()
    def bound(
        scenario: Annotated[str, typer.Argument(help="Built-in scenario name or path to a .toml")],
        as_json: Annotated[bool, typer.Option("--json", help="Print strict JSON")] = False,
    ) -> None:
        """Perfect-information reference and lower bound of a scenario (docs/bound.md)."""
        from crsaet.experiments.bound import compute_bound
        from crsaet.scenarios import resolve

        sc = resolve(scenario)
        res = compute_bound(sc)
        if as_json:
            typer.echo(json.dumps(res.to_dict(), allow_nan=False))
            return
        table = Table(title=f"{sc.name}: how fast could the fleet be?")
        table.add_column("quantity")
        table.add_column("steps", justify="right")
        table.add_column("claim")

        def fmt(x: int | None) -> str:
            return "-" if x is None else str(x)

        table.add_row(
            "routing reference (bound_steps)",
            fmt(res.bound_steps),
            f"perfect information, {res.routing_solver}; not a lower bound",
        )
        table.add_row("routing relaxation", fmt(res.relaxation_steps), "lower bound of the routing")
        table.add_row(
            "causal routing reference",
            fmt(res.causal_bound_steps),
            "as the reference, a late target known only when it appears",
        )
        table.add_row(
            "lower bound", fmt(res.lower_bound_steps), "no method confirms every target sooner"
        )
        console.print(table)
        console.print(
            f"confirmation needs {res.confirm_readings} positive reading(s); target steps "
            f"{res.target_steps}; UAV sequences {res.sequences}"
        )
