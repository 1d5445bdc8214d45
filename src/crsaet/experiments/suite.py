"""The benchmark suite: generated scenarios across every family, fixed and versioned.

Suite ``v1`` is every family of :data:`crsaet.scenarios.generate.FAMILIES` (the parametric
``scale`` layout excluded) x generator seeds 0-4 = 40 scenarios, each run with the methods
of :data:`SUITE_METHODS` on run seeds 0-9 (``crsaet experiment suite --runs 10``; tune on
``--first-seed 1000``). Each scenario is one study named ``suite-v1/<scenario>``, so the
results store, resuming and the per-run keys work as for the paper's studies; the report
aggregates them into one leaderboard per family and overall (:func:`leaderboard`).

Changing the families, the generator or the method list is a new suite version: the
version is part of every study name, so results of different suites never mix.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from crsaet.config import DEFAULT_METHOD, Scenario
from crsaet.errors import StoreError
from crsaet.experiments.bound import BoundResult, compute_bound
from crsaet.experiments.paper import Study, _presets
from crsaet.experiments.report import censored_steps, current_runs, mean_ci
from crsaet.experiments.store import ResultStore
from crsaet.scenarios.generate import FAMILIES, generate

SUITE_VERSION = "v1"
GENERATOR_SEEDS = tuple(range(5))
"""Generator seeds of every family (unrelated to the run seeds)."""
RUN_SEEDS = 10
"""Run seeds 0..9 of the reported suite."""
SUITE_METHODS = (
    DEFAULT_METHOD,
    "crs-aet+",
    "no-allocation+",
    "dhba+",
    "gp-baseline+",
    "greedy",
    "sweep",
    "oracle",
)
SUITE_CANDIDATES = ("crs-aet-learned+",)
"""Candidates for the default, run on the suite beside :data:`SUITE_METHODS`
(``suite-candidates``; ``suite-learned`` is the learned one against ``crs-aet+`` alone)."""
PREFIX = f"suite-{SUITE_VERSION}/"


def suite_studies(
    families: Sequence[str] | None = None, methods: Sequence[str] = SUITE_METHODS
) -> dict[str, Study]:
    """The suite's studies (one per generated scenario), by name, in family order.

    ``methods`` other than :data:`SUITE_METHODS` run other presets on the same studies
    (``suite-learned``: ``crs-aet+`` and ``crs-aet-learned+``); the run keys name the
    method, so they share a results database with the suite and its ``crs-aet+`` runs.
    """
    names = list(FAMILIES) if families is None else list(families)
    presets = _presets(methods)
    out = {}
    for fam in names:
        for g in GENERATOR_SEEDS:
            sc = generate(fam, g)
            name = PREFIX + sc.name
            out[name] = Study(
                name,
                sc,
                presets,
                baseline=DEFAULT_METHOD,
                focus=DEFAULT_METHOD,
                title=f"Suite {SUITE_VERSION}: {sc.name}",
            )
    return out


def family_of(study: Study) -> str:
    """The family a suite study was drawn from (its scenario name minus the seed)."""
    return study.scenario.name.rsplit("-", 1)[0]


@lru_cache(maxsize=256)
def _bound_cached(blob: str) -> BoundResult:
    return compute_bound(Scenario.model_validate_json(blob))


def scenario_bound(scenario: Scenario) -> BoundResult:
    """:func:`compute_bound`, cached per scenario content."""
    return _bound_cached(scenario.model_dump_json())


@dataclass
class BoardRow:
    """One method in one group (a family or ``overall``) of the leaderboard."""

    group: str
    method: str
    runs: int
    success: float
    censored_mean: float
    ci95_low: float
    ci95_high: float
    steps_over_bound: float
    """Mean over runs of censored steps / the scenario's routing reference."""
    steps_over_causal: float
    """The same, divided by the causal reference (late targets known when they appear)."""
    last_target: float
    """Mean over the runs that found every target of :func:`last_target_steps`."""
    unread: float
    """Mean over runs of the detections credited while no UAV read the target's cell
    (``unread_detections``; NaN when no run stored it)."""
    read_over_bound: float
    """Mean over runs of :func:`all_read_steps` / the routing reference: how far bringing
    every target inside a footprint (or finding it), the reference's own measure, is from
    it. NaN unless every run stored ``first_read_steps`` (older versions did not), so the
    mean is over the same runs as the other columns."""
    diff_vs_default: float | None
    diff_ci95_low: float | None
    diff_ci95_high: float | None
    pairs: int


def last_target_steps(detections: Sequence[int | None]) -> float:
    """Steps from the second-to-last first detection to the last: the end game, in four
    families most of the steps over the reference (docs/results.md). NaN unless every one
    of at least two targets was detected.

    Example:
        >>> last_target_steps([12, 40, 31]), last_target_steps([5, None])
        (9.0, nan)
    """
    if len(detections) < 2 or any(d is None for d in detections):
        return float("nan")
    last, before = sorted(int(d) for d in detections if d is not None)[-1:-3:-1]
    return float(last - before)


def all_read_steps(result: dict[str, Any]) -> float:
    """Steps until every target had been read or detected: the largest over targets of the
    earlier of its first reading and its detection; a target with neither counts the run's
    steps (censored, as :func:`censored_steps`). NaN if the run did not store
    ``first_read_steps`` (older versions).

    Example:
        >>> all_read_steps({"steps": 90, "first_read_steps": [12, None, 30],
        ...                 "detection_steps": [14, 20, None]})
        30.0
        >>> all_read_steps({"steps": 90, "first_read_steps": [12, None],
        ...                 "detection_steps": [14, None]})
        90.0
    """
    reads = result.get("first_read_steps") or []
    found = result.get("detection_steps") or []
    if not reads:
        return float("nan")
    if len(reads) != len(found):
        raise StoreError(
            f"a stored result has {len(reads)} first readings for {len(found)} targets; "
            "the store is corrupt: run the study again into a new --db"
        )
    first = [
        min((s for s in (r, d) if s is not None), default=result["steps"])
        for r, d in zip(reads, found, strict=True)
    ]
    return float(max(first))


def leaderboard(
    studies: Sequence[Study], store: ResultStore, baseline: str = DEFAULT_METHOD
) -> list[BoardRow]:
    """Per family and overall: success, censored mean, steps / bound, paired difference.

    The paired difference of a method is the mean over (scenario, run seed) pairs that
    both it and ``baseline`` (the default method unless given) have finished, of its
    censored steps minus the baseline's, with the 95 % t-interval.
    """
    # (group, method) -> (scenario, seed) ->
    #     (censored, found, ratio, causal ratio, last target, unread detections, read ratio,
    #      whether the run stored its readings)
    runs: dict[
        tuple[str, str],
        dict[tuple[str, int], tuple[float, bool, float, float, float, float, float, bool]],
    ] = defaultdict(dict)
    methods: list[str] = []
    for study in studies:
        stored = current_runs(study, store)
        if not stored:
            continue
        bound = scenario_bound(study.scenario)
        ref, causal = bound.bound_steps, bound.causal_bound_steps
        for label, _ in study.methods:
            if label not in stored:
                continue
            if label not in methods:
                methods.append(label)
            for seed, res in stored[label].items():
                c = float(censored_steps(res))
                ratio = c / ref if ref else float("nan")
                ratio_c = c / causal if causal else float("nan")
                found = bool(res["found_all"])
                tail = last_target_steps(res.get("detection_steps", [])) if found else np.nan
                unread = float(res.get("unread_detections", np.nan))  # older runs lack it
                seen = all_read_steps(res)
                read = seen / ref if ref else float("nan")
                # an older run without the readings blanks the column for its group
                item = (c, found, ratio, ratio_c, tail, unread, read, bool(np.isfinite(seen)))
                for group in (family_of(study), "overall"):
                    runs[(group, label)][(study.name, seed)] = item
    groups = [*dict.fromkeys(family_of(s) for s in studies), "overall"]
    rows = []
    for group in groups:
        base = runs.get((group, baseline), {})
        for label in methods:
            data = runs.get((group, label))
            if not data:
                continue
            cens = [v[0] for v in data.values()]
            m, _, lo, hi = mean_ci(cens)
            paired = [v[0] - base[k][0] for k, v in data.items() if k in base]
            d = mean_ci(paired) if paired and label != baseline else None
            rows.append(
                BoardRow(
                    group=group,
                    method=label,
                    runs=len(data),
                    success=float(np.mean([v[1] for v in data.values()])),
                    censored_mean=m,
                    ci95_low=lo,
                    ci95_high=hi,
                    steps_over_bound=float(np.nanmean([v[2] for v in data.values()])),
                    steps_over_causal=float(np.nanmean([v[3] for v in data.values()])),
                    last_target=_nanmean([v[4] for v in data.values()]),
                    unread=_nanmean([v[5] for v in data.values()]),
                    read_over_bound=_nanmean([v[6] for v in data.values()])
                    if all(v[7] for v in data.values())
                    else float("nan"),
                    diff_vs_default=None if d is None else d[0],
                    diff_ci95_low=None if d is None else d[2],
                    diff_ci95_high=None if d is None else d[3],
                    pairs=len(paired),
                )
            )
    return rows


def _nanmean(values: Sequence[float]) -> float:
    """The mean of the finite values (NaN if there is none, without numpy's warning)."""
    a = np.asarray(values, dtype=float)
    return float(a[np.isfinite(a)].mean()) if np.isfinite(a).any() else float("nan")


def _f(v: float | None, nd: int = 1) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{v:.{nd}f}"


def suite_methods(studies: Sequence[Study]) -> list[str]:
    """The methods of the suite studies among ``studies``, in order."""
    return list(
        dict.fromkeys(m for s in studies if s.name.startswith(PREFIX) for m, _ in s.methods)
    )


def leaderboard_markdown(
    studies: Sequence[Study], store: ResultStore, baseline: str = DEFAULT_METHOD
) -> str:
    """The leaderboard as Markdown: one table per family, then the overall table; paired
    differences against ``baseline``."""
    rows = leaderboard(studies, store, baseline)
    if not rows:
        return ""
    bounds: dict[str, list[int]] = defaultdict(list)
    tails: dict[str, list[float]] = defaultdict(list)
    for s in studies:
        ref = scenario_bound(s.scenario)
        if ref.bound_steps is not None:
            for group in (family_of(s), "overall"):
                bounds[group].append(ref.bound_steps)
                tails[group].append(last_target_steps(ref.target_steps))
    parts = [
        f"## Benchmark suite {SUITE_VERSION}\n\n"
        f"Censored steps (a run that misses a target counts as max_steps); steps / bound is "
        f"the mean over runs of censored steps / the scenario's perfect-information "
        f"reference (`crsaet bound`), steps / causal the same against the causal reference "
        f"(a late target known only when it appears); last target is the mean, over the runs "
        f"that found every target, of the steps from the second-to-last detection to the "
        f"last (the reference's: from its second-to-last confirmation to its last); unread is "
        f"the mean per run of the detections credited while no UAV read the target's cell "
        f"(SPEC §8 credits a map's p >= delta_p, read or not); read / bound is the mean over "
        f"runs of the steps until every target had been inside a footprint (read) or "
        f"detected, over the reference: the reference's own measure; the "
        f"paired difference is to "
        f"{baseline}{' (the default method)' if baseline == DEFAULT_METHOD else ''} over the "
        "same (scenario, seed) pairs, with its 95 % t-interval.\n"
    ]
    for group in dict.fromkeys(r.group for r in rows):
        b = bounds.get(group, [])
        head = (
            f"### {group} (mean reference bound {np.mean(b):.1f} steps, its last target "
            f"{_f(_nanmean(tails.get(group, [])))}, over {len(b)} scenarios)\n\n"
            "| method | runs | success | censored mean [95% CI] | steps / bound | "
            f"steps / causal | last target | unread | read / bound | vs {baseline} [95% CI] |\n"
            "|---|---|---|---|---|---|---|---|---|---|\n"
        )
        lines = []
        for r in (r for r in rows if r.group == group):
            diff = (
                ("default" if baseline == DEFAULT_METHOD else "baseline")
                if r.method == baseline
                else f"{_f(r.diff_vs_default)} [{_f(r.diff_ci95_low)}, {_f(r.diff_ci95_high)}]"
                f" ({r.pairs} pairs)"
            )
            lines.append(
                f"| {r.method} | {r.runs} | {100 * r.success:.0f}% | {r.censored_mean:.1f} "
                f"[{_f(r.ci95_low)}, {_f(r.ci95_high)}] | {r.steps_over_bound:.2f} | "
                f"{r.steps_over_causal:.2f} | {_f(r.last_target)} | {_f(r.unread, 2)} | "
                f"{_f(r.read_over_bound, 2)} | {diff} |"
            )
        parts.append(head + "\n".join(lines) + "\n")
    return "\n".join(parts)
