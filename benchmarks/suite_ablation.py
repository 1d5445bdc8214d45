"""What the learned predictor's lead on the suite is made of: paired ablations on tuning seeds.

Runs variants of ``crs-aet+`` on the 40 suite scenarios (8 families x generator seeds 0-4)
at tuning run seeds (1000 and 1001 unless ``--seeds``), two processes, and prints for each
variant the censored mean, the paired difference to ``crs-aet+`` with its 95 % interval
(1.96 standard errors), the difference per family, and the mean number of detections per run
credited while no UAV read the target's cell (``unread_detections``). Results are kept in
``--out`` (JSON lines), so a rerun only adds what is missing; the file is not keyed by the
code's version, so start a new one after changing the code. A third table sets the steps
until every target had been inside a footprint (``first_read_steps``, the routing
reference's own measure) beside the censored steps, with the confirmation latency (detection
minus first reading).

Variants (the predictors below are registered here, for this script only):

* ``crs-aet+``, ``crs-aet-learned+``: the presets;
* ``learned-chi1`` / ``learned-chi0``: the learned predictor fed chi = 1 / 0.01 everywhere
  (its head then moves every cell's mass as on unseen / on just-searched ground);
* ``dilate95``: no diffusion; the prior is ``0.95 x`` the 3 x 3 maximum of the posterior
  (then peak-hold): swept ground refilled from every side at one cell a step;
* ``gamma0.3``: DG-Prediction with gamma = 0.3 instead of 0.1;
* ``flee8`` / ``flee15`` / ``flee25``: ``crs-aet+`` with escape-field advection
  (``prediction.flee_speed`` 8 / 15 / 25 m/s; ``flee15`` is the ``crs-aet-escape+`` preset):
  every cell within R_t of a UAV the map's owner knows takes the largest posterior up to
  ``flee_speed x T_s`` upstream along the escape field;
* ``bonus100`` / ``bonus1000``: J_T's cell weight raised by 100 / 1000 where one positive
  reading would reach delta_p;
* ``noxi`` / ``flee15-noxi``: J_T without Eq. 10's xi (a cell at or above delta_p earns its
  p too), with ``crs-aet+``'s prediction / with ``flee15``'s;
* ``routing-oracle``: the oracle with its allocation replaced by the routing reference's
  target sequences (``crsaet bound``): each UAV pursues, on the true positions, the next
  target of its sequence not yet found (a perfect-information reference);
* the suite's other methods by their preset names (``no-allocation+``, ``dhba+``, ...);
* ``read:<variant>``: the same method on scenarios with ``uav.confirm_by_reading = true``
  (a detection needs a positive reading of the target's cell taken at that step).

Run: ``python benchmarks/suite_ablation.py [--variants a,b,...] [--seeds 1000,1001]``;
``--weights`` prints the learned head's weights on uniform ground instead. A second table
gives, per variant and family, the unread detections per run and their share.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
from collections import defaultdict
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from crsaet.allocation.base import ALLOCATORS
from crsaet.belief.assignment import Assignment
from crsaet.config import PredictionConfig, Scenario
from crsaet.experiments.suite import all_read_steps, scenario_bound
from crsaet.prediction import PREDICTORS
from crsaet.prediction.base import map_active_rows
from crsaet.prediction.learned import OFFSETS, ChiTracker, LearnedPredictor, LearnedWeights
from crsaet.scenarios.generate import FAMILIES, generate
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method

F64 = NDArray[np.float64]


class FixedChi(ChiTracker):
    """A ChiTracker whose chi is one value everywhere, whatever the UAVs have seen."""

    value = 1.0

    def update(self, knowledge: Any) -> F64:
        return np.full_like(super().update(knowledge), self.value)


def learned_fixed_chi(value: float) -> Any:
    def make(config: PredictionConfig, scenario: Scenario) -> LearnedPredictor:
        p = LearnedPredictor(config, scenario)
        chi = FixedChi(p.grid, scenario.n_uavs, scenario.uav.sensor_radius, 0.02)
        chi.value = value
        p.chi = chi
        return p

    return make


class Dilate:
    """The prior is ``alpha`` times the 3 x 3 maximum of the posterior."""

    name = "dilate"

    def __init__(self, config: PredictionConfig, scenario: Scenario, alpha: float) -> None:
        self.shape = scenario.grid.shape
        self.alpha = alpha

    def predict(self, prob: F64, knowledge: Any, tracks: Any) -> F64:
        def fn(p: F64) -> F64:
            m = p.reshape(p.shape[0], *self.shape)
            out = self.alpha * ndimage.maximum_filter(m, size=(1, 3, 3), mode="nearest")
            return np.asarray(out.reshape(p.shape), dtype=np.float64)

        return map_active_rows(prob, knowledge.active, fn)


def confirm_bonus(bonus: float) -> Any:
    """J_T's cell weight plus ``bonus`` where one positive reading would confirm (the prior
    odds at least (delta_p / (1 - delta_p)) p_f / p_d = 9 / 4: p >= 0.692), below delta_p."""
    from crsaet.planning import objective

    plain = objective.target_weights

    def weights(prob: F64, threshold: float) -> F64:
        one_hit = prob >= 9.0 / 13.0
        return np.asarray(
            plain(prob, threshold) + np.where(one_hit & (prob < threshold), bonus, 0.0)
        )

    return weights


BONUS = {"bonus100": 100.0, "bonus1000": 1000.0}


def without_xi(prob: F64, threshold: float) -> F64:
    """J_T's cell weight without Eq. 10's xi: a cell at or above delta_p earns its p too."""
    return np.asarray(prob, dtype=np.float64)


WEIGHTS: dict[str, Any] = {
    **{name: confirm_bonus(b) for name, b in BONUS.items()},
    "noxi": without_xi,
    "flee15-noxi": without_xi,
}
"""Variants that replace J_T's cell weight (:func:`crsaet.planning.objective.target_weights`)."""


ROUTES: dict[str, Any] = {}
"""The routing reference's target sequences of the scenario being run (set per job)."""


class Routing:
    """Each UAV pursues, on the truth-fed tracks, the next target not yet found of its
    sequence in the routing reference (``crsaet bound``); it explores while that target has
    not appeared, and once its sequence is done."""

    name = "routing"

    def __init__(self, config: Any, scenario: Scenario) -> None:
        self.sequences: list[list[int]] = ROUTES["sequences"]

    def allocate(self, knowledge: Any, tracks: Any) -> Assignment:
        n, t = knowledge.n_uavs, tracks.n_targets
        out = Assignment.unassigned(n, t)
        found = knowledge.found if knowledge.found.size else np.zeros(t, dtype=bool)
        for i in np.flatnonzero(knowledge.active):
            for j in self.sequences[i]:
                if found[j]:
                    continue
                if tracks.valid[i, j]:
                    out.target[i] = j
                    out.goal[i] = tracks.position[i, j]
                break
        return out


def register() -> None:
    for name, factory in (
        ("learned-chi1", learned_fixed_chi(1.0)),
        ("learned-chi0", learned_fixed_chi(0.01)),
        ("dilate95", lambda c, s: Dilate(c, s, 0.95)),
    ):
        if name not in PREDICTORS:
            PREDICTORS.register(name, factory)
    if "routing" not in ALLOCATORS:
        ALLOCATORS.register("routing", Routing)


VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "crs-aet+": ("crs-aet+", {}),
    "crs-aet-learned+": ("crs-aet-learned+", {}),
    "learned-chi1": ("crs-aet+", {"prediction": {"kind": "learned-chi1"}}),
    "learned-chi0": ("crs-aet+", {"prediction": {"kind": "learned-chi0"}}),
    "dilate95": ("crs-aet+", {"prediction": {"kind": "dilate95"}}),
    "gamma0.3": ("crs-aet+", {"prediction": {"gamma": 0.3}}),
    **{f"flee{v}": ("crs-aet+", {"prediction": {"flee_speed": float(v)}}) for v in (8, 15, 25)},
    **{name: ("crs-aet+", {}) for name in BONUS},
    "routing-oracle": ("oracle", {"allocation": {"kind": "routing"}}),
    "noxi": ("crs-aet+", {}),
    "flee15-noxi": ("crs-aet+", {"prediction": {"flee_speed": 15.0}}),
    **{
        m: (m, {}) for m in ("no-allocation+", "dhba+", "gp-baseline+", "greedy", "sweep", "oracle")
    },
}


def scenario(family: str, gen_seed: int, reading: bool) -> Scenario:
    sc = generate(family, gen_seed)
    if reading:
        sc = sc.model_copy(update={"uav": sc.uav.model_copy(update={"confirm_by_reading": True})})
    return sc


def run_one(job: tuple[str, str, int, int]) -> dict[str, Any]:
    register()
    variant, family, gen_seed, seed = job
    reading = variant.startswith("read:")
    preset, overrides = VARIANTS[variant.removeprefix("read:")]
    sc = scenario(family, gen_seed, reading)
    ROUTES["sequences"] = scenario_bound(sc).sequences
    from crsaet.planning import objective

    plain = objective.target_weights
    name = variant.removeprefix("read:")
    if name in WEIGHTS:
        objective.target_weights = WEIGHTS[name]
    try:
        r = Mission(sc, get_method(preset, overrides), seed, record=False).run()
    finally:
        objective.target_weights = plain
    return {
        "variant": variant,
        "family": family,
        "gen_seed": gen_seed,
        "seed": seed,
        "steps": r.steps_to_all if r.found_all else sc.max_steps,
        "found": r.found_all,
        "unread": r.unread_detections,
        "first_read": r.first_read_steps,
        "detections": r.detection_steps,
        "max_steps": sc.max_steps,
    }


def ci95(values: list[float]) -> float:
    return 1.96 * statistics.stdev(values) / len(values) ** 0.5 if len(values) > 1 else 0.0


def report(rows: list[dict[str, Any]], variants: list[str]) -> None:
    by: dict[str, dict[tuple[str, int, int], dict[str, Any]]] = defaultdict(dict)
    for r in rows:
        by[r["variant"]][(r["family"], r["gen_seed"], r["seed"])] = r
    fams = [f for f in FAMILIES if f != "scale"]
    print(
        "| variant | runs | success | censored mean | minus the same rule's crs-aet+ [95 % CI] "
        "| unread per run | " + " | ".join(fams) + " |"
    )
    print("|---" * (6 + len(fams)) + "|")
    for v in variants:
        base = by["read:crs-aet+" if v.startswith("read:") else "crs-aet+"]
        data = by.get(v, {})
        keys = sorted(k for k in data if k in base)
        if not keys:
            continue
        d = [data[k]["steps"] - base[k]["steps"] for k in keys]
        fam = defaultdict(list)
        for k, x in zip(keys, d, strict=True):
            fam[k[0]].append(x)
        per = " | ".join(f"{np.mean(fam[f]):+.1f}" if fam[f] else "-" for f in fams)
        print(
            f"| {v} | {len(keys)} | {100 * np.mean([data[k]['found'] for k in keys]):.0f} % "
            f"| {np.mean([data[k]['steps'] for k in keys]):.1f} "
            f"| {np.mean(d):+.1f} [{np.mean(d) - ci95(d):+.1f}, {np.mean(d) + ci95(d):+.1f}] "
            f"| {np.mean([data[k]['unread'] for k in keys]):.2f} | {per} |"
        )


def unread_table(rows: list[dict[str, Any]], variants: list[str]) -> None:
    """Per variant and family: unread detections per run, their share of the detections of
    the runs that found every target (one per target), and the share of runs with one."""
    targets = {(f, g): generate(f, g).n_targets for f in FAMILIES if f != "scale" for g in range(5)}
    print("\n| variant | family | runs | unread per run | of all detections | runs with one |")
    print("|---|---|---|---|---|---|")
    for v in variants:
        mine = [r for r in rows if r["variant"] == v]
        for fam in [*(f for f in FAMILIES if f != "scale"), "overall"]:
            sel = [r for r in mine if fam in ("overall", r["family"])]
            if not sel:
                continue
            done = [r for r in sel if r["found"]]  # their detections: one per target
            found = sum(targets[(r["family"], r["gen_seed"])] for r in done)
            share = 100 * sum(r["unread"] for r in done) / found if found else float("nan")
            print(
                f"| {v} | {fam} | {len(sel)} | {np.mean([r['unread'] for r in sel]):.2f} | "
                f"{share:.1f} % | "
                f"{100 * np.mean([r['unread'] > 0 for r in sel]):.0f} % |"
            )


def read_table(rows: list[dict[str, Any]], variants: list[str]) -> None:
    """Per variant and family: steps until every target was inside a footprint (read) or
    detected, against the routing reference (its own measure), beside the censored steps;
    and the confirmation latency, detection minus first reading, of the targets found
    after a reading (mean over them, and of the mission's last detection)."""
    bounds = {
        (f, g): scenario_bound(generate(f, g)).bound_steps
        for f in FAMILIES
        if f != "scale"
        for g in range(5)
    }
    print(
        "\n| variant | family | runs | mean bound | all read | read / bound | censored steps "
        "| steps / bound | latency per target | latency of the last |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for v in variants:
        mine = [r for r in rows if r["variant"] == v and "first_read" in r]
        for fam in [*(f for f in FAMILIES if f != "scale"), "overall"]:
            sel = [r for r in mine if fam in ("overall", r["family"])]
            if not sel:
                continue
            b = [bounds[(r["family"], r["gen_seed"])] for r in sel]
            seen = [
                all_read_steps(
                    {
                        "steps": r["max_steps"],
                        "first_read_steps": r["first_read"],
                        "detection_steps": r["detections"],
                    }
                )
                for r in sel
            ]
            lat, last = [], []
            for r in sel:
                pairs = [
                    (d, d - f)
                    for f, d in zip(r["first_read"], r["detections"], strict=True)
                    if f is not None and d is not None and f <= d
                ]
                lat += [x for _, x in pairs]
                if r["found"] and pairs:
                    last.append(max(pairs)[1])
            print(
                f"| {v} | {fam} | {len(sel)} | {np.mean(b):.1f} | {np.mean(seen):.1f} "
                f"| {np.mean(np.divide(seen, b)):.2f} | {np.mean([r['steps'] for r in sel]):.1f} "
                f"| {np.mean(np.divide([r['steps'] for r in sel], b)):.2f} "
                f"| {np.mean(lat):.1f} | {np.mean(last):.1f} |"
            )


def weights_table() -> None:
    """The head's softmax weights for a cell in uniform ground (every neighbour alike)."""
    w = LearnedWeights.load()
    print("| chi | p | " + " | ".join(f"{o}" for o in OFFSETS) + " |")
    print("|---" * (2 + len(OFFSETS)) + "|")
    for chi in (1.0, 0.5, 0.1):
        for p in (0.2, 0.5, 0.8):
            h = np.array([p, chi, 1.0, 0.0])  # far from the border, no zone
            for ws, wm, b in zip(w.w_self, w.w_msg, w.bias, strict=True):
                msg = np.concatenate([h, np.zeros_like(h)])  # [h_n, h_n - h_m] on uniform ground
                h = np.maximum(h @ ws + msg @ wm + b, 0.0)
            logit = h @ w.head_w + w.head_b
            a = np.exp(logit - logit.max())
            a /= a.sum()
            print(f"| {chi} | {p} | " + " | ".join(f"{x:.2f}" for x in a) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--variants", default=",".join([*VARIANTS, "read:crs-aet+"]))
    ap.add_argument("--seeds", default="1000,1001")
    ap.add_argument("--out", default="suite_ablation.jsonl")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--weights", action="store_true")
    a = ap.parse_args()
    if a.weights:
        weights_table()
        return
    os.environ.setdefault("CRSAET_THREADS", "1")
    variants = a.variants.split(",")
    for v in variants:
        if v.removeprefix("read:") not in VARIANTS:
            raise SystemExit(f"error: unknown variant {v!r}; choose from {', '.join(VARIANTS)}")
    out = Path(a.out)
    rows = [json.loads(x) for x in out.read_text().splitlines()] if out.is_file() else []
    done = {(r["variant"], r["family"], r["gen_seed"], r["seed"]) for r in rows}
    seeds = [int(s) for s in a.seeds.split(",")]
    needed = [
        *dict.fromkeys(
            [
                "crs-aet+",
                *(["read:crs-aet+"] if any(v.startswith("read:") for v in variants) else []),
                *variants,
            ]
        )
    ]
    jobs = [
        (v, f, g, s)
        for v in needed
        for f in FAMILIES
        if f != "scale"
        for g in range(5)
        for s in seeds
        if (v, f, g, s) not in done
    ]
    with Pool(a.jobs) as pool, out.open("a") as fh:
        for r in pool.imap_unordered(run_one, jobs):
            fh.write(json.dumps(r) + "\n")
            fh.flush()
            rows.append(r)
    report(rows, needed)
    unread_table(rows, [v for v in needed if not v.startswith("read:")])
    read_table(rows, needed)


if __name__ == "__main__":
    main()
