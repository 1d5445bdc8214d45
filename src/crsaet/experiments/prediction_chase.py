"""The chases of the prediction study: its settings, its rows (variants) and the simulation.

A chase is one seed's target and UAVs simulated with the mission's own parts (World, the
Dubins step model, the sensor and the comms), the UAVs circling the target instead of
planning (:mod:`crsaet.experiments.prediction_study` has the whole account).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.comms import Exchange, neighbour_graph
from crsaet.belief.reports import Report, make_report
from crsaet.config import PredictionConfig, PredictorKind, ReplayConfig, Scenario
from crsaet.geometry.angles import wrap
from crsaet.sim.streams import rng_streams
from crsaet.world.sensor import Observation, sense, split
from crsaet.world.world import World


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
    Streams: the mission's (:func:`~crsaet.sim.streams.rng_streams`) of the seed; the UAVs'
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
        sensed = sense(
            grid,
            world.uav_poses[:, :2],
            ids,
            world.target_cells(),
            fleet.sensor_radius,
            fleet.detection_prob,
            fleet.false_alarm_prob,
            rng["sensing"],
        )
        obs = split(sensed, k)
        nbrs[k] = neighbour_graph(world.uav_poses[:, :2], world.uav_active, fleet.comm_radius)
        received.append(exchange.deliver(obs, nbrs[k], world.uav_active, k, rng["comms"]))
    return Chase(sc, target, evading, uavs, nbrs, received, report)
