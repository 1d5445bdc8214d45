"""Study summaries: the separation columns report the worst run, not a mean."""

from __future__ import annotations

from pathlib import Path

from crsaet.experiments.paper import Study, resolve_studies
from crsaet.experiments.report import markdown_table, summarise
from crsaet.experiments.runner import RunSpec
from crsaet.experiments.store import ResultStore
from crsaet.scenarios import resolve
from crsaet.sim.engine import run_mission
from crsaet.sim.methods import get_method


def test_separation_columns_show_the_worst_run(tmp_path: Path) -> None:
    sc = resolve("prediction").model_copy(update={"max_steps": 4})
    method = get_method("sweep")
    study = Study("t", sc, (("sweep", method),), baseline="sweep", focus="sweep")
    base = run_mission(sc, method, 0).to_dict()
    runs = [(300.0, 0, 0), (42.0, 7, 1), (95.0, 12, 0)]  # (min sep, violations, unsafe)
    with ResultStore(tmp_path / "r.sqlite") as store:
        for seed, (sep, viol, unsafe) in enumerate(runs):
            res = {
                **base,
                "seed": seed,
                "min_separation_m": sep,
                "separation_violations": viol,
                "separation_unsafe_steps": unsafe,
            }
            store.put_ok(RunSpec("t", sc, "sweep", method, seed).key, res)
        (row,) = summarise(study, store)
    assert row.min_separation_m == 42.0  # the worst run, not the mean (145.7)
    assert row.separation_violations == 12  # the most in one run, not the mean
    assert row.runs_below_half == 1  # 42 m < D_safe / 2 = 50 m
    assert row.separation_unsafe_steps == 1
    assert "42.0 / 12 / 1" in markdown_table(study, [row])


def test_separation_studies_pair_each_method_with_itself_unguarded() -> None:
    studies = resolve_studies("separation")
    assert {s.scenario.name for s in studies} == {
        "prediction",
        "scenario1",
        "scenario2",
        "scenario3",
        "multi-entry",
    }
    for s in studies:
        (off_label, off), (on_label, on) = s.methods
        assert s.baseline == off_label == f"{on_label} unguarded" and s.focus == on_label
        assert on.planner.safety.separation_guard and not off.planner.safety.separation_guard
        assert on.model_copy(update={"planner": off.planner}) == off
    assert all(
        s.methods[1][1].name in ("imraa", "crs-aet") for s in resolve_studies("separation-paper")
    )


def test_every_method_of_the_main_studies_has_a_separation_comparison() -> None:
    covered = {
        (s.scenario.name, s.focus)
        for group in ("separation", "separation-paper", "separation-baselines")
        for s in resolve_studies(group)
    }
    main = {
        (st.scenario.name, label)
        for name in ("prediction", "scenario1", "scenario2", "scenario3")
        for st in resolve_studies(name)
        for label, _ in st.methods
    }
    assert main <= covered, sorted(main - covered)


def test_every_sensitivity_variant_is_paired_with_itself_unguarded() -> None:
    from crsaet.experiments.paper import SEPARATION_SENSITIVITY, extra_studies

    studies = resolve_studies("separation-sensitivity")
    variants = {
        (name, label, m)
        for name in SEPARATION_SENSITIVITY
        for label, m in extra_studies()[name].methods
    }
    assert len(studies) == len(variants) == 5 + 2 + 36
    paired = set()
    for s in studies:
        (off_label, off), (on_label, on) = s.methods
        assert off_label == f"{on_label} unguarded" and s.baseline == off_label
        assert on.planner.safety.separation_guard and not off.planner.safety.separation_guard
        assert on.model_copy(update={"planner": off.planner}) == off
        study = s.name.removeprefix("separation-").removesuffix(f"-{on_label}")
        paired.add((study, on_label, on))
    assert paired == variants
