"""Tables and figures of stored studies, in the paper's form.

Per (study, method), over the stored seeds:
- ``success``: fraction of runs that found every target by ``max_steps``;
- ``mean_steps`` / ``median_steps``: over the successful runs only;
- ``censored_mean``: mean steps where a run that never finds every target counts as
  ``max_steps`` (the honest single number), with its standard deviation and 95 % confidence
  interval (Student t);
- ``change_pct``: censored mean relative to the study's baseline row;
- ``diff_vs_baseline`` with its 95 % CI: mean of the per-seed (paired) differences of
  censored steps to the baseline;
- ``coverage_pct``, ``coverage_at_failure_pct`` (scenario 2), ``ms_per_step`` (mean of the
  per-run median decision times), ``conflicts`` (mean assignment conflicts per run);
- separation, the worst run and not a mean: ``min_separation_m`` (smallest over every
  run), ``separation_violations`` (most instants below D_safe in one run),
  ``runs_below_half`` (runs below D_safe / 2), ``separation_unsafe_steps`` (summed).
"""

from __future__ import annotations

import csv
import io
import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from crsaet.experiments.paper import DRAWN_SEED, MAX_PANELS, Study
from crsaet.experiments.store import ResultStore
from crsaet.outputs import save_figure, write_text


@dataclass
class Row:
    """One method's summary in one study."""

    study: str
    method: str
    runs: int
    success: float
    mean_steps: float | None
    median_steps: float | None
    censored_mean: float
    censored_std: float
    ci95_low: float
    ci95_high: float
    change_pct: float | None
    diff_vs_baseline: float | None
    diff_ci95_low: float | None
    diff_ci95_high: float | None
    coverage_pct: float
    coverage_at_failure_pct: float | None
    ms_per_step: float
    conflicts: float
    min_separation_m: float | None
    """The worst run: the smallest separation [m] over every run's continuous paths."""
    separation_violations: int
    """The worst run: the most instants below D_safe in one run."""
    runs_below_half: int
    """Runs whose separation went below D_safe / 2."""
    separation_unsafe_steps: int
    """Summed over runs: steps where the guarantee's assumptions were broken."""
    nfz_entries: int
    paper_steps: float | None = None
    paper_coverage: float | None = None
    paper_seconds: float | None = None


def mean_ci(x: Sequence[float], level: float = 0.95) -> tuple[float, float, float, float]:
    """Mean, standard deviation and the ``level`` t-interval of the mean."""
    a = np.asarray(x, dtype=float)
    m = float(a.mean())
    if a.size < 2:
        return m, float("nan"), float("nan"), float("nan")
    s = float(a.std(ddof=1))
    h = float(stats.t.ppf(0.5 + level / 2, a.size - 1)) * s / math.sqrt(a.size)
    return m, s, m - h, m + h


@dataclass(frozen=True)
class WorstSeparation:
    """The separation of a set of runs: the worst run, never a mean."""

    min_separation_m: float | None
    """The smallest separation [m] over every run's continuous paths (None: no pair flew)."""
    worst_violations: int
    """The most instants below D_safe in one run."""
    total_violations: int
    runs_below_half: int
    """Runs whose separation went below D_safe / 2."""
    unsafe_steps: int
    """Summed over runs: steps where the guarantee's assumptions were broken."""

    @classmethod
    def of(cls, results: Sequence[dict[str, Any]], half_safe: float) -> WorstSeparation:
        seps = [float(r["min_separation_m"]) for r in results if r["min_separation_m"] is not None]
        viol = [int(r.get("separation_violations", 0)) for r in results]
        return cls(
            min_separation_m=min(seps) if seps else None,
            worst_violations=max(viol, default=0),
            total_violations=sum(viol),
            runs_below_half=sum(x < half_safe for x in seps),
            unsafe_steps=sum(int(r.get("separation_unsafe_steps", 0)) for r in results),
        )


def censored_steps(result: dict[str, Any]) -> int:
    """Steps to find every target; a run that did not counts as the steps it simulated."""
    return int(result["steps_to_all"]) if result["found_all"] else int(result["steps"])


def current_runs(study: Study, store: ResultStore) -> dict[str, dict[int, dict[str, Any]]]:
    """Per method label and seed, the stored results of the study *as it is defined now*.

    Rows of another scenario content, method configuration or code version (an older study
    under the same name) are left out, so a report never mixes configurations.
    """
    from crsaet.experiments.runner import RunSpec

    wanted = {}
    for label, method in study.methods:
        key = RunSpec(study.name, study.scenario, label, method, 0).key
        wanted[label] = (key.scenario_hash, key.method_hash, key.version)
    out: dict[str, dict[int, dict[str, Any]]] = defaultdict(dict)
    for r in store.rows(study.name):
        if wanted.get(r["method"]) == (r["scenario_hash"], r["method_hash"], r["version"]):
            out[r["method"]][r["seed"]] = r["result"]
    return out


def summarise(study: Study, store: ResultStore) -> list[Row]:
    """Summary rows of one study, in the study's method order."""
    by_method = current_runs(study, store)
    base = by_method.get(study.baseline, {})
    base_cens = {s: censored_steps(r) for s, r in base.items()}
    base_mean = float(np.mean(list(base_cens.values()))) if base_cens else None
    half_safe = study.scenario.uav.safe_distance / 2
    rows = []
    for label, _ in study.methods:
        runs = by_method.get(label)
        if not runs:
            continue
        res = list(runs.values())
        cens = [censored_steps(r) for r in res]
        ok = [r["steps_to_all"] for r in res if r["found_all"]]
        m, s, lo, hi = mean_ci(cens)
        paired = [censored_steps(runs[k]) - base_cens[k] for k in runs if k in base_cens]
        d = mean_ci(paired) if paired and label != study.baseline else None
        fail_cov = [next(iter(r["coverage_at"].values())) for r in res if r.get("coverage_at")]
        sep = WorstSeparation.of(res, half_safe)
        paper = study.paper.get(label)
        rows.append(
            Row(
                study=study.name,
                method=label,
                runs=len(res),
                success=len(ok) / len(res),
                mean_steps=float(np.mean(ok)) if ok else None,
                median_steps=float(np.median(ok)) if ok else None,
                censored_mean=m,
                censored_std=s,
                ci95_low=lo,
                ci95_high=hi,
                change_pct=None
                if base_mean is None or label == study.baseline
                else 100.0 * (m - base_mean) / base_mean,
                diff_vs_baseline=None if d is None else d[0],
                diff_ci95_low=None if d is None else d[2],
                diff_ci95_high=None if d is None else d[3],
                coverage_pct=100.0 * float(np.mean([r["coverage_final"] for r in res])),
                coverage_at_failure_pct=100.0 * float(np.mean(fail_cov)) if fail_cov else None,
                ms_per_step=float(np.mean([r["step_time_ms"]["median"] for r in res])),
                conflicts=float(np.mean([r["assignment_conflicts"] for r in res])),
                min_separation_m=sep.min_separation_m,
                separation_violations=sep.worst_violations,
                runs_below_half=sep.runs_below_half,
                separation_unsafe_steps=sep.unsafe_steps,
                nfz_entries=int(sum(r["nfz_entries"] for r in res)),
                paper_steps=paper.steps if paper else None,
                paper_coverage=paper.coverage if paper else None,
                paper_seconds=paper.seconds if paper else None,
            )
        )
    return rows


MIN_RUNS_FOR_INTERVAL = 3
"""Fewer runs than this print ``n/a`` for an interval: with one run it is undefined, with
two the t-interval is so wide that it spans impossible (negative) step counts."""


def _fmt(v: float | None, nd: int = 1) -> str:
    if v is None:
        return "-"
    return f"{v:.{nd}f}" if math.isfinite(v) else "n/a"


def _interval(lo: float | None, hi: float | None, runs: int) -> str:
    if lo is None or hi is None:
        return "[-]"
    if runs < MIN_RUNS_FOR_INTERVAL or not (math.isfinite(lo) and math.isfinite(hi)):
        return "[n/a]"
    return f"[{lo:.1f}, {hi:.1f}]"


def markdown_table(study: Study, rows: Sequence[Row]) -> str:
    """The study's table in Markdown, our numbers beside the paper's."""
    head = (
        "| method | runs | success | mean steps (found) | median | censored mean "
        "[95% CI] | vs baseline [95% CI] | coverage % | ms/step | worst separation m / "
        "instants < D_safe / runs < D_safe/2 | paper steps / cov % / s |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        diff = (
            "baseline"
            if r.method == study.baseline
            else (
                f"{_fmt(r.diff_vs_baseline)} {_interval(r.diff_ci95_low, r.diff_ci95_high, r.runs)}"
                f" ({_fmt(r.change_pct)}%)"
            )
        )
        paper = (
            "-"
            if r.paper_steps is None
            else (f"{r.paper_steps:g} / {r.paper_coverage:g} / {r.paper_seconds:g}")
        )
        cov = _fmt(r.coverage_pct, 2)
        if r.coverage_at_failure_pct is not None:
            cov += f" (at failure {_fmt(r.coverage_at_failure_pct, 2)})"
        lines.append(
            f"| {r.method} | {r.runs} | {100 * r.success:.0f}% | {_fmt(r.mean_steps)} | "
            f"{_fmt(r.median_steps)} | {_fmt(r.censored_mean)} "
            f"{_interval(r.ci95_low, r.ci95_high, r.runs)} | {diff} | {cov} | "
            f"{_fmt(r.ms_per_step)} | "
            f"{_fmt(r.min_separation_m)} / {r.separation_violations} / {r.runs_below_half} | "
            f"{paper} |"
        )
    note = ""
    if any(r.runs < MIN_RUNS_FOR_INTERVAL for r in rows):
        note = (
            f"\nn/a: a 95% interval needs at least {MIN_RUNS_FOR_INTERVAL} runs "
            "(run the study with more seeds).\n"
        )
    return (
        f"### {study.title or study.name}\n\n{bound_line(study)}\n\n"
        + head
        + "\n".join(lines)
        + "\n"
        + note
    )


def bound_line(study: Study) -> str:
    """The study's computed bounds, shown under its title (``crsaet bound``)."""
    from crsaet.experiments.suite import scenario_bound

    b = scenario_bound(study.scenario)

    def f(x: int | None) -> str:
        return "-" if x is None else str(x)

    return (
        f"Perfect-information reference: **{f(b.bound_steps)} steps** "
        f"({b.routing_solver} routing; not a lower bound); lower bound for any method: "
        f"{f(b.lower_bound_steps)} steps (`crsaet bound {study.scenario.name}`)."
    )


def csv_text(rows: Sequence[Row]) -> str:
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(asdict(rows[0])))
        w.writeheader()
        for r in rows:
            w.writerow(asdict(r))
    return buf.getvalue()


def _curves(store: ResultStore, study: Study, key: str) -> dict[str, np.ndarray]:
    by_method = {
        m: [r[key] for r in runs.values()] for m, runs in current_runs(study, store).items()
    }
    out = {}
    for m, curves in by_method.items():
        n = max(len(c) for c in curves)
        padded = np.array([c + [c[-1]] * (n - len(c)) for c in curves if c], dtype=float)
        out[m] = padded.mean(axis=0)
    return out


def write_figures(
    study: Study, store: ResultStore, out: Path, *, trajectories: bool = True
) -> tuple[list[Path], str | None]:
    """Detection/coverage curves, trajectory panels (seed 0), probability maps and an animation.

    Everything is drawn from the database: the panels from the recorded arrays stored with
    seed 0 of every method, the maps and the animation from the focus method's (recorded
    with its maps each step). Returns the figures and, when the database holds no such
    arrays, one line saying why the panels are missing and how to get them.
    """
    from matplotlib.figure import Figure

    written = []
    fig = Figure(figsize=(11, 4), dpi=110)
    axes = fig.subplots(1, 2)
    for ax, key, ylabel in (
        (axes[0], "detected_curve", "targets detected"),
        (axes[1], "coverage_curve", "coverage"),
    ):
        for m, c in _curves(store, study, key).items():
            ax.plot(np.arange(1, c.size + 1), 100 * c if key == "coverage_curve" else c, label=m)
        ax.set_xlabel("step")
        ax.set_ylabel(ylabel + (" [%]" if key == "coverage_curve" else ""))
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{study.title or study.name}: mean over runs")
    fig.tight_layout()
    p = out / f"{study.name}_curves.png"
    save_figure(fig, p)
    written.append(p)
    if not trajectories or len(study.methods) > MAX_PANELS:
        return written, None
    drawn = drawn_runs(study, store)
    if drawn is None:
        return written, (
            f"Trajectory panels, maps and animation: this database holds no recorded "
            f"seed-{DRAWN_SEED} missions of every method of {study.name} (it was written "
            f"before runs stored them, or without seed {DRAWN_SEED}); run `crsaet experiment "
            f"{study.name}` into a new --db to get them."
        )
    return written + _trajectory_panels(study, drawn, out), None


Drawn = dict[str, tuple[dict[str, Any], dict[str, Any]]]
"""Per method label: the stored result and recorded arrays of its drawn run."""


def drawn_runs(study: Study, store: ResultStore) -> Drawn | None:
    """The stored result and arrays of seed 0 of every method, or None if any is missing."""
    from crsaet.experiments.runner import RunSpec

    out: Drawn = {}
    for label, method in study.methods:
        key = RunSpec(study.name, study.scenario, label, method, DRAWN_SEED).key
        result, traj = store.get(key), store.trajectory(key)
        if result is None or traj is None:
            return None
        out[label] = ({**result, "method": method.name}, traj)
    return out


def _trajectory_panels(study: Study, drawn: Drawn, out: Path) -> list[Path]:
    from matplotlib.figure import Figure

    from crsaet.viz.trajectories import plot_trajectories

    n = len(study.methods)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(4.2 * cols, 4.2 * rows), dpi=100)
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax, (label, _) in zip(axes.flat, study.methods, strict=False):
        result, traj = drawn[label]
        plot_trajectories(
            study.scenario,
            traj,
            ax=ax,
            title=f"{label}: {result['steps_to_all'] or 'not all'} steps",
        )
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.tight_layout()
    p = out / f"{study.name}_trajectories.png"
    save_figure(fig, p)
    written = [p]
    if study.focus not in drawn:
        return written
    focus_result, maps = drawn[study.focus]
    snaps = sorted(k for k in maps if k.startswith("prob_k"))
    if snaps:
        fig = Figure(figsize=(4.2 * len(snaps), 4), dpi=100)
        axes = fig.subplots(1, len(snaps), squeeze=False)
        grid = study.scenario.grid
        lx, ly = study.scenario.area.size
        for ax, key in zip(axes[0], snaps, strict=True):
            fleet = maps[key].max(axis=0).reshape(grid.shape)
            im = ax.imshow(
                fleet, origin="lower", extent=(0, lx, 0, ly), vmin=0, vmax=1, cmap="viridis"
            )
            ax.set_title(f"{study.focus}: max over UAVs, k = {key[6:]}", fontsize=9)
        fig.colorbar(im, ax=axes[0].tolist(), shrink=0.8, label="existence probability")
        p = out / f"{study.name}_maps.png"
        save_figure(fig, p)
        written.append(p)
    written.append(_animation(study, maps, focus_result, out))
    return written


def _animation(study: Study, traj: dict[str, Any], result: dict[str, Any], out: Path) -> Path:
    """The focus method's seed-0 mission (the one drawn in the trajectory panel) as a GIF."""
    from crsaet.sim.rundir import RunData
    from crsaet.viz.animation import animate_run

    run = RunData(out, study.scenario, traj, result)
    p = out / f"{study.name}_mission.gif"
    animate_run(run, p, fps=5.0, every=1, dpi=60)
    return p


def propagation_map(study: Study, store: ResultStore, out: Path) -> Path | None:
    """Fig. 16: mean assignment conflicts (and censored steps) over the mu-nu grid."""
    from matplotlib.figure import Figure

    rows = {r.method: r for r in summarise(study, store)}
    if not rows:
        return None
    pairs = [tuple(float(x.split("=")[1]) for x in m.split(",")) for m in rows]
    mus = sorted({p[0] for p in pairs})
    nus = sorted({p[1] for p in pairs})
    conf = np.full((len(mus), len(nus)), np.nan)
    steps = np.full_like(conf, np.nan)
    for m, r in rows.items():
        mu, nu = (float(x.split("=")[1]) for x in m.split(","))
        conf[mus.index(mu), nus.index(nu)] = r.conflicts
        steps[mus.index(mu), nus.index(nu)] = r.censored_mean
    fig = Figure(figsize=(10, 4), dpi=110)
    axes = fig.subplots(1, 2)
    for ax, data, title in (
        (axes[0], conf, "assignment conflicts per run"),
        (axes[1], steps, "censored mean steps"),
    ):
        im = ax.imshow(
            data,
            origin="lower",
            cmap="magma_r",
            aspect="auto",
            extent=(nus[0] - 0.05, nus[-1] + 0.05, mus[0] - 0.05, mus[-1] + 0.05),
        )
        ax.set_xlabel("nu")
        ax.set_ylabel("mu")
        ax.set_title(title, fontsize=10)
        fig.colorbar(im, ax=ax)
    fig.tight_layout()
    p = out / f"{study.name}_mu_nu.png"
    save_figure(fig, p)
    return p


def write_report(
    studies: Sequence[Study],
    store: ResultStore,
    out: Path,
    *,
    figures: bool = True,
    progress: Any = None,
    baseline: str | None = None,
) -> Path:
    """Write ``report.md``, one CSV per study and the figures into ``out``.

    ``baseline``: the method the suite leaderboard pairs every other against (default: the
    default method).
    ``progress``: a rich console to show what is being drawn (figures take seconds each).
    Studies of the benchmark suite get one leaderboard instead of one table per scenario;
    separation studies get one table of every guarded/unguarded pair before their own tables.
    """
    from crsaet.config import DEFAULT_METHOD
    from crsaet.experiments.separation_report import markdown as separation_markdown
    from crsaet.experiments.suite import PREFIX, leaderboard_markdown

    out.mkdir(parents=True, exist_ok=True)
    parts = ["# crs-aet results\n"]
    suite = [s for s in studies if s.name.startswith(PREFIX)]
    studies = [s for s in studies if not s.name.startswith(PREFIX)]
    if suite:
        if progress is not None:
            progress.print(
                f"report: suite leaderboard ({len(suite)} scenarios)",
                markup=False,
                highlight=False,
            )
        parts.append(leaderboard_markdown(suite, store, baseline or DEFAULT_METHOD))
    separation = separation_markdown(studies, store)
    if separation:
        parts.append(separation)
    for i, study in enumerate(studies, 1):
        if progress is not None:
            progress.print(
                f"report {i}/{len(studies)}: {study.name}"
                + (" (tables, curves, trajectory panels, maps)" if figures else " (tables)"),
                markup=False,
                highlight=False,
            )
        _report_study(study, store, out, figures, parts)
    path = out / "report.md"
    write_text(path, "\n".join(parts))
    return path


def _report_study(
    study: Study, store: ResultStore, out: Path, figures: bool, parts: list[str]
) -> None:
    rows = summarise(study, store)
    if rows:
        parts.append(markdown_table(study, rows))
        write_text(out / f"{study.name}.csv", csv_text(rows))
        if figures:
            note = None
            if study.name == "propagation":
                p = propagation_map(study, store, out)
                figs = [p] if p else []
            else:
                figs, note = write_figures(study, store, out)
            parts.append("\n".join(f"![{f.stem}]({f.name})" for f in figs) + "\n")
            if note is not None:
                parts.append(note + "\n")
