"""The separation guarantee's evidence: every guarded/unguarded pair of studies in one table.

Each separation study (experiments/paper.py, ``separation-*``) runs one method with the
guarantee and the same method without it on the same seeds. This module condenses a set of
them into one Markdown table, one line per study, guarded against unguarded, and a pooled
paired difference over every pair of runs:

- ``found`` : runs that found every target, guarded / unguarded;
- ``censored mean`` : mean steps, a failed run counting as the steps it simulated;
- ``paired diff`` : mean of (guarded - unguarded) censored steps over common seeds, with its
  95 % t-interval and as a percentage of the unguarded mean;
- separation columns are the **worst run**, never a mean: the smallest separation over every
  run's continuous paths, the runs below D_safe / 2, the instants below D_safe (pairs x path
  samples) in the worst run and in total, and the steps where the guarantee's assumptions
  were broken (``separation_unsafe_steps``, summed);
- ``interventions/run`` : UAV steps per run where the guarantee replaced the planner's
  command.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from crsaet.experiments.paper import Study
from crsaet.experiments.report import WorstSeparation, censored_steps, current_runs, mean_ci
from crsaet.experiments.store import ResultStore

PREFIX = "separation-"


@dataclass(frozen=True)
class Side:
    """One arm (guarded or unguarded) of a separation study."""

    runs: int
    found: int
    censored_mean: float
    separation: WorstSeparation
    interventions_per_run: float

    @classmethod
    def of(cls, results: Sequence[dict[str, Any]], half_safe: float) -> Side:
        return cls(
            runs=len(results),
            found=sum(bool(r["found_all"]) for r in results),
            censored_mean=float(np.mean([censored_steps(r) for r in results])),
            separation=WorstSeparation.of(results, half_safe),
            interventions_per_run=float(
                np.mean([r.get("separation_interventions", 0) for r in results])
            ),
        )


@dataclass(frozen=True)
class Pair:
    """A separation study's two arms and the paired step differences on common seeds."""

    study: str
    label: str
    on: Side
    off: Side
    diffs: tuple[int, ...]


def pairs(studies: Sequence[Study], store: ResultStore) -> list[Pair]:
    """The stored guarded/unguarded pairs of every separation study that has runs."""
    out = []
    for st in studies:
        if not st.name.startswith(PREFIX):
            continue
        runs = current_runs(st, store)
        on, off = runs.get(st.focus, {}), runs.get(st.baseline, {})
        if not on or not off:
            continue
        half = st.scenario.uav.safe_distance / 2
        common = sorted(set(on) & set(off))
        diffs = tuple(censored_steps(on[s]) - censored_steps(off[s]) for s in common)
        out.append(
            Pair(
                st.name,
                st.focus,
                Side.of(list(on.values()), half),
                Side.of(list(off.values()), half),
                diffs,
            )
        )
    return out


def _diff(diffs: Sequence[int], base: float) -> str:
    if len(diffs) < 3:
        return "n/a"
    m, _, lo, hi = mean_ci(diffs)
    if not np.isfinite(lo):  # every difference equal
        lo = hi = m
    return f"{m:+.1f} [{lo:+.1f}, {hi:+.1f}] ({100 * m / base:+.1f} %)"


def _worst(seps: Iterable[float | None]) -> float | None:
    return min((x for x in seps if x is not None), default=None)


def _sep(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f}"


def markdown(studies: Sequence[Study], store: ResultStore) -> str:
    """One table of every separation study in ``studies`` and the pooled difference."""
    ps = pairs(studies, store)
    if not ps:
        return ""
    head = (
        "## Separation guarantee: guarded against unguarded\n\n"
        "Separation columns are the worst run; `on / off` = guarded / unguarded.\n\n"
        "| study | runs | found on / off | censored mean on / off | paired diff on - off "
        "[95% CI] (%) | worst separation m on / off | runs < D_safe/2 on / off | "
        "instants < D_safe on (worst / total) | off (worst / total) | unsafe on | "
        "interventions/run |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for p in ps:
        on, off = p.on.separation, p.off.separation
        lines.append(
            f"| {p.study.removeprefix(PREFIX)} | {p.on.runs} | {p.on.found} / {p.off.found} | "
            f"{p.on.censored_mean:.1f} / {p.off.censored_mean:.1f} | "
            f"{_diff(p.diffs, p.off.censored_mean)} | "
            f"{_sep(on.min_separation_m)} / {_sep(off.min_separation_m)} | "
            f"{on.runs_below_half} / {off.runs_below_half} | "
            f"{on.worst_violations} / {on.total_violations} | "
            f"{off.worst_violations} / {off.total_violations} | "
            f"{on.unsafe_steps} | {p.on.interventions_per_run:.1f} |"
        )
    every = [d for p in ps for d in p.diffs]
    base = float(np.mean([p.off.censored_mean for p in ps for _ in p.diffs]))
    on_runs = sum(p.on.runs for p in ps)
    worst_on = _worst(p.on.separation.min_separation_m for p in ps)
    worst_off = _worst(p.off.separation.min_separation_m for p in ps)
    pooled = (
        f"\nPooled over {len(ps)} studies: {on_runs} guarded runs, worst separation "
        f"{_sep(worst_on)} m (unguarded {_sep(worst_off)} m), "
        f"{sum(p.on.separation.runs_below_half for p in ps)} guarded runs below D_safe / 2 "
        f"(unguarded {sum(p.off.separation.runs_below_half for p in ps)}), "
        f"{sum(p.on.separation.total_violations for p in ps)} guarded instants below D_safe "
        f"(unguarded {sum(p.off.separation.total_violations for p in ps)}), "
        f"{sum(p.on.separation.unsafe_steps for p in ps)} unsafe steps; "
        f"paired difference over {len(every)} pairs {_diff(every, base)} steps.\n"
    )
    return head + "\n".join(lines) + "\n" + pooled
