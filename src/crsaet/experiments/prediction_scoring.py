"""Scoring one prediction variant on a chase: the closed loop of a mission, measured.

Per scored step every UAV's prior is scored against the true target (docs/prediction.md):
the gate centroid's 1- and 3-step error and direction, the track's localisation error,
the prior's share on the target and the step the posterior converges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.maps import BeliefMaps
from crsaet.belief.reports import apply_report, report_bump
from crsaet.config import MethodConfig, Scenario
from crsaet.experiments.prediction_chase import Chase, StudySettings, Variant, simulate_chase
from crsaet.geometry.angles import wrap
from crsaet.geometry.grid import Grid
from crsaet.prediction import Tracker, make_predictor


def gate_centroid(
    p: NDArray[np.float64], centre: NDArray[np.float64], radius: float, grid: Grid
) -> NDArray[np.float64]:
    """Centroid [m] of ``p - min`` over the cells whose centre is within ``radius`` of ``centre``.

    Falls back to ``centre`` when the gate is empty or flat.

    Example:
        >>> g = Grid(size=(180.0, 60.0), cells=(3, 1))
        >>> gate_centroid(np.array([0.2, 0.4, 0.6]), np.array([90.0, 30.0]), 70.0, g).tolist()
        [130.0, 30.0]
    """
    idx = grid.footprint_indices(np.asarray(centre, dtype=np.float64)[None, :], radius)[0]
    if idx.size == 0:
        return np.asarray(centre, dtype=np.float64).copy()
    w = p[idx] - p[idx].min()
    total = w.sum()
    if total <= 0.0:
        return np.asarray(centre, dtype=np.float64).copy()
    return np.asarray((w[:, None] * grid.center(idx)).sum(axis=0) / total, dtype=np.float64)


def mass_on_target(
    p: NDArray[np.float64],
    centre: NDArray[np.float64],
    radius: float,
    grid: Grid,
    background: float,
) -> float:
    """Share of ``sum(max(p - background, 0))`` held by the cells within ``radius`` of ``centre``.

    Example:
        >>> g = Grid(size=(180.0, 60.0), cells=(3, 1))
        >>> share = mass_on_target(np.array([0.9, 0.5, 0.7]), np.array([30.0, 30.0]), 40.0, g, 0.5)
        >>> round(share, 12)  # 0.4 of the 0.6 excess lies within 40 m of the centre
        0.666666666667
    """
    excess = np.maximum(p - background, 0.0)
    total = float(excess.sum())
    if total <= 0.0:
        return 0.0
    idx = grid.footprint_indices(np.asarray(centre, dtype=np.float64)[None, :], radius)[0]
    return float(excess[idx].sum() / total)


# --------------------------------------------------------------------------- scoring
@dataclass
class VariantRun:
    """One variant on one chase: per-sample scores (samples = UAV x scored step)."""

    error_1: NDArray[np.float64]
    error_3: NDArray[np.float64]
    correct: NDArray[np.bool_]
    localisation: NDArray[np.float64]
    """Distance [m] from each UAV's track estimate to the target."""
    mass: NDArray[np.float64]
    """Share of each UAV's prior excess probability within R_gate of the target."""
    converged: int | None
    """First step whose posterior holds p >= delta_p in the target's cell (some UAV)."""
    evasion_share: float
    snapshot: dict[int, dict[str, Any]] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "error_1": self.error_1.tolist(),
            "error_3": self.error_3.tolist(),
            "correct": self.correct.astype(int).tolist(),
            "localisation": self.localisation.tolist(),
            "mass": self.mass.tolist(),
            "converged": self.converged,
            "evasion_share": self.evasion_share,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> VariantRun:
        return cls(
            np.asarray(d["error_1"], dtype=float),
            np.asarray(d["error_3"], dtype=float),
            np.asarray(d["correct"], dtype=bool),
            np.asarray(d["localisation"], dtype=float),
            np.asarray(d["mass"], dtype=float),
            None if d["converged"] is None else int(d["converged"]),
            float(d["evasion_share"]),
        )


def run_variant(
    chase: Chase, variant: Variant, settings: StudySettings, record: bool = False
) -> VariantRun:
    """Run one variant's closed loop on a chase and score it."""
    scen = chase.scenario
    grid = scen.grid
    cfg = variant.config
    fleet = scen.uav
    n, k_steps = chase.uavs.shape[1], chase.uavs.shape[0] - 1
    tracker = Tracker(grid, cfg, scen)
    tracker.start(chase.report)
    pred = make_predictor(cfg, scen)
    maps = BeliefMaps.uniform(n, grid.n_cells, scen.prior.background)
    maps.prob = apply_report(
        maps.prob, report_bump(chase.report, grid, scen.prior.spread, scen.prior.amplitude)
    )
    active = np.ones(n, dtype=bool)
    radius = float(scen.targets[0].speed * scen.step_seconds * cfg.gate_steps + 2 * grid.dx)
    e1: list[float] = []
    e3: list[float] = []
    hit: list[bool] = []
    loc: list[float] = []
    mass: list[float] = []
    converged: int | None = None
    snaps: dict[int, dict[str, Any]] = {}
    for k in range(1, k_steps + 1):
        know = Knowledge(
            step=k,
            poses=chase.uavs[k - 1],
            active=active,
            neighbours=chase.neighbours[k - 1],
            reports=(chase.report,),
            found=np.zeros(1, dtype=bool),
        )
        p = maps.prob
        tracks = tracker.update(p, know)
        prior = pred.predict(p, know, tracks)
        if settings.burn_in <= k <= k_steps - 2:
            roll = tracker.copy()
            q = prior
            for _ in range(2):
                q = pred.predict(q, know, roll.update(q, know))
            true_move = chase.target[k] - chase.target[k - 1]
            here = chase.target[k - 1]
            for i in range(n):
                c0 = gate_centroid(p[i], here, radius, grid)
                c1 = gate_centroid(prior[i], here, radius, grid)
                c3 = gate_centroid(q[i], here, radius, grid)
                e1.append(float(np.hypot(*(c1 - chase.target[k]))))
                e3.append(float(np.hypot(*(c3 - chase.target[k + 2]))))
                move = c1 - c0
                ok = (
                    bool(np.hypot(*move) > 1e-9)
                    and abs(
                        float(
                            wrap(
                                math.atan2(move[1], move[0])
                                - math.atan2(true_move[1], true_move[0])
                            )
                        )
                    )
                    <= settings.direction_tolerance
                )
                hit.append(ok)
                loc.append(float(np.hypot(*(tracks.position[i, 0] - here))))
                mass.append(
                    mass_on_target(prior[i], chase.target[k], radius, grid, scen.prior.background)
                )
        if record and k >= settings.record_step:
            snaps[k] = {
                "step": k,
                "prior": prior[0].copy(),
                "truth": chase.target[k].copy(),
                "truth_prev": chase.target[k - 1].copy(),
                "peak": tracks.position[0, 0].copy(),
                "heading": float(tracks.heading[0, 0]),
                "uavs": chase.uavs[k - 1, :, :2].copy(),
                "evading": bool(chase.evading[k]),
                "grid": grid,
            }
        maps.prob = prior
        maps.fuse(
            chase.received[k],
            active,
            fleet.detection_prob,
            fleet.false_alarm_prob,
            fleet.uncertainty_decay,
        )
        if converged is None:
            cell = int(grid.cell_at(chase.target[k]))
            if float(maps.prob[:, cell].max()) >= fleet.confirm_threshold:
                converged = k
    ks = np.arange(settings.burn_in, k_steps - 1)
    return VariantRun(
        np.array(e1),
        np.array(e3),
        np.array(hit, dtype=bool),
        np.array(loc),
        np.array(mass),
        converged,
        float(chase.evading[ks].mean()) if ks.size else 0.0,
        snaps or None,
    )


def execute_chase(payload: dict[str, Any]) -> dict[str, Any]:
    """One run of the study in a worker (called by :func:`crsaet.experiments.runner.execute`)."""
    opts = payload["options"]
    settings = StudySettings.from_dict(opts["settings"])
    base = Scenario.model_validate(opts["base"]) if opts.get("base") else None
    chase = simulate_chase(int(payload["seed"]), settings, base)
    method = MethodConfig.model_validate(payload["method"])
    variant = Variant(payload["label"], method.prediction, opts.get("table", "10"))
    return run_variant(chase, variant, settings).to_dict()
