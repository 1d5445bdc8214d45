"""``crsaet experiment`` and ``crsaet report``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from crsaet.experiments.runner import ExecutorKind

console = Console(stderr=True)


def register(app: typer.Typer) -> None:
    @app.command()
    def experiment(
        study: Annotated[
            str,
            typer.Argument(
                help="paper | prediction | scenario1 | scenario2 | scenario3 | gamma | "
                "propagation | connectivity | multi-entry | diffusion-accuracy | suite "
                "(the benchmark suite) | suite:FAMILY"
            ),
        ],
        runs: Annotated[int, typer.Option(help="Seeds 0..runs-1")] = 30,
        first_seed: Annotated[int, typer.Option(help="First seed (tune on 1000+)")] = 0,
        jobs: Annotated[int, typer.Option(help="Local worker processes")] = 2,
        db: Annotated[Path, typer.Option(help="Results database")] = Path("results.sqlite"),
        out: Annotated[Path | None, typer.Option(help="Write the report here")] = None,
        executor: Annotated[ExecutorKind, typer.Option(help="local or dask")] = (
            ExecutorKind.LOCAL
        ),
        address: Annotated[str | None, typer.Option(help="Dask scheduler address")] = None,
        figures: Annotated[bool, typer.Option(help="Draw figures in the report")] = True,
    ) -> None:
        """Run a seeded Monte Carlo study (resumable) and optionally report it."""
        if study == "diffusion-accuracy":
            from crsaet.prediction.evaluation import run_prediction_study

            run_prediction_study(
                seeds=range(first_seed, first_seed + runs),
                out_dir=out,
                figures_dir=out if figures else None,
            )
            return
        from crsaet.experiments.paper import resolve_studies
        from crsaet.experiments.report import write_report
        from crsaet.experiments.runner import run_specs, seeds_for
        from crsaet.experiments.store import ResultStore

        studies = resolve_studies(study)
        seeds = seeds_for(runs, first_seed)
        specs = [s for st in studies for s in st.specs(seeds)]
        with ResultStore(db) as store:
            with Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[info]}"),
                TimeRemainingColumn(),
                console=console,
            ) as bar:
                task = bar.add_task(study, total=len(specs), info="")

                def show(p: object) -> None:
                    from crsaet.experiments.runner import Progress as P

                    assert isinstance(p, P)
                    bar.update(
                        task,
                        completed=p.done + p.skipped,
                        info=f"failed {p.failed}, resumed {p.skipped}",
                    )

                prog = run_specs(
                    specs, store, jobs=jobs, executor=executor, address=address, on_progress=show
                )
            console.print(
                f"{prog.done} runs done, {prog.skipped} already in {db}, {prog.failed} failed"
            )
            if out is not None:
                path = write_report(studies, store, out, figures=figures)
                console.print(f"report: {path}")
        if prog.failed:
            console.print(
                "[yellow]failed runs are stored with their traceback; rerun the "
                "same command to retry them[/]"
            )

    @app.command()
    def report(
        db: Annotated[Path, typer.Option(help="Results database")] = Path("results.sqlite"),
        out: Annotated[Path, typer.Option(help="Output folder")] = Path("report"),
        study: Annotated[str | None, typer.Option(help="Only this study or group")] = None,
        figures: Annotated[bool, typer.Option(help="Draw figures")] = True,
    ) -> None:
        """Tables (Markdown, CSV) and figures of the studies stored in a database."""
        from crsaet.errors import StoreError
        from crsaet.experiments.paper import all_studies, resolve_studies
        from crsaet.experiments.report import write_report
        from crsaet.experiments.store import ResultStore

        if not db.is_file():
            raise StoreError(f"{db}: no such results database; run `crsaet experiment` first")
        with ResultStore(db) as store:
            names = store.studies()
            studies = (
                resolve_studies(study)
                if study
                else [s for n, s in all_studies().items() if n in names]
            )
            path = write_report(studies, store, out, figures=figures)
        console.print(f"report: {path}")
