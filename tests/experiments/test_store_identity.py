"""A method keeps its stored identity across the planner key groups.

``data/method_hashes_v1.json`` holds the method hash of every method of every paper study
(paper, sensitivity and separation studies: 255 labels, 114 distinct methods) as the code
of before the groups computed it, the flat ``planner.separation_guard`` included. A
database written then resumes without rerunning anything, and no stored run of one
method is taken for another. The oracle's entries were renewed when it took the default
method's prediction (escape-field advection): its runs are new runs, as they must be.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import crsaet
from crsaet.experiments.paper import (
    extra_studies,
    main_studies,
    resolve_studies,
    separation_sensitivity_studies,
    separation_studies,
)
from crsaet.experiments.runner import RunSpec
from crsaet.experiments.store import ResultStore, RunKey

PINNED = json.loads((Path(__file__).parent / "data" / "method_hashes_v1.json").read_text())


def test_every_study_method_keeps_the_hash_of_before_the_groups() -> None:
    studies = {
        **main_studies(),
        **extra_studies(),
        **separation_studies(),
        **separation_sensitivity_studies(),
    }
    now = {
        f"{name} / {label}": RunSpec(name, st.scenario, label, m, 0).key.method_hash
        for name, st in studies.items()
        for label, m in st.methods
    }
    # studies added later have no pinned hash; every pinned one must still be there
    assert {k: now.get(k) for k in PINNED} == PINNED
    guarded = [k for k in PINNED if k.startswith("separation-scenario1-sweep")]
    assert len({PINNED[k] for k in guarded}) == 2  # the guard is part of the identity


def test_a_study_stored_before_the_groups_resumes_without_rerunning(tmp_path: Path) -> None:
    (study,) = resolve_studies("separation-scenario1-sweep")
    db = tmp_path / "old.sqlite"
    with ResultStore(db) as store:
        for label, _ in study.methods:
            for seed in (0, 1):
                key = RunKey(
                    study.name,
                    study.scenario.name,
                    study.scenario.config_hash(),
                    label,
                    PINNED[f"{study.name} / {label}"],
                    seed,
                    crsaet.__version__,
                )
                store.put_ok(key, {"label": label, "seed": seed})
    r = subprocess.run(
        [sys.executable, "-m", "crsaet.cli", "experiment", study.name, "--runs", "3",
         "--jobs", "1", "--db", str(db)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "2 runs done, 4 already in" in r.stderr
    with ResultStore(db, readonly=True) as store:
        rows = list(store.rows(study.name))
    assert len(rows) == 6
    fresh = {(x["method"], x["seed"]) for x in rows if "steps" in x["result"]}
    assert fresh == {("sweep", 2), ("sweep unguarded", 2)}
    for x in rows:  # the old rows are kept under their own method, not rerun or relabelled
        if x["seed"] < 2:
            assert x["result"] == {"label": x["method"], "seed": x["seed"]}
