"""The prediction-accuracy study on the mission's simulator: paper Tables 9, 10 and 11.

One run is one chase (a seed) scored for one prediction variant. A chase is simulated with
the mission's own parts: :class:`~crsaet.world.world.World` (the SPEC §3 target model, or
replayed recorded tracks), the Dubins step model of the fleet, :func:`~crsaet.world.sensor.sense`,
the communication model (:func:`~crsaet.belief.comms.neighbour_graph`,
:class:`~crsaet.belief.comms.Exchange`) and :class:`~crsaet.belief.maps.BeliefMaps`. Only the
UAVs' guidance differs from a mission: instead of a planner, each UAV steers (with the
step model's largest command) towards its own aim point on a circle of its stand-off radius
around the target, revolving once per ``orbit_period`` steps, so the UAVs circle, overshoot
and re-approach, and every variant is scored on the same trajectories and sensor draws.

Per variant the UAVs run the closed loop of a mission (tracker -> prediction -> Bayes on the
readings they received) and, at every scored step, are scored (docs/prediction.md):

* Table 10: 1- and 3-step position RMSE of the gate centroid and direction accuracy;
* Table 9: mean localisation error of the tracks, probability convergence steps and the
  share of the belief on the target (coverage efficiency, defined there).

Runs go through :func:`crsaet.experiments.runner.run_specs` into a
:class:`~crsaet.experiments.store.ResultStore`, so a study resumes where it stopped.

The parts live in :mod:`~crsaet.experiments.prediction_chase` (settings, variants, the
chase), :mod:`~crsaet.experiments.prediction_scoring` (one variant on one chase) and
:mod:`~crsaet.experiments.prediction_tables` (rows and tables); this module runs the study
and re-exports their public names.

Example:
    >>> res = run_prediction_study(seeds=range(1), settings=StudySettings(steps=12),
    ...                            variants=table10_variants()[:2])
    >>> [r.label for r in res.rows]
    ['isotropic', 'directional pi/4']
"""

import hashlib
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from crsaet.config import MethodConfig, PredictorKind, Scenario
from crsaet.errors import CrsAetError
from crsaet.experiments.prediction_chase import (
    Chase,
    StudySettings,
    Variant,
    chase_scenario,
    default_variants,
    learned_variants,
    reference_variants,
    sdd_settings,
    simulate_chase,
    table9_variants,
    table10_variants,
    table11_variants,
)
from crsaet.experiments.prediction_scoring import (
    VariantRun,
    execute_chase,
    gate_centroid,
    mass_on_target,
    run_variant,
)
from crsaet.experiments.prediction_tables import (
    PredictionStudyResult,
    StudyRow,
    make_row,
)

FIGURE_VARIANTS = ("isotropic", "directional pi/4", "directional pi/6", "adaptive pi/6")
"""Variants drawn in Fig. 15."""
FIGURE_SEEDS = 3
"""The first seeds whose maps are kept for Fig. 15."""


def study_name(settings: StudySettings) -> str:
    """The store's study name: the chase settings are part of every run's identity."""
    kind = "sdd" if settings.replay is not None else "sim"
    return f"prediction-accuracy/{kind}/{settings.identity()}"


def study_specs(
    seeds: Sequence[int],
    settings: StudySettings,
    variants: Sequence[Variant],
    base: Scenario | None = None,
) -> list[Any]:
    """One :class:`~crsaet.experiments.runner.RunSpec` per (seed, distinct variant)."""
    from crsaet.experiments.runner import RunSpec

    opts = {
        "settings": settings.to_dict(),
        "base": None if base is None else base.model_dump(mode="json"),
    }
    name = study_name(settings)
    specs = []
    seen: set[str] = set()
    for v in variants:
        key = v.config.model_dump_json()
        if key in seen:  # Table 10's pi/6 is Table 11's gamma 0.10 and Table 9's 8-connectivity
            continue
        seen.add(key)
        for s in seeds:
            specs.append(
                RunSpec(
                    name,
                    chase_scenario(s, settings, base),
                    _run_label(v),
                    MethodConfig(prediction=v.config),
                    int(s),
                    "chase",
                    opts,
                )
            )
    return specs


def _run_label(v: Variant) -> str:
    """A run's label: a hash of its configuration (and of the learned weights it loads)."""
    # only non-default values, so an option added later leaves stored runs' identity as is
    blob = v.config.model_dump_json(exclude_defaults=True)
    if v.config.kind is PredictorKind.LEARNED:
        from crsaet.prediction.learned import LearnedWeights

        meta = LearnedWeights.load(v.config.learned_weights).meta
        blob += str(meta.get("training_hash", ""))
    return "prediction:" + hashlib.sha256(blob.encode()).hexdigest()[:12]


def run_prediction_study(
    seeds: Iterable[int] = range(30),
    out_dir: Path | None = None,
    figures_dir: Path | None = None,
    *,
    settings: StudySettings | None = None,
    variants: Sequence[Variant] | None = None,
    workers: int = 1,
    db: Path | None = None,
    base: Scenario | None = None,
    name: str = "prediction_study",
    on_progress: Callable[[Any], None] | None = None,
) -> PredictionStudyResult:
    """Run the prediction study (Tables 9, 10, 11) through the runner and the store.

    Args:
        seeds: one chase per seed (the same chases for every variant).
        out_dir: if given, the tables are written there as Markdown and CSV.
        figures_dir: if given, Fig. 5 and Fig. 15 are drawn there (PNG).
        settings: chase parameters (:func:`sdd_settings` for replayed SDD tracks).
        variants: rows to run (default: :func:`default_variants`).
        workers: processes (runs are independent; results do not depend on it).
        db: results database; runs found there are not run again (None: a temporary one).
        base: scenario whose area, fleet, sensing, prior and comms the chases use.
        name: file stem of the written tables.

    Returns:
        The result with one :class:`StudyRow` per variant.
    """
    from crsaet.experiments.runner import run_specs
    from crsaet.experiments.store import ResultStore

    st = settings or StudySettings()
    vs = list(variants) if variants is not None else default_variants()
    seed_list = tuple(int(s) for s in seeds)
    if not seed_list:
        raise CrsAetError("the prediction study needs at least one seed")
    t0 = time.perf_counter()
    specs = study_specs(seed_list, st, vs, base)
    with tempfile.TemporaryDirectory() as tmp:
        store = ResultStore(db if db is not None else Path(tmp) / "prediction.sqlite")
        prog = run_specs(specs, store, jobs=workers, on_progress=on_progress)
        if prog.failed:
            raise CrsAetError(
                f"{prog.failed} prediction-study run(s) failed; see the store {store.path}"
            )
        runs: dict[tuple[str, int], VariantRun] = {}
        for spec in specs:
            res = store.get(spec.key)
            if res is None:
                raise CrsAetError(
                    f"the store {store.path} holds no result for {spec.label} seed {spec.seed}"
                )
            runs[(spec.label, spec.seed)] = VariantRun.from_dict(res)
        store.close()
    rows = [make_row(v, [runs[(_run_label(v), s)] for s in seed_list], st.steps) for v in vs]
    first = _run_label(vs[0])
    result = PredictionStudyResult(
        rows=rows,
        seeds=seed_list,
        settings=st,
        evasion_share=float(np.mean([runs[(first, s)].evasion_share for s in seed_list])),
        elapsed=time.perf_counter() - t0,
        name=name,
    )
    if figures_dir is not None:
        result.snapshots = figure_snapshots(seed_list[:FIGURE_SEEDS], st, vs, base)
    if out_dir is not None:
        result.write(Path(out_dir))
    if figures_dir is not None:
        from crsaet.viz.prediction_figures import write_figures

        write_figures(result, Path(figures_dir))
    return result


def figure_snapshots(
    seeds: Sequence[int],
    settings: StudySettings,
    variants: Sequence[Variant],
    base: Scenario | None = None,
) -> dict[str, dict[tuple[int, int], dict[str, Any]]]:
    """The prior maps of the Fig. 15 variants on the first chases (rerun in this process)."""
    snaps: dict[str, dict[tuple[int, int], dict[str, Any]]] = {}
    chosen = [v for v in variants if v.label in FIGURE_VARIANTS]
    for s in seeds:
        chase = simulate_chase(s, settings, base)
        for v in chosen:
            rec = run_variant(chase, v, settings, record=True).snapshot or {}
            for k, snap in rec.items():
                snaps.setdefault(v.label, {})[(s, k)] = snap
    return snaps


__all__ = [
    "Chase",
    "PredictionStudyResult",
    "StudyRow",
    "StudySettings",
    "Variant",
    "chase_scenario",
    "default_variants",
    "execute_chase",
    "gate_centroid",
    "learned_variants",
    "mass_on_target",
    "reference_variants",
    "run_prediction_study",
    "run_variant",
    "sdd_settings",
    "simulate_chase",
    "study_specs",
    "table9_variants",
    "table10_variants",
    "table11_variants",
]
