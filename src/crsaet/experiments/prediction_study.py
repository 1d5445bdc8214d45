"""The prediction-accuracy study on the mission's simulator: paper Tables 9, 10 and 11.

One run is one chase (a seed) scored for one prediction variant. A chase is simulated with
the mission's own parts: :class:`~crsaet.world.world.World` (the SPEC §3 target model, or
replayed recorded tracks), the Dubins step model of the fleet, :func:`~crsaet.world.sensor.observe`,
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

Example:
    >>> res = run_prediction_study(seeds=range(1), settings=StudySettings(steps=12),
    ...                            variants=table10_variants()[:2])
    >>> [r.label for r in res.rows]
    ['isotropic', 'directional pi/4']
"""

from __future__ import annotations

import hashlib
import json
import math
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.comms import Exchange, neighbour_graph
from crsaet.belief.knowledge import Knowledge
from crsaet.belief.maps import BeliefMaps
from crsaet.belief.reports import Report, apply_reports, make_report, report_bump
from crsaet.config import MethodConfig, PredictionConfig, PredictorKind, ReplayConfig, Scenario
from crsaet.errors import CrsAetError
from crsaet.geometry.angles import wrap
from crsaet.geometry.grid import Grid
from crsaet.prediction import Tracker, make_predictor
from crsaet.sim.engine import rng_streams
from crsaet.world.sensor import Observation, observe
from crsaet.world.world import World

FIGURE_VARIANTS = ("isotropic", "directional pi/4", "directional pi/6", "adaptive pi/6")
"""Variants drawn in Fig. 15."""
FIGURE_SEEDS = 3
"""The first seeds whose maps are kept for Fig. 15."""


# --------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class StudySettings:
    """Parameters of the chase; the fleet, sensing and area are the base scenario's.

    Attributes:
        steps: steps per chase K.
        n_uavs: chasing UAVs.
        burn_in: first scored step (the report's bump is still being sensed before).
        direction_tolerance: half-width [rad] of a correct direction prediction.
        start_distance: range [m] of the UAVs' start distance from the target.
        orbit_radius: range [m] of each UAV's stand-off radius around the target.
        orbit_period: steps per revolution of a UAV's aim point around the target.
        target_speed: [m/s].
        evade: the target flees UAVs within R_t (Eq. 4-6).
        replay: replayed target motion (None: the SPEC §3 random walk); chase seed s
            replays the s-th segment of the replay's shuffle (``index = s``).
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
    evade: bool = True
    replay: ReplayConfig | None = None
    record_step: int = 25

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["replay"] = None if self.replay is None else self.replay.model_dump(mode="json")
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> StudySettings:
        d = dict(d)
        d["start_distance"] = tuple(d["start_distance"])
        d["orbit_radius"] = tuple(d["orbit_radius"])
        d["replay"] = None if d.get("replay") is None else ReplayConfig.model_validate(d["replay"])
        return cls(**d)

    def identity(self) -> str:
        """A short hash of every setting except the figure's (identifies runs in a store)."""
        d = self.to_dict()
        d.pop("record_step")
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:12]


def sdd_settings(source: str, seed: int = 0, **kw: Any) -> StudySettings:
    """The SDD chases of Tables 9-10: recorded motion, no evasion, 40 steps of 0.25 s.

    One step replays 0.25 recorded seconds (``time_scale`` 0.05 of T_s = 5 s), so a chase is
    10 s of an SDD track, its shape kept and its speed scaled to 8 m/s.
    """
    replay = ReplayConfig(source=source, time_scale=0.05, seed=seed)
    base: dict[str, Any] = {"steps": 40, "evade": False, "replay": replay, "record_step": 15}
    base.update(kw)
    return StudySettings(**base)


@dataclass(frozen=True)
class Variant:
    """One row of a table: a label and the prediction configuration it runs."""

    label: str
    config: PredictionConfig
    table: str = "10"
    """``"9"``, ``"10"``, ``"11"`` (gamma sweep) or ``"ref"`` (extra reference rows)."""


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


def table9_variants() -> list[Variant]:
    """Grid-only (no propagation between cells), the 4- and 8-connected graph, and the graph
    with node features (the learned predictor) (Table 9).

    The connectivity rows run DG-Prediction (directional, sigma_theta = pi/6), the paper's
    graph model.
    """
    return [
        Variant("grid-only", PredictionConfig(kind=PredictorKind.NONE), "9"),
        Variant("graph 4-connectivity", PredictionConfig(connectivity=4), "9"),
        Variant("graph 8-connectivity", PredictionConfig(connectivity=8), "9"),
        Variant(
            "graph + node features (learned)", PredictionConfig(kind=PredictorKind.LEARNED), "9"
        ),
    ]


def learned_variants() -> list[Variant]:
    """The learned predictor as a Table 10 row."""
    return [Variant("learned", PredictionConfig(kind=PredictorKind.LEARNED))]


def default_variants() -> list[Variant]:
    """Every row the study prints: Table 9, Table 10, the references and Table 11."""
    return (
        table9_variants()
        + table10_variants()
        + learned_variants()
        + reference_variants()
        + table11_variants()
    )


# --------------------------------------------------------------------------- the chase
@dataclass(frozen=True)
class Chase:
    """One simulated chase and everything the UAVs received.

    Attributes:
        scenario: area, fleet and target of the chase (one target).
        target: ``(K + 1, 2)`` true positions [m], step 0 first.
        evading: ``(K + 1,)`` bool, the move into step k was an evasion.
        uavs: ``(K + 1, n, 3)`` UAV poses after each step's move.
        neighbours: ``(K + 1, n, n)`` communication graph after each move.
        received: per step k >= 1 and UAV, the observations it applies (its own and its
            neighbours', by the scenario's communication model).
        report: the intelligence report issued at step 0.
    """

    scenario: Scenario
    target: NDArray[np.float64]
    evading: NDArray[np.bool_]
    uavs: NDArray[np.float64]
    neighbours: NDArray[np.bool_]
    received: list[list[list[Observation]]]
    report: Report


def chase_scenario(seed: int, settings: StudySettings, base: Scenario | None = None) -> Scenario:
    """The scenario of chase ``seed``: ``base``'s area, fleet and sensing, drawn start poses.

    The target starts uniformly in the middle half of the area with a uniform heading; each
    UAV starts ``start_distance`` away on a uniform bearing (inside the area), heading at it.
    """
    st = settings
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    data = (base or _default_base()).model_dump(mode="json")
    lx, ly = data["area"]["size"]
    x0 = rng.uniform([0.25 * lx, 0.25 * ly], [0.75 * lx, 0.75 * ly])
    phi = float(rng.uniform(-math.pi, math.pi))
    uavs = []
    margin = min(lx, ly) / 60.0
    for _ in range(st.n_uavs):
        bearing = rng.uniform(-math.pi, math.pi)
        dist = rng.uniform(*st.start_distance)
        p = np.clip(
            x0 + dist * np.array([math.cos(bearing), math.sin(bearing)]),
            margin,
            [lx - margin, ly - margin],
        )
        uavs.append(
            {
                "position": [float(p[0]), float(p[1])],
                "heading": math.atan2(x0[1] - p[1], x0[0] - p[0]),
            }
        )
    data.update(
        name=f"chase-{seed}",
        max_steps=st.steps,
        uavs=uavs,
        targets=[
            {"position": [float(x0[0]), float(x0[1])], "speed": st.target_speed, "heading": phi}
        ],
        no_fly_zones=[],
        method=None,
    )
    tm = dict(data["target_model"])
    tm["evade"] = st.evade
    tm["replay"] = (
        None if st.replay is None else replace_index(st.replay, seed).model_dump(mode="json")
    )
    data["target_model"] = tm
    return Scenario.model_validate(data)


def replace_index(replay: ReplayConfig, index: int) -> ReplayConfig:
    return replay.model_copy(update={"index": int(index)})


def _default_base() -> Scenario:
    return Scenario.model_validate(
        {"uavs": [{"position": [100.0, 100.0]}], "targets": [{"position": [3000.0, 3000.0]}]}
    )


def simulate_chase(
    seed: int, settings: StudySettings | None = None, base: Scenario | None = None
) -> Chase:
    """Simulate chase ``seed`` on the mission's world, step model, sensor and comms.

    Per step (SPEC §8 order): the UAVs fly one step-model step towards their aim points, the
    target moves (:meth:`World.move_targets`: walk, replay or evasion from the UAVs' new
    positions), every UAV observes its footprint and the observations are exchanged.
    Streams: the mission's (:func:`~crsaet.sim.engine.rng_streams`) of the seed; the UAVs'
    orbits from a stream of their own.
    """
    st = settings or StudySettings()
    sc = chase_scenario(seed, st, base)
    rng = rng_streams(seed)
    r_orbit = np.random.default_rng(np.random.SeedSequence([seed, 11]))
    world = World(sc)
    world.targets.active[:] = True
    grid = sc.grid
    fleet = sc.uav
    n, k_steps = st.n_uavs, st.steps
    radius = r_orbit.uniform(*st.orbit_radius, n)
    phase = r_orbit.uniform(-math.pi, math.pi, n)
    spin = r_orbit.choice([-1.0, 1.0], n) * 2.0 * math.pi / st.orbit_period
    max_cmd = world.step_model.max_turn
    exchange = Exchange(n, sc.comms)
    ids = np.arange(n)
    target = np.zeros((k_steps + 1, 2))
    evading = np.zeros(k_steps + 1, dtype=bool)
    uavs = np.zeros((k_steps + 1, n, 3))
    nbrs = np.zeros((k_steps + 1, n, n), dtype=bool)
    target[0] = world.targets.position[0]
    uavs[0] = world.uav_poses
    nbrs[0] = neighbour_graph(world.uav_poses[:, :2], world.uav_active, fleet.comm_radius)
    report = make_report(
        0,
        0,
        world.targets.position[0],
        float(world.targets.heading[0]),
        float(world.targets.speed[0]),
        sc.prior.position_sigma,
        sc.prior.heading_sigma,
        grid,
        rng["intel"],
    )
    received: list[list[list[Observation]]] = [[]]
    r_t = float(sc.targets[0].sense_radius)
    for k in range(1, k_steps + 1):
        pose = world.uav_poses
        ang = phase + spin * k
        aim = target[k - 1][None, :] + radius[:, None] * np.stack([np.cos(ang), np.sin(ang)], 1)
        want = np.arctan2(aim[:, 1] - pose[:, 1], aim[:, 0] - pose[:, 0])
        world.move_uavs(np.clip(wrap(want - pose[:, 2]), -max_cmd, max_cmd))
        d = np.hypot(*(world.uav_poses[:, :2] - target[k - 1]).T)
        near = d <= r_t
        if sc.target_model.annulus:
            near &= d > fleet.sensor_radius
        evading[k] = bool(st.evade and near.any())
        world.move_targets(rng["targets"])
        target[k] = world.targets.position[0]
        uavs[k] = world.uav_poses
        obs = observe(
            grid,
            world.uav_poses[:, :2],
            ids,
            world.target_cells(),
            fleet.sensor_radius,
            fleet.detection_prob,
            fleet.false_alarm_prob,
            k,
            rng["sensing"],
        )
        nbrs[k] = neighbour_graph(world.uav_poses[:, :2], world.uav_active, fleet.comm_radius)
        received.append(exchange.deliver(obs, nbrs[k], world.uav_active, k, rng["comms"]))
    return Chase(sc, target, evading, uavs, nbrs, received, report)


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
    apply_reports(
        maps.prob, [report_bump(chase.report, grid, scen.prior.spread, scen.prior.amplitude)]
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


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class StudyRow:
    """The metrics of one variant, pooled over every UAV, scored step and seed.

    Attributes:
        label, table: row label and its table.
        direction_accuracy: [%].
        rmse_1, rmse_3: 1- and 3-step position RMSE [m].
        localisation: mean localisation error [m] of the tracks.
        convergence: mean probability convergence step (censored at K).
        converged: seeds that converged.
        mass: coverage efficiency [%]: mean share of the prior's belief on the target.
        samples: number of scored predictions.
        seed_*: the same metrics per seed.
    """

    label: str
    table: str
    direction_accuracy: float
    rmse_1: float
    rmse_3: float
    localisation: float
    convergence: float
    converged: int
    mass: float
    samples: int
    seed_accuracy: tuple[float, ...]
    seed_rmse_1: tuple[float, ...]
    seed_rmse_3: tuple[float, ...]
    seed_localisation: tuple[float, ...]
    seed_convergence: tuple[float, ...]
    seed_mass: tuple[float, ...]

    def ci95(self, values: Sequence[float]) -> float:
        """Half-width of a normal 95% interval of the mean over seeds."""
        v = np.asarray(values, dtype=float)
        return float(1.96 * v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else float("nan")


def make_row(variant: Variant, runs: Sequence[VariantRun], steps: int) -> StudyRow:
    e1 = np.concatenate([r.error_1 for r in runs])
    e3 = np.concatenate([r.error_3 for r in runs])
    hits = np.concatenate([r.correct for r in runs])
    conv = [float(r.converged) if r.converged is not None else float(steps) for r in runs]
    return StudyRow(
        label=variant.label,
        table=variant.table,
        direction_accuracy=100.0 * float(hits.mean()) if hits.size else float("nan"),
        rmse_1=_rmse(e1),
        rmse_3=_rmse(e3),
        localisation=float(np.concatenate([r.localisation for r in runs]).mean()),
        convergence=float(np.mean(conv)),
        converged=sum(r.converged is not None for r in runs),
        mass=100.0 * float(np.concatenate([r.mass for r in runs]).mean()),
        samples=int(e1.size),
        seed_accuracy=tuple(100.0 * float(r.correct.mean()) for r in runs),
        seed_rmse_1=tuple(_rmse(r.error_1) for r in runs),
        seed_rmse_3=tuple(_rmse(r.error_3) for r in runs),
        seed_localisation=tuple(float(r.localisation.mean()) for r in runs),
        seed_convergence=tuple(conv),
        seed_mass=tuple(100.0 * float(r.mass.mean()) for r in runs),
    )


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
    name: str = "prediction_study"

    def row(self, label: str) -> StudyRow:
        return next(r for r in self.rows if r.label == label)

    def paired_wins(self, label: str, against: str = "isotropic") -> tuple[int, int]:
        """Seeds where ``label`` has the lower 3-step RMSE than ``against`` (wins, seeds)."""
        a, b = self.row(label).seed_rmse_3, self.row(against).seed_rmse_3
        return int(sum(x < y for x, y in zip(a, b, strict=True))), len(a)

    @property
    def targets(self) -> str:
        rp = self.settings.replay
        if rp is None:
            return "simulated evasive targets" if self.settings.evade else "simulated targets"
        ev = ", evading" if self.settings.evade else ""
        return f"replayed tracks ({rp.format.value}, {len(self.seeds)} segments{ev})"

    def to_markdown(self) -> str:
        """The tables as Markdown."""
        lines = [
            f"Seeds {self.seeds[0]}-{self.seeds[-1]} ({len(self.seeds)}), {self.targets}, "
            f"{self.settings.n_uavs} UAVs, {self.settings.steps} steps; "
            f"{100 * self.evasion_share:.1f}% of scored moves are evasions.",
            "",
        ]
        if any(r.table == "9" for r in self.rows):
            lines += [
                "### Table 9: environment representation",
                "",
                "| Representation | Mean localisation error (m) | Probability convergence steps "
                "| Converged | Coverage efficiency (%) |",
                "|---|---:|---:|---:|---:|",
            ]
            for r in self.rows:
                if r.table == "9":
                    lines.append(
                        f"| {r.label} | {pm(r.localisation, r.ci95(r.seed_localisation))} "
                        f"| {pm(r.convergence, r.ci95(r.seed_convergence))} "
                        f"| {r.converged}/{len(self.seeds)} | {pm(r.mass, r.ci95(r.seed_mass))} |"
                    )
            lines.append("")
        for title, tables in (
            ("Table 10: prediction accuracy of the diffusion variants", ("10", "ref")),
            (
                "Table 11 (prediction side): diffusion rate gamma, directional sigma_theta = pi/6",
                ("11",),
            ),
        ):
            if not any(r.table in tables for r in self.rows):
                continue
            lines += [
                f"### {title}",
                "",
                "| Variant | Direction accuracy (%) | 1-step RMSE (m) | 3-step RMSE (m) "
                "| 3-step wins vs isotropic | Samples |",
                "|---|---:|---:|---:|---:|---:|",
            ]
            has_iso = any(x.label == "isotropic" for x in self.rows)
            for r in self.rows:
                if r.table not in tables:
                    continue
                w, s = self.paired_wins(r.label) if has_iso else (0, 0)
                lines.append(
                    f"| {r.label}{' (ref.)' if r.table == 'ref' else ''} "
                    f"| {pm(r.direction_accuracy, r.ci95(r.seed_accuracy))} "
                    f"| {pm(r.rmse_1, r.ci95(r.seed_rmse_1))} "
                    f"| {pm(r.rmse_3, r.ci95(r.seed_rmse_3))} "
                    f"| {w}/{s} | {r.samples} |"
                )
            lines.append("")
        lines.append("± is the 95% interval of the mean over seeds.")
        return "\n".join(lines) + "\n"

    def to_csv(self) -> str:
        """One line per row (pooled metrics and their 95% half-widths over seeds)."""
        import csv
        import io

        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(
            [
                "table", "variant", "direction_accuracy_pct", "direction_accuracy_ci95",
                "rmse_1_m", "rmse_1_ci95", "rmse_3_m", "rmse_3_ci95", "localisation_m",
                "localisation_ci95", "convergence_steps", "converged", "coverage_efficiency_pct",
                "samples", "seeds",
            ]
        )  # fmt: skip
        for r in self.rows:
            w.writerow(
                [
                    r.table, r.label, f"{r.direction_accuracy:.3f}", na(r.ci95(r.seed_accuracy), 3),
                    f"{r.rmse_1:.3f}", na(r.ci95(r.seed_rmse_1), 3), f"{r.rmse_3:.3f}",
                    na(r.ci95(r.seed_rmse_3), 3), f"{r.localisation:.3f}",
                    na(r.ci95(r.seed_localisation), 3), f"{r.convergence:.3f}", r.converged,
                    f"{r.mass:.3f}", r.samples, len(self.seeds),
                ]
            )  # fmt: skip
        return buf.getvalue()

    def write(self, out_dir: Path) -> list[Path]:
        """Write ``<name>.md`` and ``<name>.csv`` into ``out_dir``."""
        out_dir.mkdir(parents=True, exist_ok=True)
        md = out_dir / f"{self.name}.md"
        md.write_text(self.to_markdown(), encoding="utf-8")
        cs = out_dir / f"{self.name}.csv"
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


def _rmse(e: NDArray[np.float64]) -> float:
    return float(np.sqrt(np.mean(e * e))) if e.size else float("nan")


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
