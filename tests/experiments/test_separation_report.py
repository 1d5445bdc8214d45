"""The separation evidence table: guarded against unguarded, worst runs, pooled pairs."""

from __future__ import annotations

from pathlib import Path

from crsaet.experiments import separation_report
from crsaet.experiments.paper import separation_study
from crsaet.experiments.report import write_report
from crsaet.experiments.runner import RunSpec
from crsaet.experiments.store import ResultStore
from crsaet.sim.engine import run_mission


def test_pairs_and_the_pooled_difference_from_hand_computed_runs(tmp_path: Path) -> None:
    st = separation_study("scenario1", "sweep")
    st = type(st)(
        st.name,
        st.scenario.model_copy(update={"max_steps": 3}),
        st.methods,
        baseline=st.baseline,
        focus=st.focus,
    )
    (off_label, _), (on_label, on) = st.methods
    base = run_mission(st.scenario, on, 0).to_dict()
    # (steps, found, min separation, violations, interventions) per seed and arm
    arms = {
        on_label: [(40, True, 120.0, 0, 3), (50, True, 110.0, 0, 5), (300, False, 105.0, 0, 7)],
        off_label: [(38, True, 30.0, 9, 0), (44, True, 80.0, 2, 0), (300, False, 45.0, 4, 0)],
    }
    with ResultStore(tmp_path / "s.sqlite") as store:
        for label, method in st.methods:
            for seed, (steps, found, sep, viol, inter) in enumerate(arms[label]):
                res = {
                    **base,
                    "seed": seed,
                    "steps": steps,
                    "steps_to_all": steps if found else None,
                    "found_all": found,
                    "min_separation_m": sep,
                    "separation_violations": viol,
                    "separation_interventions": inter,
                }
                store.put_ok(RunSpec(st.name, st.scenario, label, method, seed).key, res)
        (p,) = separation_report.pairs([st], store)
        text = separation_report.markdown([st], store)
        report = write_report([st], store, tmp_path / "rep", figures=False).read_text()
    assert p.diffs == (2, 6, 0)
    assert (p.on.found, p.off.found) == (2, 2)
    assert p.on.separation.min_separation_m == 105.0 and p.off.separation.min_separation_m == 30.0
    assert (p.on.separation.runs_below_half, p.off.separation.runs_below_half) == (
        0,
        2,
    )  # 30 and 45 m < 50 m
    assert (p.off.separation.worst_violations, p.off.separation.total_violations) == (9, 15)
    assert p.on.interventions_per_run == 5.0
    # mean 8/3 = 2.67 steps over an unguarded censored mean of 382/3 = 127.3 -> +2.1 %
    assert "+2.7 [" in text and "(+2.1 %)" in text
    assert "| 105.0 / 30.0 | 0 / 2 |" in text
    assert "Pooled over 1 studies: 3 guarded runs" in text
    assert text in report
