"""The benchmark suite: fixed and versioned, and a leaderboard whose numbers are right."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crsaet.errors import CrsAetError, StoreError
from crsaet.experiments.paper import Study, _presets, resolve_studies
from crsaet.experiments.report import markdown_table, summarise, write_report
from crsaet.experiments.runner import RunSpec
from crsaet.experiments.store import ResultStore
from crsaet.experiments.suite import (
    DEFAULT_METHOD,
    SUITE_METHODS,
    SUITE_VERSION,
    all_read_steps,
    family_of,
    last_target_steps,
    leaderboard,
    scenario_bound,
    suite_studies,
)
from crsaet.scenarios.generate import FAMILIES


def test_the_suite_is_fixed_and_versioned() -> None:
    a, b = suite_studies(), suite_studies()
    assert len(a) == 40 == len(FAMILIES) * 5
    assert all(n.startswith(f"suite-{SUITE_VERSION}/") for n in a)
    assert [s.scenario.config_hash() for s in a.values()] == [
        s.scenario.config_hash() for s in b.values()
    ]
    assert {family_of(s) for s in a.values()} == set(FAMILIES)
    assert all([m for m, _ in s.methods] == list(SUITE_METHODS) for s in a.values())
    assert len(resolve_studies("suite")) == 40
    assert [family_of(s) for s in resolve_studies("suite:cluttered")] == ["cluttered"] * 5
    with pytest.raises(CrsAetError, match="suite family"):
        resolve_studies("suite:nope")


def _result(steps: int, found: bool) -> dict[str, object]:
    detections = [steps // 2, steps] if found else [None, steps]
    return {
        "found_all": found,
        "steps_to_all": steps if found else None,
        "steps": steps,
        "detection_steps": detections,
        "unread_detections": steps % 4,
        # target 0 first read 5 steps before its detection; target 1 read at half the run
        "first_read_steps": [max(1, steps // 2 - 5), steps // 2 if found else None],
    }


def test_leaderboard_pairs_runs_by_scenario_and_seed(tmp_path: Path) -> None:
    full = list(suite_studies(["cluttered"]).values())[:2]
    methods = _presets([DEFAULT_METHOD, "sweep"])
    studies = [Study(s.name, s.scenario, methods, s.baseline, s.focus) for s in full]
    table = {
        (0, DEFAULT_METHOD): [(0, 40, True), (1, 50, True)],
        (0, "sweep"): [(0, 50, True), (1, 70, True)],
        (1, DEFAULT_METHOD): [(0, 30, True)],
        (1, "sweep"): [(0, 300, False), (1, 99, True)],  # seed 1 has no default run
    }
    with ResultStore(tmp_path / "r.sqlite") as store:
        for (k, label), runs in table.items():
            st = studies[k]
            method = dict(st.methods)[label]
            for seed, steps, found in runs:
                store.put_ok(
                    RunSpec(st.name, st.scenario, label, method, seed).key, _result(steps, found)
                )
        rows = {(r.group, r.method): r for r in leaderboard(studies, store)}
    overall = rows[("overall", "sweep")]
    assert overall.runs == 4 and overall.success == pytest.approx(0.75)
    assert overall.censored_mean == pytest.approx((50 + 70 + 300 + 99) / 4)
    assert overall.pairs == 3 and overall.diff_vs_default == pytest.approx((10 + 20 + 270) / 3)
    assert overall.diff_ci95_low is not None and overall.diff_ci95_low < 100.0
    refs = [scenario_bound(s.scenario).bound_steps for s in studies]
    assert all(r is not None and r > 0 for r in refs)
    ratio = np.mean([50 / refs[0], 70 / refs[0], 300 / refs[1], 99 / refs[1]])  # type: ignore[operator]
    assert overall.steps_over_bound == pytest.approx(ratio)
    causal = [scenario_bound(s.scenario).causal_bound_steps for s in studies]
    assert all(c is not None and c >= r for c, r in zip(causal, refs, strict=True))  # type: ignore[operator]
    ratio_c = np.mean([50 / causal[0], 70 / causal[0], 300 / causal[1], 99 / causal[1]])  # type: ignore[operator]
    assert overall.steps_over_causal == pytest.approx(ratio_c)
    # the end game: second-to-last detection to the last, over the runs that found all
    assert overall.last_target == pytest.approx((25 + 35 + 50) / 3)
    assert overall.unread == pytest.approx(np.mean([50 % 4, 70 % 4, 300 % 4, 99 % 4]))
    # every target read or detected: at half the run, or never (the run's 300 steps)
    read = np.mean([25 / refs[0], 35 / refs[0], 300 / refs[1], 49 / refs[1]])  # type: ignore[operator]
    assert overall.read_over_bound == pytest.approx(read)
    default = rows[("cluttered", DEFAULT_METHOD)]
    assert default.diff_vs_default is None and default.runs == 3 and default.success == 1.0
    with ResultStore(tmp_path / "r.sqlite") as store:  # paired against another method
        other = {(r.group, r.method): r for r in leaderboard(studies, store, baseline="sweep")}
    flipped = other[("overall", DEFAULT_METHOD)]
    assert flipped.pairs == 3 and flipped.diff_vs_default == pytest.approx(-(10 + 20 + 270) / 3)
    assert other[("overall", "sweep")].diff_vs_default is None
    with ResultStore(tmp_path / "r.sqlite") as store:
        text = (write_report(studies, store, tmp_path / "rep", figures=False)).read_text()
    assert f"Benchmark suite {SUITE_VERSION}" in text and "### overall" in text
    assert "### cluttered" in text and studies[0].scenario.name not in text
    tails = [last_target_steps(scenario_bound(s.scenario).target_steps) for s in studies]
    assert f"its last target {np.mean(tails):.1f}," in text and "| last target |" in text
    assert "| unread |" in text and "| read / bound |" in text
    overall_part = text.split("### overall", 1)[1]
    sweep_line = next(x for x in overall_part.splitlines() if x.startswith("| sweep |"))
    assert f"| {np.mean([50 % 4, 70 % 4, 300 % 4, 99 % 4]):.2f} |" in sweep_line


def test_all_read_steps_takes_each_targets_earlier_of_reading_and_detection() -> None:
    def run(reads: list[int | None], found: list[int | None]) -> dict[str, object]:
        return {"steps": 90, "first_read_steps": reads, "detection_steps": found}

    assert all_read_steps(run([12, 30], [14, 40])) == 30.0  # read before detected
    assert all_read_steps(run([12, 30], [14, 20])) == 20.0  # detected before read (SPEC §8)
    assert all_read_steps(run([12, None], [14, 25])) == 25.0  # detected, never read
    assert all_read_steps(run([12, None], [14, None])) == 90.0  # neither: the run's steps
    assert np.isnan(all_read_steps({"steps": 90, "detection_steps": [3]}))  # older run
    assert np.isnan(all_read_steps(run([], [3])))
    with pytest.raises(StoreError, match="corrupt"):
        all_read_steps(run([1, 2], [3]))


def test_read_over_bound_is_blank_unless_every_run_has_its_readings(tmp_path: Path) -> None:
    st = next(iter(suite_studies(["cluttered"]).values()))
    st = Study(st.name, st.scenario, _presets([DEFAULT_METHOD]), st.baseline, st.focus)
    label, method = st.methods[0]
    ref = scenario_bound(st.scenario).bound_steps
    assert ref is not None
    with ResultStore(tmp_path / "r.sqlite") as store:
        store.put_ok(RunSpec(st.name, st.scenario, label, method, 0).key, _result(40, True))
        [row] = [r for r in leaderboard([st], store) if r.group == "overall"]
        assert row.read_over_bound == pytest.approx(20 / ref)
        old = _result(60, True)
        del old["first_read_steps"]
        store.put_ok(RunSpec(st.name, st.scenario, label, method, 1).key, old)
        [row] = [r for r in leaderboard([st], store) if r.group == "overall"]
    assert row.runs == 2 and np.isnan(row.read_over_bound)


def test_every_study_table_shows_the_computed_bound(tmp_path: Path) -> None:
    study = resolve_studies("scenario1")[0]
    label, method = study.methods[0]
    with ResultStore(tmp_path / "r.sqlite") as store:
        store.put_ok(
            RunSpec(study.name, study.scenario, label, method, 0).key,
            {
                **_result(60, True),
                "coverage_final": 0.5,
                "step_time_ms": {"median": 1.0},
                "assignment_conflicts": 0,
                "min_separation_m": 50.0,
                "nfz_entries": 0,
            },
        )
        text = markdown_table(study, summarise(study, store))
    assert "Perfect-information reference: **39 steps**" in text
    assert "lower bound for any method: 33 steps" in text
