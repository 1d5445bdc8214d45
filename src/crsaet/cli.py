"""The ``crsaet`` command: a thin shell that builds the same objects as the library.

One error policy (docs/user-guide.md, "Errors and exit status"):

- bad input or usage: one line ``error: ...`` on stderr, exit status 2, no traceback;
- interrupted (SIGINT, SIGTERM): what was kept and how to resume, exit status 130 or 143;
- a study in which runs failed: the report is written, then exit status 1;
- a bug (a broken invariant or any unexpected exception): the traceback, a line saying it is
  a bug, exit status 1.
"""

from __future__ import annotations

import os
import signal
import sys
import tomllib
import traceback
import warnings
from pathlib import Path
from types import FrameType
from typing import Annotated, Any, NoReturn

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from crsaet import parallel
from crsaet.config import DEFAULT_METHOD, MEMORY_LIMIT_ENV, MethodConfig, parse_bytes
from crsaet.errors import (
    ConfigDeprecationWarning,
    CrsAetError,
    Interrupted,
    InvariantError,
    MethodError,
    caused_by_interrupt,
    note_signal,
    signal_seen,
    unwrapped_interrupts,
)

app = typer.Typer(
    name="crsaet",
    help="Cooperative search for evasive targets by fixed-wing UAV swarms (CRS-AET).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()
err_console = Console(stderr=True)


@app.callback()
def _options(
    memory_limit: Annotated[
        str | None,
        typer.Option(
            "--memory-limit",
            help=f"Largest belief-map memory a scenario may need, e.g. 16GiB (default 4GiB; "
            f"also ${MEMORY_LIMIT_ENV}); also caps the memory a study's --jobs may use "
            "together (default: the machine's available memory)",
        ),
    ] = None,
    threads: Annotated[
        int | None,
        typer.Option(
            "--threads",
            min=1,
            help=f"Threads per mission, for the prediction of large maps and DC-RTO's "
            f"swarms (default: the usable cores, shared by a study's --jobs; also "
            f"${parallel.THREADS_ENV}); the results are the same with any count",
        ),
    ] = None,
) -> None:
    """Cooperative search for evasive targets by fixed-wing UAV swarms (CRS-AET)."""
    if memory_limit is not None:
        parse_bytes(memory_limit, "--memory-limit")
        os.environ[MEMORY_LIMIT_ENV] = memory_limit  # read by every scenario load and worker
    if threads is not None:
        os.environ[parallel.THREADS_ENV] = str(threads)  # read here and by every worker
    parallel.threads()  # a bad $CRSAET_THREADS is refused before anything runs


def parse_overrides(items: list[str] | None) -> dict[str, Any]:
    """``["planner.weights.w_assign=20", "prediction.kind=isotropic"]`` -> nested dict.

    Values are read as TOML values (numbers, booleans, strings, arrays); a bare word is a
    string.
    """
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise MethodError(
                f"--set {item!r}: expected KEY=VALUE, e.g. planner.weights.w_assign=20"
            )
        key, raw = item.split("=", 1)
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        node = out
        parts = key.strip().split(".")
        if not all(parts):
            raise MethodError(
                f"--set {item!r}: empty key part; write e.g. planner.weights.w_assign=20"
            )
        for p in parts[:-1]:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise MethodError(f"--set {item!r}: {p} was already given a value")
            node = nxt
        node[parts[-1]] = value
    return out


def method_from_options(name: str, overrides: list[str] | None) -> MethodConfig:
    """The ``--method`` preset with the ``--set`` overrides, errors naming the option."""
    from crsaet.sim.methods import get_method

    try:
        base = get_method(name)
    except MethodError as exc:
        raise MethodError(f"--method: {exc}") from None
    return base.with_overrides(parse_overrides(overrides), source="--set")


ScenarioArg = Annotated[str, typer.Argument(help="Built-in scenario name or path to a .toml")]
SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", help="Method override KEY=VALUE, e.g. planner.weights.w_assign=20"),
]


RUN_FILES = ("result.json", "scenario.toml", "trajectory.npz", "trajectories.png")
"""What ``crsaet run`` writes into its folder, in order (the picture unless ``--no-plot``)."""


@app.command()
def run(
    scenario: ScenarioArg,
    method: Annotated[
        str, typer.Option(help="Method preset (see `crsaet methods`)")
    ] = DEFAULT_METHOD,
    seed: Annotated[int, typer.Option(min=0, help="Run seed (0 or more)")] = 0,
    out: Annotated[Path, typer.Option(help="Output folder")] = Path("runs/latest"),
    max_steps: Annotated[
        int | None, typer.Option(min=1, help="Override max_steps (1 or more)")
    ] = None,
    overrides: SetOpt = None,
    plot: Annotated[bool, typer.Option(help="Write trajectories.png")] = True,
    record_maps: Annotated[
        int,
        typer.Option(
            min=0, help="Store every UAV's probability map every N steps (for `crsaet animate`)"
        ),
    ] = 0,
) -> None:
    """Simulate one mission; write result.json, scenario.toml, trajectory.npz, trajectories.png."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from crsaet.config import dump_scenario
    from crsaet.outputs import prepare_out_dir, replaced, write_json
    from crsaet.scenarios import resolve
    from crsaet.sim.engine import Mission, StepInfo

    sc = resolve(scenario)
    m = method_from_options(method, overrides)
    prepare_out_dir(out)
    mission = Mission(sc, m, seed, record=True, max_steps=max_steps)
    assert mission.recorder is not None
    mission.recorder.map_every = record_maps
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
            escape(f"{sc.name} / {m.name} / seed {seed}"), total=mission.max_steps, info=""
        )

        def on_step(info: StepInfo) -> None:
            prog.update(
                task,
                advance=1,
                info=f"found {info.detected}/{sc.n_targets}  coverage {100 * info.coverage:.1f}%",
            )

        try:
            with unwrapped_interrupts():
                result = mission.run(on_step)
        except KeyboardInterrupt:
            raise Interrupted(
                f"the mission was stopped before its end; nothing was written to {out}. "
                "Run the same command again (a mission always starts from step 0)",
                signal_seen(),
            ) from None
    # the folder holds one run: an earlier run's files go first, so that a stop while
    # writing leaves only this run's (and `--no-plot` no stale picture)
    files = RUN_FILES if plot else RUN_FILES[:3]
    for name in RUN_FILES:
        (out / name).unlink(missing_ok=True)
    try:
        with unwrapped_interrupts():
            with replaced(out / "result.json") as part:
                write_json(part, result.to_dict())
            with replaced(out / "scenario.toml") as part:
                part.write_text(dump_scenario(sc), encoding="utf-8")
            with replaced(out / "trajectory.npz") as part:
                mission.recorder.save(part)
            if plot:
                from crsaet.sim.recorder import load_trajectory
                from crsaet.viz.trajectories import plot_trajectories

                plot_trajectories(  # written whole or not at all, as the files above
                    sc,
                    load_trajectory(out / "trajectory.npz"),
                    out / "trajectories.png",
                    title=f"{sc.name} - {m.name} - seed {seed}",
                )
    except KeyboardInterrupt:
        missing = [f for f in files if not (out / f).is_file()]
        raise Interrupted(
            f"stopped while writing {out}: {', '.join(missing)} not written (the files there "
            "are this run's). Run the same command again",
            signal_seen(),
        ) from None
    table = Table(
        title=escape(
            f"{sc.name} / {m.name} / seed {seed}"
            + (" (reference: reads the truth)" if result.reference else "")
        )
    )
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_row("found all", str(result.found_all))
    table.add_row("steps to all", str(result.steps_to_all))
    table.add_row("detection steps", ", ".join(str(s) for s in result.detection_steps))
    table.add_row("first read steps", ", ".join(str(s) for s in result.first_read_steps))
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
        escape(f"wrote {out}/result.json, scenario.toml, trajectory.npz")
        + (", trajectories.png" if plot else ""),
        highlight=False,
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
            name, str(s.n_uavs), str(s.n_targets), str(len(s.no_fly_zones)), escape(s.description)
        )
    console.print(table)


@app.command()
def validate(scenario: ScenarioArg) -> None:
    """Check a scenario; print "ok" or one line per problem with its key path."""
    from crsaet.scenarios import resolve

    s = resolve(scenario)
    console.print(
        escape(
            f"ok: {s.name} ({s.n_uavs} UAVs, {s.n_targets} targets, "
            f"{len(s.no_fly_zones)} no-fly zones)"
        ),
        highlight=False,
    )


@app.command()
def methods() -> None:
    """List the registered methods with their stages, then the registered stages."""
    from crsaet.allocation import ALLOCATORS
    from crsaet.planning import PLANNERS
    from crsaet.prediction import PREDICTORS
    from crsaet.sim.methods import METHODS

    table = Table(title="methods")
    for col in ("name", "prediction", "allocation", "planner", "description"):
        # a name to copy stays on one line; the other cells wrap, long words folded
        table.add_column(col, no_wrap=col == "name", overflow="fold")
    for name in METHODS.names():
        m = METHODS.get(name)
        table.add_row(
            name + (" (default)" if name == DEFAULT_METHOD else ""),
            m.prediction.kind
            + (" +escape" if m.prediction.flee_speed is not None else "")
            + (" +peak-hold" if m.prediction.peak_hold else ""),
            m.allocation.kind + (" on the truth" if m.allocation.tracks == "truth" else ""),
            m.planner.kind,
            escape(m.description),
        )
    console.print(table)
    stages = Table(title="stages (entry-point groups crsaet.predictors / .allocators / .planners)")
    for col in ("stage", "name", "from"):
        stages.add_column(col)
    for stage, registry in (
        ("prediction", PREDICTORS),
        ("allocation", ALLOCATORS),
        ("planner", PLANNERS),
    ):
        for name in registry.names():
            stages.add_row(stage, name, escape(registry.origin(name)))
    console.print(stages)


def _register_optional() -> None:
    """Commands contributed by subpackages."""
    from importlib import import_module

    for mod in (
        "crsaet.experiments.prediction_cli",
        "crsaet.experiments.train_cli",
        "crsaet.experiments.cli",
        "crsaet.experiments.suite_cli",
        "crsaet.bench",
        "crsaet.export.cli",
        "crsaet.viz.cli",
    ):
        try:
            module = import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:
                raise
            continue
        module.register(app)


_register_optional()


def _on_stop(signum: int, frame: FrameType | None) -> None:
    """SIGINT and SIGTERM raise ``KeyboardInterrupt`` (SIGTERM takes the path of Ctrl-C, so
    every command can say what it kept), the signal noted for the exit status."""
    note_signal(signum)
    raise KeyboardInterrupt


def _click_exceptions() -> tuple[type[BaseException], tuple[type[BaseException], ...]]:
    """The ClickException and Abort classes of the click that this typer raises.

    Typer before 0.22 raises the exceptions of the installed ``click``; later versions raise
    those of the click they bundle. Both are found through ``typer.BadParameter``.
    """
    click_exc = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")
    module = sys.modules[click_exc.__module__]
    aborts = tuple({typer.Abort, getattr(module, "Abort", typer.Abort)})
    return click_exc, aborts


def _error(message: str) -> None:
    """Print ``error: ...`` lines to stderr (plain text: no markup can swallow user text)."""
    lines = [ln for ln in str(message).splitlines() if ln.strip()] or ["(no message)"]
    for line in lines:
        sys.stderr.write(f"error: {line.strip()}\n")
    sys.stderr.flush()


TYPER_INTERRUPTED = 130
"""What typer (0.2x) returns, with ``standalone_mode=False``, for a ``KeyboardInterrupt``
that no command caught (it turns it into ``Exit(130)``); no command exits with 130 itself."""


def _stopped() -> NoReturn:
    """A command stopped by Ctrl-C or SIGTERM that kept nothing it can name."""
    sys.stderr.write(
        "interrupted: the command stopped before it finished, so what it was writing "
        "may be incomplete; run it again\n"
    )
    raise SystemExit(128 + signal_seen()) from None


def _bug(exc: BaseException) -> None:
    traceback.print_exception(exc)
    sys.stderr.write(
        f"crsaet {_version()}: this is a bug in crs-aet, not a problem with your input "
        "(please report it with the traceback above and the command you ran)\n"
    )


def _version() -> str:
    import crsaet

    return crsaet.__version__


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: Any = None,
    line: str | None = None,
) -> None:
    """A deprecated key is one ``warning: ...`` line; other warnings keep Python's format."""
    if issubclass(category, ConfigDeprecationWarning):
        sys.stderr.write(f"warning: {message}\n")
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def main(argv: list[str] | None = None) -> None:
    """Entry point: every outcome ends in the exit status the policy promises."""
    click_exception, aborts = _click_exceptions()
    stops: tuple[type[BaseException], ...] = (*aborts, KeyboardInterrupt)
    note_signal(0)
    # a signal the caller ignores (a background job's SIGINT) stays ignored
    previous = {
        sig: signal.signal(sig, _on_stop)
        for sig in (signal.SIGINT, signal.SIGTERM)
        if signal.getsignal(sig) is not signal.SIG_IGN
    }
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default", ConfigDeprecationWarning)
            warnings.showwarning = _show_warning
            rv = app(args=argv, prog_name="crsaet", standalone_mode=False)
    except Interrupted as exc:
        sys.stderr.write(f"interrupted: {exc}\n")
        raise SystemExit(128 + exc.signum) from None
    except InvariantError as exc:
        _bug(exc)
        raise SystemExit(1) from None
    except CrsAetError as exc:
        if caused_by_interrupt(exc):  # e.g. a plugin's import stopped, reported as MethodError
            _stopped()
        _error(str(exc))
        raise SystemExit(2) from None
    except stops:
        _stopped()
    except click_exception as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":
            sys.stdout.write(exc.format_message() + "\n")  # type: ignore[attr-defined]
            raise SystemExit(0) from None
        # one line: click lists a missing option's choices one per line
        msg = " ".join(exc.format_message().split())  # type: ignore[attr-defined]
        ctx = getattr(exc, "ctx", None)
        if ctx is not None and type(exc).__name__ in ("UsageError", "NoSuchOption"):
            msg += f" (see `{ctx.command_path} --help`)"
        _error(msg)
        raise SystemExit(int(getattr(exc, "exit_code", 2))) from None
    except SystemExit:
        raise
    except BrokenPipeError:
        raise SystemExit(1) from None
    except Exception as exc:
        if caused_by_interrupt(exc):  # the signal arrived inside compiled code
            _stopped()
        _bug(exc)
        raise SystemExit(1) from None
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if rv == TYPER_INTERRUPTED:
        _stopped()
    raise SystemExit(rv if isinstance(rv, int) else 0)


if __name__ == "__main__":
    main()
