"""``crsaet eval-prediction``: the prediction-accuracy study (paper Tables 10-11, Fig. 5, 15)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

if TYPE_CHECKING:
    from crsaet.prediction.evaluation import PredictionStudyResult

console = Console()


def render(result: PredictionStudyResult) -> list[Table]:
    """The study's tables as rich tables (Table 10 with references, Table 11)."""
    from crsaet.prediction.evaluation import pm

    tables = []
    for title, groups in (
        ("Table 10: prediction accuracy of the diffusion variants", ("10", "ref")),
        ("Table 11 (prediction side): gamma, directional sigma_theta = pi/6", ("11",)),
    ):
        t = Table(title=title, title_justify="left")
        t.add_column("Variant", no_wrap=True)
        t.add_column("Direction acc. (%)", justify="right")
        t.add_column("1-step RMSE (m)", justify="right")
        t.add_column("3-step RMSE (m)", justify="right")
        t.add_column("3-step wins vs iso.", justify="right")
        for r in result.rows:
            if r.table not in groups:
                continue
            has_iso = any(x.label == "isotropic" for x in result.rows)
            w, n = result.paired_wins(r.label) if has_iso else (0, 0)
            t.add_row(
                r.label + (" (ref.)" if r.table == "ref" else ""),
                pm(r.direction_accuracy, r.ci95(r.seed_accuracy)),
                pm(r.rmse_1, r.ci95(r.seed_rmse_1)),
                pm(r.rmse_3, r.ci95(r.seed_rmse_3)),
                f"{w}/{n}",
            )
        tables.append(t)
    return tables


def register(app: typer.Typer) -> None:
    """Add the ``eval-prediction`` command to ``app``."""

    @app.command("eval-prediction")
    def eval_prediction(
        seeds: Annotated[int, typer.Option(min=1, help="Chases (seeds 0..N-1, 1 or more)")] = 30,
        out: Annotated[
            Path | None, typer.Option(help="Write prediction_study.md and .csv here")
        ] = None,
        figures: Annotated[
            Path | None, typer.Option(help="Write Fig. 5 and Fig. 15 (PNG) here")
        ] = None,
        workers: Annotated[int, typer.Option(min=1, help="Worker processes (1 or more)")] = 1,
    ) -> None:
        """Direction accuracy and 1-/3-step position RMSE of the diffusion variants on
        simulated evasive chases (paper Table 10) and their gamma sensitivity (Table 11)."""
        from crsaet.errors import Interrupted, signal_seen
        from crsaet.outputs import prepare_out_dir
        from crsaet.prediction.evaluation import run_prediction_study

        if out is not None:
            prepare_out_dir(out)
        if figures is not None:
            prepare_out_dir(figures, "--figures")
        try:
            with console.status(f"running {seeds} chases ..."):
                result = run_prediction_study(
                    seeds=range(seeds), out_dir=out, figures_dir=figures, workers=workers
                )
        except KeyboardInterrupt:
            raise Interrupted(
                "the prediction study keeps no partial results; run the same command again",
                signal_seen(),
            ) from None
        s = result.settings
        console.print(
            f"{len(result.seeds)} chases x {s.n_uavs} UAVs x {s.steps} steps, "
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
