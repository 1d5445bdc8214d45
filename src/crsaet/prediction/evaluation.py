"""Prediction-accuracy study: the paper's Table 10 and the prediction side of Table 11.

The paper scored its diffusion variants on Stanford Drone Dataset tracks with augmentation
(§4.3). Here the trajectories are simulated by a small, self-contained copy of the
ground-truth target model of SPEC §3 (routine random walk with sigma_walk = 0.1 rad per
step, reflection at the border, evasion by Eq. 4-6 from every UAV within R_t = 900 m,
sliding along the border) chased by a swarm of fixed-wing UAVs that orbit the target at
their own stand-off radius. The UAVs sense it (SPEC §4: p_d = 0.8, p_f = 0.2, R_s = 800 m)
and every UAV keeps its own map from its own and its one-hop neighbours' observations.
For each diffusion variant, every UAV runs the full closed loop of the mission (tracker
-> prediction -> Bayes update) on the same trajectories and the same sensor draws, and at
every step the variant's 1- and 3-step predictions are scored against the truth.

Metrics (pooled over every UAV, evaluated step and seed; docs/prediction.md):

* position estimate of a map: the centroid of ``p - min`` over the track gate (radius
  R_gate around the UAV's track peak); the same gate for the posterior and the predictions;
* 1-step (3-step) RMSE [m]: root mean square distance between the estimate of the map
  predicted 1 (3) steps ahead from the posterior and the true position then;
* direction accuracy [%]: share of predictions whose 1-step displacement of the estimate
  (prediction minus posterior) points within +-45 degrees of the target's true move (a
  prediction that does not move the estimate counts as wrong).

Example:
    >>> res = run_prediction_study(seeds=range(1), settings=StudySettings(steps=12),
    ...                            variants=table10_variants()[:2])
    >>> [r.label for r in res.rows]
    ['isotropic', 'directional pi/4']
"""

from __future__ import annotations

import csv
import io
import math
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.reports import Report, apply_report, report_bump
from crsaet.config import PredictionConfig, PredictorKind, Scenario
from crsaet.geometry.angles import wrap
from crsaet.geometry.grid import Grid
from crsaet.parallel import ignore_interrupts, stop_now
from crsaet.prediction import Tracker, make_predictor
from crsaet.sim.knowledge import Knowledge

_CLAMP = 1e-6
FIGURE_VARIANTS = ("isotropic", "directional pi/4", "directional pi/6", "adaptive pi/6")
"""Variants drawn in Fig. 15."""
FIGURE_SEEDS = 3
"""The first seeds whose maps are kept for Fig. 15."""


# --------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class StudySettings:
    """Parameters of the simulated chase (SPEC §1-§4 values unless stated).

    Attributes:
        steps: steps per trajectory K.
        n_uavs: chasing UAVs.
        burn_in: first evaluated step (the report's bump is still being sensed before).
        direction_tolerance: half-width [rad] of a correct direction prediction.
        start_distance: range [m] of the UAVs' start distance from the target.
        orbit_radius: range [m] of each UAV's stand-off radius around the target.
        orbit_period: steps per revolution of a UAV's aim point around the target.
        target_speed: [m/s].
        record_step: first step whose prior maps are kept for Fig. 15 (first seeds only).
    """

    steps: int = 60
    n_uavs: int = 3
    burn_in: int = 5
    direction_tolerance: float = math.pi / 4
    start_distance: tuple[float, float] = (1500.0, 3000.0)
    orbit_radius: tuple[float, float] = (300.0, 1300.0)
    orbit_period: float = 24.0
    target_speed: float = 8.0
    record_step: int = 25


@dataclass(frozen=True)
class Variant:
    """One row of a table: a label and the prediction configuration it runs."""

    label: str
    config: PredictionConfig
    table: str = "10"
    """``"10"`` (Table 10), ``"11"`` (gamma sweep) or ``"ref"`` (extra reference rows)."""


def table10_variants() -> list[Variant]:
    """Isotropic, directional sigma_theta = pi/4, pi/6, pi/8, and adaptive (Table 10)."""
    return [
        Variant("isotropic", PredictionConfig(kind=PredictorKind.ISOTROPIC)),
        Variant("directional pi/4", PredictionConfig(sigma_theta=math.pi / 4)),
        Variant("directional pi/6", PredictionConfig(sigma_theta=math.pi / 6)),
        Variant("directional pi/8", PredictionConfig(sigma_theta=math.pi / 8)),
        Variant("adaptive pi/6", PredictionConfig(adaptive=True)),
    ]


def reference_variants() -> list[Variant]:
    """Rows beyond the paper: no prediction, GP-Baseline, and the conservative flux form."""
    return [
        Variant("none", PredictionConfig(kind=PredictorKind.NONE), "ref"),
        Variant("gaussian GP-Baseline", PredictionConfig(kind=PredictorKind.GAUSSIAN), "ref"),
        Variant("directional pi/6, flux form", PredictionConfig(diffusion_form="flux"), "ref"),
    ]


def table11_variants(gammas: Sequence[float] = (0.02, 0.05, 0.10, 0.15, 0.20)) -> list[Variant]:
    """Directional sigma_theta = pi/6 at each gamma of Table 11."""
    return [Variant(f"gamma={g:.2f}", PredictionConfig(gamma=g), "11") for g in gammas]


def default_variants() -> list[Variant]:
    """Every row the study prints: Table 10, the references and Table 11."""
    return table10_variants() + reference_variants() + table11_variants()


# --------------------------------------------------------------------------- the chase
@dataclass(frozen=True)
class Chase:
    """One simulated trajectory and everything the UAVs sensed.

    Attributes:
        scenario: area, fleet and target parameters (one target).
        target: ``(K + 1, 2)`` true positions [m], step 0 first.
        evading: ``(K + 1,)`` bool, the move into step k was an evasion.
        uavs: ``(K + 1, n, 3)`` UAV poses (x, y, psi) after each step's move.
        neighbours: ``(K + 1, n, n)`` communication graph after each move.
        observations: per step k >= 1 and UAV, ``(cells, bits)`` of its footprint.
        report: the intelligence report issued at step 0.
    """

    scenario: Scenario
    target: NDArray[np.float64]
    evading: NDArray[np.bool_]
    uavs: NDArray[np.float64]
    neighbours: NDArray[np.bool_]
    observations: list[list[tuple[NDArray[np.int64], NDArray[np.bool_]]]]
    report: Report


def simulate_chase(seed: int, settings: StudySettings | None = None) -> Chase:
    """Simulate one evasive target chased by UAVs (SPEC §3 target model, §4 sensing).

    Per step (SPEC §8 order): the UAVs turn (at most dpsi_max) towards their aim point on
    a circle of their stand-off radius around the target's current position, revolving
    once per ``orbit_period`` steps, and fly d = v_u T_s; the target then evades the UAVs
    within R_t (Eq. 4-6; sliding along the border) or walks (heading + N(0, 0.1^2),
    reflection at the border); every UAV observes its footprint.
    """
    st = settings or StudySettings()
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4)]
    r_walk, r_uav, r_sense, r_report = rngs
    lx = ly = 6000.0
    x0 = r_uav.uniform(1500.0, 4500.0, 2)
    phi = float(r_uav.uniform(-math.pi, math.pi))
    uav_cfg: list[dict[str, Any]] = []
    for _ in range(st.n_uavs):
        bearing = r_uav.uniform(-math.pi, math.pi)
        dist = r_uav.uniform(*st.start_distance)
        p = np.clip(x0 + dist * np.array([math.cos(bearing), math.sin(bearing)]), 100.0, 5900.0)
        psi = math.atan2(x0[1] - p[1], x0[0] - p[0])
        uav_cfg.append({"position": [float(p[0]), float(p[1])], "heading": psi})
    scen = Scenario.model_validate(
        {
            "name": f"chase-{seed}",
            "uavs": uav_cfg,
            "targets": [
                {"position": [float(x0[0]), float(x0[1])], "speed": st.target_speed, "heading": phi}
            ],
        }
    )
    grid = scen.grid
    n, k_steps = st.n_uavs, st.steps
    radius = r_uav.uniform(*st.orbit_radius, n)
    phase = r_uav.uniform(-math.pi, math.pi, n)
    spin = r_uav.choice([-1.0, 1.0], n) * 2.0 * math.pi / st.orbit_period
    d_uav = scen.step_distance
    max_turn = scen.uav.max_turn
    v_t = st.target_speed * scen.step_seconds
    r_t = scen.targets[0].sense_radius
    pd, pf = scen.uav.detection_prob, scen.uav.false_alarm_prob

    target = np.zeros((k_steps + 1, 2))
    evading = np.zeros(k_steps + 1, dtype=bool)
    uavs = np.zeros((k_steps + 1, n, 3))
    nbrs = np.zeros((k_steps + 1, n, n), dtype=bool)
    target[0] = x0
    uavs[0] = [[u["position"][0], u["position"][1], u["heading"]] for u in uav_cfg]
    nbrs[0] = _comm_graph(uavs[0, :, :2], scen.uav.comm_radius)
    observations: list[list[tuple[NDArray[np.int64], NDArray[np.bool_]]]] = [[]]
    for k in range(1, k_steps + 1):
        # UAVs move
        ang = phase + spin * k
        aim = target[k - 1][None, :] + radius[:, None] * np.stack([np.cos(ang), np.sin(ang)], 1)
        pose = uavs[k - 1].copy()
        want = np.arctan2(aim[:, 1] - pose[:, 1], aim[:, 0] - pose[:, 0])
        pose[:, 2] = wrap(pose[:, 2] + np.clip(wrap(want - pose[:, 2]), -max_turn, max_turn))
        pose[:, 0] = np.clip(pose[:, 0] + d_uav * np.cos(pose[:, 2]), 0.0, lx)
        pose[:, 1] = np.clip(pose[:, 1] + d_uav * np.sin(pose[:, 2]), 0.0, ly)
        uavs[k] = pose
        nbrs[k] = _comm_graph(pose[:, :2], scen.uav.comm_radius)
        # the target moves
        r = target[k - 1][None, :] - pose[:, :2]
        d2 = np.sum(r * r, axis=1)
        near = (d2 <= r_t * r_t) & (d2 > 0.0)
        if near.any():
            v = np.sum(r[near] / d2[near, None], axis=0)
            phi = math.atan2(v[1], v[0])
            nxt = np.clip(
                target[k - 1] + v_t * np.array([math.cos(phi), math.sin(phi)]), 0.0, [lx, ly]
            )
            evading[k] = True
        else:
            phi = float(wrap(phi + r_walk.normal(0.0, 0.1)))
            nxt = target[k - 1] + v_t * np.array([math.cos(phi), math.sin(phi)])
            if nxt[0] < 0.0 or nxt[0] > lx:
                nxt[0] = -nxt[0] if nxt[0] < 0.0 else 2 * lx - nxt[0]
                phi = float(wrap(math.pi - phi))
            if nxt[1] < 0.0 or nxt[1] > ly:
                nxt[1] = -nxt[1] if nxt[1] < 0.0 else 2 * ly - nxt[1]
                phi = float(wrap(-phi))
        target[k] = nxt
        # sensing
        cell = int(grid.cell_at(nxt))
        obs = []
        for idx in grid.footprint_indices(pose[:, :2], scen.uav.sensor_radius):
            prob = np.where(idx == cell, pd, pf)
            obs.append((idx, r_sense.random(idx.size) < prob))
        observations.append(obs)
    pos = np.clip(x0 + r_report.normal(0.0, scen.prior.position_sigma, 2), 0.0, [lx, ly])
    hdg = float(
        wrap(float(scen.targets[0].heading) + r_report.normal(0.0, scen.prior.heading_sigma))
    )
    report = Report(0, 0, (float(pos[0]), float(pos[1])), hdg, st.target_speed)
    return Chase(scen, target, evading, uavs, nbrs, observations, report)


def _comm_graph(xy: NDArray[np.float64], radius: float) -> NDArray[np.bool_]:
    d2 = np.sum((xy[:, None, :] - xy[None, :, :]) ** 2, axis=-1)
    a = d2 <= radius * radius
    np.fill_diagonal(a, False)
    return a


def _bayes(
    prior: NDArray[np.float64],
    chase: Chase,
    k: int,
) -> NDArray[np.float64]:
    """SPEC §4 update of every UAV's map with its own and its neighbours' observations."""
    u = chase.scenario.uav
    up = math.log(u.detection_prob / u.false_alarm_prob)
    down = math.log((1.0 - u.detection_prob) / (1.0 - u.false_alarm_prob))
    p = np.clip(prior, _CLAMP, 1.0 - _CLAMP)
    logit = np.log(p) - np.log1p(-p)
    obs = chase.observations[k]
    for i in range(p.shape[0]):
        for s in (i, *np.flatnonzero(chase.neighbours[k, i])):
            idx, bits = obs[s]
            np.add.at(logit[i], idx, np.where(bits, up, down))
    out = 1.0 / (1.0 + np.exp(-logit))
    return np.clip(out, _CLAMP, 1.0 - _CLAMP)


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


# --------------------------------------------------------------------------- scoring
@dataclass
class VariantRun:
    """One variant on one chase: per-sample errors and hits (samples = UAV x step)."""

    error_1: NDArray[np.float64]
    error_3: NDArray[np.float64]
    correct: NDArray[np.bool_]
    snapshot: dict[int, dict[str, Any]] | None = None
    """UAV 1's prior map, track and the truth per step from ``record_step`` on (if kept)."""


def run_variant(
    chase: Chase, variant: Variant, settings: StudySettings, record: bool = False
) -> VariantRun:
    """Run one variant's closed loop on a chase and score its predictions."""
    scen = chase.scenario
    grid = scen.grid
    cfg = variant.config
    n, k_steps = chase.uavs.shape[1], chase.uavs.shape[0] - 1
    tracker = Tracker(grid, cfg, scen)
    tracker.start(chase.report)
    pred = make_predictor(cfg, scen)
    bump = report_bump(chase.report, grid, scen.prior.spread, scen.prior.amplitude)
    p = apply_report(np.full((n, grid.n_cells), scen.prior.background), bump)
    active = np.ones(n, dtype=bool)
    radius = float(scen.targets[0].speed * scen.step_seconds * cfg.gate_steps + 2 * grid.dx)
    e1: list[float] = []
    e3: list[float] = []
    hit: list[bool] = []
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
        p = _bayes(prior, chase, k)
    return VariantRun(np.array(e1), np.array(e3), np.array(hit, dtype=bool), snaps or None)


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class StudyRow:
    """The metrics of one variant, pooled over every UAV, step and seed.

    Attributes:
        label: row label.
        table: ``"10"``, ``"11"`` or ``"ref"``.
        direction_accuracy: [%].
        rmse_1: 1-step position RMSE [m].
        rmse_3: 3-step position RMSE [m].
        samples: number of scored predictions.
        seed_accuracy, seed_rmse_1, seed_rmse_3: the same metrics per seed.
    """

    label: str
    table: str
    direction_accuracy: float
    rmse_1: float
    rmse_3: float
    samples: int
    seed_accuracy: tuple[float, ...]
    seed_rmse_1: tuple[float, ...]
    seed_rmse_3: tuple[float, ...]

    def ci95(self, values: Sequence[float]) -> float:
        """Half-width of a normal 95% interval of the mean over seeds."""
        v = np.asarray(values, dtype=float)
        return float(1.96 * v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else float("nan")


@dataclass
class PredictionStudyResult:
    """The study's rows with the settings that produced them."""

    rows: list[StudyRow]
    seeds: tuple[int, ...]
    settings: StudySettings
    evasion_share: float
    """Share of the scored moves that were evasions [0, 1]."""
    elapsed: float
    """Wall time [s]."""
    snapshots: dict[str, dict[tuple[int, int], dict[str, Any]]] = field(default_factory=dict)
    """Per variant label and (seed, step): records of the first seeds for Fig. 15."""

    def row(self, label: str) -> StudyRow:
        return next(r for r in self.rows if r.label == label)

    def paired_wins(self, label: str, against: str = "isotropic") -> tuple[int, int]:
        """Seeds where ``label`` has the lower 3-step RMSE than ``against`` (wins, seeds)."""
        a, b = self.row(label).seed_rmse_3, self.row(against).seed_rmse_3
        return int(sum(x < y for x, y in zip(a, b, strict=True))), len(a)

    def to_markdown(self) -> str:
        """Both tables as Markdown."""
        out = io.StringIO()
        out.write(
            f"Seeds {self.seeds[0]}-{self.seeds[-1]} ({len(self.seeds)}), "
            f"{self.settings.n_uavs} UAVs, {self.settings.steps} steps; "
            f"{100 * self.evasion_share:.1f}% of scored moves are evasions.\n\n"
        )
        for title, tables in (
            ("Table 10: prediction accuracy of the diffusion variants", ("10", "ref")),
            (
                "Table 11 (prediction side): diffusion rate gamma, directional sigma_theta = pi/6",
                ("11",),
            ),
        ):
            out.write(f"### {title}\n\n")
            out.write(
                "| Variant | Direction accuracy (%) | 1-step RMSE (m) | 3-step RMSE (m) "
                "| 3-step wins vs isotropic | Samples |\n"
            )
            out.write("|---|---:|---:|---:|---:|---:|\n")
            for r in self.rows:
                if r.table not in tables:
                    continue
                w, s = (
                    self.paired_wins(r.label)
                    if any(x.label == "isotropic" for x in self.rows)
                    else (0, 0)
                )
                out.write(
                    f"| {r.label}{' (ref.)' if r.table == 'ref' else ''} "
                    f"| {pm(r.direction_accuracy, r.ci95(r.seed_accuracy))} "
                    f"| {pm(r.rmse_1, r.ci95(r.seed_rmse_1))} "
                    f"| {pm(r.rmse_3, r.ci95(r.seed_rmse_3))} "
                    f"| {w}/{s} | {r.samples} |\n"
                )
            out.write("\n")
        out.write("± is the 95% interval of the mean over seeds.\n")
        return out.getvalue()

    def to_csv(self) -> str:
        """One line per row (pooled metrics and their 95% half-widths over seeds)."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(
            [
                "table",
                "variant",
                "direction_accuracy_pct",
                "direction_accuracy_ci95",
                "rmse_1_m",
                "rmse_1_ci95",
                "rmse_3_m",
                "rmse_3_ci95",
                "samples",
                "seeds",
            ]
        )
        for r in self.rows:
            w.writerow(
                [
                    r.table,
                    r.label,
                    f"{r.direction_accuracy:.3f}",
                    na(r.ci95(r.seed_accuracy), 3),
                    f"{r.rmse_1:.3f}",
                    na(r.ci95(r.seed_rmse_1), 3),
                    f"{r.rmse_3:.3f}",
                    na(r.ci95(r.seed_rmse_3), 3),
                    r.samples,
                    len(self.seeds),
                ]
            )
        return buf.getvalue()

    def write(self, out_dir: Path) -> list[Path]:
        """Write ``prediction_study.md`` and ``prediction_study.csv`` into ``out_dir``."""
        out_dir.mkdir(parents=True, exist_ok=True)
        md = out_dir / "prediction_study.md"
        md.write_text(self.to_markdown(), encoding="utf-8")
        cs = out_dir / "prediction_study.csv"
        cs.write_text(self.to_csv(), encoding="utf-8")
        return [md, cs]


def na(value: float, digits: int = 1) -> str:
    """``value`` with ``digits`` decimals, or ``n/a`` where it is undefined (not finite).

    Example:
        >>> na(float("nan")), na(2.345, 2)
        ('n/a', '2.35')
    """
    return f"{value:.{digits}f}" if math.isfinite(value) else "n/a"


def pm(value: float, half_width: float, digits: int = 1) -> str:
    """``value ± half_width``; the interval reads n/a when it is undefined (one seed)."""
    if not math.isfinite(half_width):
        return f"{na(value, digits)} (± n/a)"
    return f"{na(value, digits)} ± {half_width:.{digits}f}"


def _run_seed(
    seed: int, variants: Sequence[Variant], settings: StudySettings, record: bool
) -> tuple[list[VariantRun], float]:
    chase = simulate_chase(seed, settings)
    done: dict[str, VariantRun] = {}
    runs = []
    for v in variants:  # identical configurations (Table 10's pi/6 = Table 11's 0.10) run once
        key = v.config.model_dump_json()
        if key not in done:
            done[key] = run_variant(chase, v, settings, record and v.label in FIGURE_VARIANTS)
        runs.append(done[key])
    k = np.arange(settings.burn_in, settings.steps - 1)
    return runs, float(chase.evading[k].mean()) if k.size else 0.0


def run_prediction_study(
    seeds: Iterable[int] = range(30),
    out_dir: Path | None = None,
    figures_dir: Path | None = None,
    *,
    settings: StudySettings | None = None,
    variants: Sequence[Variant] | None = None,
    workers: int = 1,
) -> PredictionStudyResult:
    """Run the Table 10 / Table 11 prediction study.

    Args:
        seeds: one simulated chase per seed (the same chases for every variant).
        out_dir: if given, the tables are written there as Markdown and CSV.
        figures_dir: if given, Fig. 5 and Fig. 15 are drawn there (PNG).
        settings: chase parameters.
        variants: rows to run (default: :func:`default_variants`).
        workers: processes (seeds are independent; results do not depend on it).

    Returns:
        The result with one :class:`StudyRow` per variant.
    """
    st = settings or StudySettings()
    vs = list(variants) if variants is not None else default_variants()
    seed_list = tuple(int(s) for s in seeds)
    if not seed_list:
        raise ValueError("the study needs at least one seed")
    t0 = time.perf_counter()
    record = [figures_dir is not None and i < FIGURE_SEEDS for i in range(len(seed_list))]
    if workers > 1:
        ex = ProcessPoolExecutor(max_workers=workers, initializer=ignore_interrupts)
        try:
            per_seed = list(
                ex.map(_run_seed, seed_list, [vs] * len(seed_list), [st] * len(seed_list), record)
            )
        except BaseException:
            stop_now(ex)  # interrupted: do not wait for the remaining chases
            raise
        ex.shutdown()
    else:
        per_seed = [_run_seed(s, vs, st, r) for s, r in zip(seed_list, record, strict=True)]
    rows = []
    for j, v in enumerate(vs):
        runs = [ps[0][j] for ps in per_seed]
        e1 = np.concatenate([r.error_1 for r in runs])
        e3 = np.concatenate([r.error_3 for r in runs])
        hits = np.concatenate([r.correct for r in runs])
        rows.append(
            StudyRow(
                label=v.label,
                table=v.table,
                direction_accuracy=100.0 * float(hits.mean()) if hits.size else float("nan"),
                rmse_1=_rmse(e1),
                rmse_3=_rmse(e3),
                samples=int(e1.size),
                seed_accuracy=tuple(100.0 * float(r.correct.mean()) for r in runs),
                seed_rmse_1=tuple(_rmse(r.error_1) for r in runs),
                seed_rmse_3=tuple(_rmse(r.error_3) for r in runs),
            )
        )
    snaps: dict[str, dict[tuple[int, int], dict[str, Any]]] = {}
    for seed, ps in zip(seed_list, per_seed, strict=True):
        for j, v in enumerate(vs):
            rec = ps[0][j].snapshot
            if rec is not None:
                for k, snap in rec.items():
                    snaps.setdefault(v.label, {})[(seed, k)] = snap
    result = PredictionStudyResult(
        rows=rows,
        seeds=seed_list,
        settings=st,
        evasion_share=float(np.mean([ps[1] for ps in per_seed])),
        elapsed=time.perf_counter() - t0,
        snapshots=snaps,
    )
    if out_dir is not None:
        result.write(Path(out_dir))
    if figures_dir is not None:
        from crsaet.prediction.figures import write_figures

        write_figures(result, Path(figures_dir))
    return result


def _rmse(e: NDArray[np.float64]) -> float:
    return float(np.sqrt(np.mean(e * e))) if e.size else float("nan")


__all__ = [
    "Chase",
    "PredictionStudyResult",
    "StudyRow",
    "StudySettings",
    "Variant",
    "default_variants",
    "gate_centroid",
    "reference_variants",
    "run_prediction_study",
    "run_variant",
    "simulate_chase",
    "table10_variants",
    "table11_variants",
]
