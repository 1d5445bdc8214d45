"""``crsaet eval-prediction``: the prediction-accuracy study (paper Tables 9-11, Fig. 5, 15)."""

from __future__ import annotations

import os
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

if TYPE_CHECKING:
    from crsaet.experiments.prediction_tables import PredictionStudyResult

console = Console()


class TargetSource(StrEnum):
    SIMULATED = "simulated"
    SDD = "sdd"


def render(result: PredictionStudyResult) -> list[Table]:
    """The study's tables as rich tables (Table 9, Table 10 with references, Table 11)."""
    from crsaet.experiments.prediction_tables import pm

    tables = []
    n = len(result.seeds)
    if any(r.table == "9" for r in result.rows):
        t = Table(
            title=f"Table 9: environment representation ({result.targets})", title_justify="left"
        )
        for col in (
            "Representation",
            "Loc. error (m)",
            "Conv. steps",
            "Converged",
            "Coverage eff. (%)",
        ):
            t.add_column(col, justify="left" if col == "Representation" else "right")
        for r in result.rows:
            if r.table == "9":
                t.add_row(
                    r.label,
                    pm(r.localisation, r.ci95(r.seed_localisation)),
                    pm(r.convergence, r.ci95(r.seed_convergence)),
                    f"{r.converged}/{n}",
                    pm(r.mass, r.ci95(r.seed_mass)),
                )
        tables.append(t)
    for title, groups in (
        (
            f"Table 10: prediction accuracy of the diffusion variants ({result.targets})",
            ("10", "ref"),
        ),
        ("Table 11 (prediction side): gamma, directional sigma_theta = pi/6", ("11",)),
    ):
        if not any(r.table in groups for r in result.rows):
            continue
        t = Table(title=title, title_justify="left")
        t.add_column("Variant", no_wrap=True)
        t.add_column("Direction acc. (%)", justify="right")
        t.add_column("1-step RMSE (m)", justify="right")
        t.add_column("3-step RMSE (m)", justify="right")
        t.add_column("3-step wins vs iso.", justify="right")
        has_iso = any(x.label == "isotropic" for x in result.rows)
        for r in result.rows:
            if r.table not in groups:
                continue
            w, k = result.paired_wins(r.label) if has_iso else (0, 0)
            t.add_row(
                r.label + (" (ref.)" if r.table == "ref" else ""),
                pm(r.direction_accuracy, r.ci95(r.seed_accuracy)),
                pm(r.rmse_1, r.ci95(r.seed_rmse_1)),
                pm(r.rmse_3, r.ci95(r.seed_rmse_3)),
                f"{w}/{k}",
            )
        tables.append(t)
    return tables


def sdd_root(option: Path | None) -> Path:
    """The SDD root from ``--sdd-root`` or ``$CRSAET_SDD_ROOT``; an error naming both if unset."""
    from crsaet.errors import CrsAetError
    from crsaet.world.recorded import SDD_ROOT_ENV, sdd_files

    raw = option if option is not None else os.environ.get(SDD_ROOT_ENV)
    if not raw:
        raise CrsAetError(
            f"--targets sdd needs the Stanford Drone Dataset: give --sdd-root DIR or set "
            f"{SDD_ROOT_ENV} (docs/prediction.md says where to get it)"
        )
    root = Path(raw).expanduser()
    if not root.is_dir() or not sdd_files(root):
        raise CrsAetError(
            f"--sdd-root {root}: no <scene>/<video>/annotations.txt under it; give the root of "
            "an SDD copy"
        )
    return root


def register(app: typer.Typer) -> None:
    """Add the ``eval-prediction`` command to ``app``."""

    @app.command("eval-prediction")
    def eval_prediction(
        seeds: Annotated[int, typer.Option(min=1, help="Chases (seeds 0..N-1, 1 or more)")] = 30,
        out: Annotated[
            Path | None, typer.Option(help="Write the tables (.md and .csv) here")
        ] = None,
        figures: Annotated[
            Path | None, typer.Option(help="Write Fig. 5 and Fig. 15 (PNG) here")
        ] = None,
        workers: Annotated[int, typer.Option(min=1, help="Worker processes (1 or more)")] = 1,
        targets: Annotated[
            TargetSource, typer.Option(help="simulated evaders, or replayed SDD tracks")
        ] = TargetSource.SIMULATED,
        sdd_root_opt: Annotated[
            Path | None,
            typer.Option("--sdd-root", help="SDD root folder (default: $CRSAET_SDD_ROOT)"),
        ] = None,
        db: Annotated[
            Path | None, typer.Option(help="Results database (resumable); default: temporary")
        ] = None,
        evade: Annotated[
            bool,
            typer.Option(
                "--evade",
                help="--targets sdd: layer evasion (Eq. 4-6) on the replayed tracks "
                "(simulated targets always evade)",
            ),
        ] = False,
    ) -> None:
        """Tables 9, 10 and 11 of the prediction variants on chases simulated with the
        mission's world, sensing and comms: simulated evasive targets or replayed SDD tracks."""
        from crsaet.errors import CrsAetError, Interrupted, signal_seen, unwrapped_interrupts
        from crsaet.experiments.prediction_study import (
            StudySettings,
            default_variants,
            learned_variants,
            run_prediction_study,
            sdd_settings,
            table9_variants,
            table10_variants,
        )
        from crsaet.outputs import check_out_file, prepare_out_dir

        if out is not None:
            prepare_out_dir(out)
        if figures is not None:
            prepare_out_dir(figures, "--figures")
        if db is not None:
            check_out_file(db, "--db")
        if targets is TargetSource.SDD:
            settings = sdd_settings(str(sdd_root(sdd_root_opt)), evade=evade)
            variants = table9_variants() + table10_variants() + learned_variants()
            name = "prediction_study_sdd_evade" if evade else "prediction_study_sdd"
        elif evade:
            raise CrsAetError(
                "--evade layers evasion on replayed tracks; give --targets sdd (simulated "
                "targets always evade)"
            )
        else:
            settings, variants, name = StudySettings(), default_variants(), "prediction_study"
        try:
            with console.status(f"running {seeds} chases ..."), unwrapped_interrupts():
                result = run_prediction_study(
                    seeds=range(seeds),
                    out_dir=out,
                    figures_dir=figures,
                    workers=workers,
                    settings=settings,
                    variants=variants,
                    db=db,
                    name=name,
                )
        except KeyboardInterrupt:
            kept = (
                f"finished runs are kept in {db}"
                if db is not None
                else "nothing is kept without --db"
            )
            raise Interrupted(
                f"the prediction study stopped; {kept}; run the same command again", signal_seen()
            ) from None
        s = result.settings
        console.print(
            f"{len(result.seeds)} chases x {s.n_uavs} UAVs x {s.steps} steps ({result.targets}), "
            f"{100 * result.evasion_share:.1f}% of scored moves are evasions, "
            f"{result.elapsed:.1f} s"
        )
        for t in render(result):
            console.print(t)
        console.print("± : 95% interval of the mean over seeds; see docs/prediction.md")
        if out is not None:
            console.print(escape(f"tables written to {out}"), highlight=False)
        if figures is not None:
            console.print(escape(f"figures written to {figures}"), highlight=False)

    @app.command("map-evolution")
    def map_evolution_cmd(
        out: Annotated[Path, typer.Option(help="PNG to write")] = Path("fig14_map_evolution.png"),
        scenario: Annotated[
            str, typer.Option(help="Built-in scenario name or path to a .toml")
        ] = "prediction",
        seed: Annotated[int, typer.Option(min=0, help="Run seed (0 or more)")] = 0,
        steps: Annotated[
            str, typer.Option(help="Comma-separated steps, one row each (the paper's: 10,30,50)")
        ] = "10,30,50",
        targets: Annotated[
            TargetSource,
            typer.Option(help="replayed SDD tracks with evasion on top, or simulated evaders"),
        ] = TargetSource.SDD,
        sdd_root_opt: Annotated[
            Path | None,
            typer.Option("--sdd-root", help="SDD root folder (default: $CRSAET_SDD_ROOT)"),
        ] = None,
    ) -> None:
        """Fig. 14: the fleet's probability maps at a few steps of a crs-aet+ mission,
        grid-only (no prediction) against graph-enhanced (DG-Prediction)."""
        from crsaet.errors import CrsAetError
        from crsaet.experiments.map_evolution import (
            map_evolution,
            sdd_scenario,
            write_map_evolution,
        )
        from crsaet.outputs import check_out_file
        from crsaet.scenarios import resolve

        try:
            wanted = [int(s) for s in steps.split(",") if s.strip()]
        except ValueError:
            raise CrsAetError(
                f"--steps {steps!r}: give comma-separated whole steps, e.g. 10,30,50"
            ) from None
        check_out_file(out, "--out")
        sc = resolve(scenario)
        if targets is TargetSource.SDD:
            sc = sdd_scenario(sc, str(sdd_root(sdd_root_opt)), seed)
        with console.status("running 2 missions ..."):
            evolution = map_evolution(sc, seed, wanted)
        path = write_map_evolution(evolution, out)
        ran = ", ".join(f"{label} {n} steps" for label, n in evolution.steps.items())
        console.print(escape(f"wrote {path} ({sc.name}, seed {seed}: {ran})"), highlight=False)
