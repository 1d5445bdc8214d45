"""``crsaet experiment`` and ``crsaet report``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from crsaet.errors import Interrupted, MethodError, signal_seen, unwrapped_interrupts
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
                "(the benchmark suite) | suite:FAMILY | separation | separation-paper | "
                "separation-baselines | separation-sensitivity (guarantee on against off) | "
                "learned | suite-learned (crs-aet-learned+ against crs-aet+) | "
                "suite-candidates (the suite's methods and crs-aet-learned+)"
            ),
        ],
        runs: Annotated[int, typer.Option(min=1, help="Seeds 0..runs-1 (1 or more)")] = 30,
        first_seed: Annotated[
            int, typer.Option(min=0, help="First seed, 0 or more (tune on 1000+)")
        ] = 0,
        jobs: Annotated[int, typer.Option(min=1, help="Local worker processes (1 or more)")] = 2,
        db: Annotated[Path, typer.Option(help="Results database")] = Path("results.sqlite"),
        out: Annotated[Path | None, typer.Option(help="Write the report here")] = None,
        executor: Annotated[ExecutorKind, typer.Option(help="local or dask")] = (
            ExecutorKind.LOCAL
        ),
        address: Annotated[str | None, typer.Option(help="Dask scheduler address")] = None,
        figures: Annotated[bool, typer.Option(help="Draw figures in the report")] = True,
    ) -> None:
        """Run a seeded Monte Carlo study (resumable) and optionally report it.

        Exit status 1 when any run failed (the report is still written), 130 or 143 when
        interrupted (every finished run is kept; the same command resumes).
        """
        from crsaet.outputs import check_out_file, prepare_out_dir

        if out is not None:
            prepare_out_dir(out)
        if study == "diffusion-accuracy":
            from crsaet.experiments.prediction_study import run_prediction_study

            try:
                with unwrapped_interrupts():
                    run_prediction_study(
                        seeds=range(first_seed, first_seed + runs),
                        out_dir=out,
                        figures_dir=out if figures else None,
                        workers=jobs,
                    )
            except KeyboardInterrupt:
                raise Interrupted(
                    "the diffusion-accuracy study keeps no partial results; run the same "
                    "command again",
                    signal_seen(),
                ) from None
            return
        from crsaet.experiments.paper import resolve_studies
        from crsaet.experiments.report import write_report
        from crsaet.experiments.runner import check_dask, check_jobs, run_specs, seeds_for
        from crsaet.experiments.store import ResultStore

        studies = resolve_studies(study)
        seeds = seeds_for(runs, first_seed)
        specs = [s for st in studies for s in st.specs(seeds)]
        check_out_file(db, "--db")
        if executor is ExecutorKind.DASK:
            check_dask(address)
        else:
            check_jobs(specs, jobs)  # before anything is written
        n_methods = sum(len(st.methods) for st in studies)
        console.print(
            escape(
                f"{study}: {n_methods} methods x {len(seeds)} seeds = {len(specs)} missions"
                + (f" over {len(studies)} studies" if len(studies) > 1 else "")
            ),
            highlight=False,
        )
        with ResultStore(db) as store:
            store.check_writable()
            try:
                with (
                    unwrapped_interrupts(),
                    Progress(
                        TextColumn("[bold]{task.description}"),
                        BarColumn(),
                        MofNCompleteColumn(),
                        TextColumn("{task.fields[info]}"),
                        TimeRemainingColumn(),
                        console=console,
                    ) as bar,
                ):
                    task = bar.add_task(escape(study), total=len(specs), info="")

                    def show(p: object) -> None:
                        from crsaet.experiments.runner import Progress as P

                        assert isinstance(p, P)
                        bar.update(
                            task,
                            completed=p.done + p.skipped,
                            info=f"failed {p.failed}, resumed {p.skipped}",
                        )

                    prog = run_specs(
                        specs,
                        store,
                        jobs=jobs,
                        executor=executor,
                        address=address,
                        on_progress=show,
                    )
            except KeyboardInterrupt:
                # count what the database holds: a run stored just before the signal may not
                # have reached the progress display yet
                kept = sum(store.is_done(s.key) for s in specs)
                raise Interrupted(
                    f"{kept} of {len(specs)} runs are stored in {db}; run the same command "
                    "again to resume (finished runs are skipped)",
                    signal_seen(),
                ) from None
            console.print(
                escape(
                    f"{prog.done} runs done, {prog.skipped} already in {db}, {prog.failed} failed"
                ),
                highlight=False,
            )
            if out is not None:
                path = write_report(studies, store, out, figures=figures, progress=console)
                console.print(escape(f"report: {path}"), highlight=False)
        if prog.failed:
            console.print(
                escape(
                    f"error: {prog.failed} of {len(specs)} runs failed; each is stored with its "
                    f"traceback in {db}, and rerunning the same command retries them"
                ),
                highlight=False,
            )
            raise typer.Exit(1)

    @app.command()
    def report(
        db: Annotated[Path, typer.Option(help="Results database")] = Path("results.sqlite"),
        out: Annotated[Path, typer.Option(help="Output folder")] = Path("report"),
        study: Annotated[str | None, typer.Option(help="Only this study or group")] = None,
        figures: Annotated[bool, typer.Option(help="Draw figures")] = True,
        baseline: Annotated[
            str | None,
            typer.Option(help="Suite leaderboard: pair every method against this one"),
        ] = None,
    ) -> None:
        """Tables (Markdown, CSV) and figures of the studies stored in a database."""
        from crsaet.errors import StoreError
        from crsaet.experiments.paper import all_studies, resolve_studies
        from crsaet.experiments.report import write_report
        from crsaet.experiments.store import ResultStore
        from crsaet.experiments.suite import suite_methods
        from crsaet.outputs import prepare_out_dir

        if not db.is_file():
            raise StoreError(f"--db {db}: no such results database; run `crsaet experiment` first")
        if study:
            resolve_studies(study)
        with ResultStore(db, readonly=True) as store:
            names = store.studies()
            studies = (
                resolve_studies(study)
                if study
                else [s for n, s in all_studies().items() if n in names]
            )
            if baseline is not None and baseline not in (known := suite_methods(studies)):
                raise MethodError(
                    f"--baseline {baseline}: not a method of the suite studies reported "
                    f"(choose one of: {', '.join(known) or 'none; report a suite group'})"
                )
            prepare_out_dir(out)
            path = write_report(
                studies, store, out, figures=figures, progress=console, baseline=baseline
            )
        console.print(escape(f"report: {path}"), highlight=False)
