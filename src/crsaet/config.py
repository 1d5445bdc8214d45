"""Scenario and method models (SPEC §10), validated and frozen, with TOML input/output.

A scenario is one TOML file. Every key has the default of the paper's Table 1 and may be
omitted, except ``uavs`` and ``targets``. Unknown keys are errors. Units are SI and stated
beside every field.

Example:
    >>> s = Scenario.model_validate({"uavs": [{"position": [100, 100]}],
    ...                              "targets": [{"position": [3000, 1500]}]})
    >>> s.grid.n_cells
    10000
    >>> round(s.step_distance, 1)
    125.0
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tomllib
import types
import typing
from enum import Enum, StrEnum
from pathlib import Path
from typing import Annotated, Any, Literal, Self

import tomli_w
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from crsaet.errors import MethodError, ScenarioError
from crsaet.geometry.grid import Grid

PositiveFloat = Annotated[float, Field(gt=0.0)]
NonNegFloat = Annotated[float, Field(ge=0.0)]
Probability = Annotated[float, Field(gt=0.0, lt=1.0)]
Point = tuple[float, float]


class Problems(ValueError):
    """Several located problems of one model, raised from a model validator.

    Each problem is ``(key path, message)``; the path is relative to the model that raised
    (``("uavs", 0, "position")``), so :func:`format_validation_error` can name it in full.
    """

    def __init__(self, problems: list[tuple[tuple[str | int, ...], str]]) -> None:
        self.problems = problems
        super().__init__("; ".join(f"{_path(loc)}: {msg}" for loc, msg in problems))


def _path(loc: tuple[Any, ...]) -> str:
    return ".".join(str(p) for p in loc)


def _scalar_kinds(annotation: Any) -> set[type]:
    """The scalar types a field annotation admits (through Annotated, unions, containers)."""
    if annotation is Any:
        return {object}
    origin = typing.get_origin(annotation)
    if origin is Annotated:
        return _scalar_kinds(typing.get_args(annotation)[0])
    if origin is typing.Union or origin is types.UnionType:
        return set().union(*(_scalar_kinds(a) for a in typing.get_args(annotation)))
    if origin in (tuple, list, set, frozenset):
        args = [a for a in typing.get_args(annotation) if a is not Ellipsis]
        return set().union(*(_scalar_kinds(a) for a in args)) if args else {object}
    if origin is dict or annotation is dict:
        return {object}
    if isinstance(annotation, type):
        return {annotation}
    return {object}


def _strict_leaf(value: Any, kinds: set[type]) -> str | None:
    """Why ``value`` cannot stand where ``kinds`` are expected (None: let pydantic judge)."""
    if object in kinds or any(isinstance(k, type) and issubclass(k, BaseModel) for k in kinds):
        return None
    numeric = bool(kinds & {int, float})
    if isinstance(value, bool):
        if bool not in kinds and numeric:
            return "a boolean where a number belongs"
        return None
    if isinstance(value, str):
        if numeric and not any(issubclass(k, str) for k in kinds):
            return "a string where a number belongs; write the number without quotes"
        return None
    if bool in kinds and not numeric and isinstance(value, int | float):
        return "a number where true or false belongs"
    return None


class Frozen(BaseModel):
    """Base of every configuration model: immutable, unknown keys rejected, strict numbers.

    Every float of every model must be finite (``allow_inf_nan=False``); a boolean or a
    string is never read as a number, and a number never as a boolean (TOML integers are
    still accepted for float fields).
    """

    model_config = ConfigDict(
        frozen=True, extra="forbid", validate_default=True, allow_inf_nan=False
    )

    @field_validator("*", mode="before")
    @classmethod
    def _strict_scalars(cls, value: Any, info: ValidationInfo) -> Any:
        field = cls.model_fields.get(info.field_name or "")
        if field is None:
            return value
        kinds = _scalar_kinds(field.annotation)
        leaves = value if isinstance(value, list | tuple) else [value]
        for leaf in leaves:
            why = _strict_leaf(leaf, kinds)
            if why is not None:
                raise ValueError(why)
        return value


# --------------------------------------------------------------------------- scenario
class AreaConfig(Frozen):
    """The rectangular search area and its grid (SPEC §1)."""

    size: tuple[PositiveFloat, PositiveFloat] = (6000.0, 6000.0)
    """(L_x, L_y) [m]."""
    cells: tuple[Annotated[int, Field(ge=1)], Annotated[int, Field(ge=1)]] = (100, 100)
    """(N_x, N_y) [cells]."""


class FleetConfig(Frozen):
    """Fleet-wide UAV parameters (SPEC §2, §4)."""

    speed: PositiveFloat = 25.0
    """v_u [m/s]."""
    max_turn: Annotated[float, Field(gt=0.0, le=math.pi)] = math.pi / 4
    """dpsi_max [rad] per step."""
    min_turn_radius: PositiveFloat = 80.0
    """R_min [m]."""
    sensor_radius: PositiveFloat = 800.0
    """R_s [m]."""
    detection_prob: Probability = 0.8
    """p_d."""
    false_alarm_prob: Probability = 0.2
    """p_f."""
    comm_radius: PositiveFloat = 2000.0
    """R_comm [m]."""
    safe_distance: PositiveFloat = 100.0
    """D_safe [m]."""
    uncertainty_decay: Probability = 0.02
    """eta of Eq. 9."""
    confirm_threshold: Probability = 0.9
    """delta_p: a cell with p >= delta_p is a confirmed target."""

    @model_validator(mode="after")
    def _check(self) -> Self:
        if self.detection_prob <= self.false_alarm_prob:
            raise Problems(
                [
                    (
                        ("detection_prob",),
                        f"{self.detection_prob} must exceed false_alarm_prob "
                        f"({self.false_alarm_prob}), or a detection would carry no information",
                    )
                ]
            )
        return self


class UavConfig(Frozen):
    """One UAV's start (SPEC §2)."""

    position: Point
    """Start position [m]."""
    heading: float = math.pi / 2
    """Start heading [rad], counter-clockwise from +x."""
    fails_at: Annotated[int, Field(ge=0)] | None = None
    """Step at which this UAV is lost, or None."""


class TargetConfig(Frozen):
    """One target's ground truth (SPEC §3)."""

    position: Point
    """Position at its appearance step [m]."""
    speed: NonNegFloat = 8.0
    """Speed [m/s]."""
    heading: float = 0.0
    """Heading [rad]."""
    appears_at: Annotated[int, Field(ge=0)] = 0
    """Step at which the target appears (and its report is issued)."""
    sense_radius: PositiveFloat = 900.0
    """R_t [m]: UAVs within it make the target evade."""


class NoFlyZoneConfig(Frozen):
    """A circular no-fly zone (SPEC §7, C3)."""

    center: Point
    """O_f [m]."""
    radius: PositiveFloat
    """R_w [m]: never to be entered."""
    margin: NonNegFloat = 150.0
    """R_m [m]: soft margin; the cost acts within R_all = R_w + R_m."""

    @property
    def cost_radius(self) -> float:
        """R_all = R_w + R_m [m]."""
        return self.radius + self.margin


class PriorKind(StrEnum):
    """How the UAVs' maps start (SPEC §4, Prior)."""

    REPORTS = "reports"
    UNIFORM = "uniform"


class PriorConfig(Frozen):
    """Intelligence reports that seed the probability maps (SPEC §4, Prior)."""

    kind: PriorKind = PriorKind.REPORTS
    background: Probability = 0.5
    """Uniform background p(0)."""
    position_sigma: NonNegFloat = 200.0
    """sigma_intel [m] per axis of the report's position error."""
    heading_sigma: NonNegFloat = math.pi / 6
    """Standard deviation [rad] of the report's heading error."""
    spread: PositiveFloat = 600.0
    """delta_0 [m]: width of the report's Gaussian bump."""
    amplitude: Probability = 0.5
    """a: height of the bump (p <- 1 - (1-p)(1 - a exp(...)))."""


class RelayKind(StrEnum):
    """Which observations a UAV receives each step (SPEC §4, Communication)."""

    ONE_HOP = "one-hop"
    MULTI_HOP = "multi-hop"


class CommsConfig(Frozen):
    """Communication options beyond the paper (SPEC §4)."""

    relay: RelayKind = RelayKind.ONE_HOP
    loss_rate: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.0
    """Probability that one neighbour-to-neighbour message is lost."""
    latency: Annotated[int, Field(ge=0)] = 0
    """Steps before a neighbour's observation is applied."""


class TargetModelConfig(Frozen):
    """Ground-truth target behaviour (SPEC §3)."""

    walk_sigma: NonNegFloat = 0.1
    """sigma_walk [rad] per step of the routine heading random walk."""
    evade: bool = True
    """Targets flee UAVs within their sense radius."""
    annulus: bool = False
    """The paper's literal R_s < dist <= R_t evasion annulus (off: dist <= R_t)."""


class GeoConfig(Frozen):
    """Where the local frame lies on the Earth (exports to autopilots and maps).

    The local frame's origin (0, 0), the area's south-west corner when the x axis points
    east, is placed at ``origin``; local metres map to WGS84 through an azimuthal-equidistant
    projection centred there (:mod:`crsaet.export.geo`). Geo-referencing changes no
    simulation result, so it is left out of :meth:`Scenario.config_hash`.
    """

    origin: tuple[
        Annotated[float, Field(ge=-90.0, le=90.0)], Annotated[float, Field(ge=-180.0, le=180.0)]
    ]
    """(latitude, longitude) [deg, WGS84] of the local origin (0, 0)."""
    x_axis_bearing: Annotated[float, Field(ge=0.0, lt=360.0)] = 90.0
    """Bearing of the local +x axis [deg], clockwise from true north (90: x east, y north)."""
    ground_altitude: float = 0.0
    """Ground elevation at the origin [m above mean sea level] (the planned home position)."""
    flight_altitude: PositiveFloat = 120.0
    """Altitude the UAVs fly at [m above home] in exported flight plans and tracks."""

    @model_validator(mode="after")
    def _check(self) -> Self:
        lat, lon = self.origin
        if not all(math.isfinite(v) for v in (lat, lon, self.ground_altitude)):
            raise ValueError("origin and ground_altitude must be finite numbers")
        if abs(lat) > 89.0:
            raise ValueError(
                f"origin latitude {lat} is within 1 degree of a pole, where the local "
                "projection is not usable"
            )
        return self


class Scenario(Frozen):
    """One search mission: area, fleet, targets, zones, priors (SPEC §10)."""

    _grid_cache: tuple[AreaConfig, Grid] | None = PrivateAttr(default=None)

    name: str = "scenario"
    description: str = ""
    max_steps: Annotated[int, Field(ge=1)] = 300
    step_seconds: PositiveFloat = 5.0
    """T_s [s]."""
    area: AreaConfig = AreaConfig()
    uav: FleetConfig = FleetConfig()
    uavs: Annotated[list[UavConfig], Field(min_length=1)]
    targets: Annotated[list[TargetConfig], Field(min_length=1)]
    no_fly_zones: list[NoFlyZoneConfig] = []
    prior: PriorConfig = PriorConfig()
    comms: CommsConfig = CommsConfig()
    target_model: TargetModelConfig = TargetModelConfig()
    method: dict[str, Any] | None = None
    """Optional overrides of the method preset (see :class:`MethodConfig`)."""
    geo: GeoConfig | None = None
    """Optional geo-reference of the local frame (``[geo]``), used by exports only."""

    @model_validator(mode="after")
    def _check_geometry(self) -> Self:
        lx, ly = self.area.size
        problems: list[tuple[tuple[str | int, ...], str]] = []
        dx, dy = lx / self.area.cells[0], ly / self.area.cells[1]
        if max(dx, dy) > self.uav.sensor_radius:
            problems.append(
                (
                    ("area", "cells"),
                    f"cells of {dx:g} x {dy:g} m are wider than the sensor radius "
                    f"uav.sensor_radius = {self.uav.sensor_radius:g} m, so one look would "
                    f"cover whole cells; use at least "
                    f"[{math.ceil(lx / self.uav.sensor_radius)}, "
                    f"{math.ceil(ly / self.uav.sensor_radius)}] cells",
                )
            )
        for i, u in enumerate(self.uavs):
            if not (0.0 <= u.position[0] <= lx and 0.0 <= u.position[1] <= ly):
                problems.append(
                    (
                        ("uavs", i, "position"),
                        f"{list(u.position)} is outside the area [0, {lx}] x [0, {ly}]",
                    )
                )
            if u.fails_at is not None and u.fails_at >= self.max_steps:
                problems.append(
                    (
                        ("uavs", i, "fails_at"),
                        f"step {u.fails_at} is beyond the mission (max_steps = "
                        f"{self.max_steps}, steps 0..{self.max_steps - 1}); remove it or "
                        "lower it",
                    )
                )
        for j, t in enumerate(self.targets):
            if not (0.0 <= t.position[0] <= lx and 0.0 <= t.position[1] <= ly):
                problems.append(
                    (
                        ("targets", j, "position"),
                        f"{list(t.position)} is outside the area [0, {lx}] x [0, {ly}]",
                    )
                )
            if t.appears_at >= self.max_steps:
                problems.append(
                    (
                        ("targets", j, "appears_at"),
                        f"step {t.appears_at} is beyond the mission (max_steps = "
                        f"{self.max_steps}, steps 0..{self.max_steps - 1})",
                    )
                )
        for f, z in enumerate(self.no_fly_zones):
            for i, u in enumerate(self.uavs):
                if math.dist(u.position, z.center) <= z.radius:
                    problems.append(
                        (
                            ("uavs", i, "position"),
                            f"{list(u.position)} is inside no_fly_zones.{f} (radius "
                            f"{z.radius:g} m around {list(z.center)})",
                        )
                    )
        if self.method:
            try:
                MethodConfig.model_validate(_deep_merge(MethodConfig().model_dump(), self.method))
            except ValidationError as exc:
                problems += [
                    (("method", *loc), msg) for loc, msg in located_problems(exc, MethodConfig)
                ]
        if problems:
            raise Problems(problems)
        return self

    # derived values
    @property
    def grid(self) -> Grid:
        """The search grid, built once per area (its cell centres with it).

        The cache is keyed on the ``area`` object itself, so a copy with another area
        (``model_copy(update=...)``) builds its own grid.
        """
        cached = self._grid_cache
        if cached is None or cached[0] is not self.area:
            cached = (self.area, Grid(size=self.area.size, cells=self.area.cells))
            self._grid_cache = cached
        return cached[1]

    @property
    def step_distance(self) -> float:
        """d = v_u T_s [m] flown per step."""
        return self.uav.speed * self.step_seconds

    @property
    def n_uavs(self) -> int:
        return len(self.uavs)

    @property
    def n_targets(self) -> int:
        return len(self.targets)

    def redacted(self) -> Scenario:
        """The scenario as the UAVs may know it: the targets' true states are erased.

        Positions, headings and speeds become NaN and appearance steps -1; what a target
        is like in general (its sense radius R_t) is kept. Stages are built from this copy,
        so reading the truth through the scenario poisons the result with NaN.
        """
        nan = float("nan")
        hidden = [
            t.model_copy(
                update={"position": (nan, nan), "heading": nan, "speed": nan, "appears_at": -1}
            )
            for t in self.targets
        ]
        return self.model_copy(update={"targets": hidden})

    def config_hash(self) -> str:
        """A stable hash of the scenario's content.

        Name, description and the geo-reference are excluded: none of them changes what a
        mission does, so stored results stay current when a scenario is placed on a map.
        """
        data = self.model_dump(mode="json", exclude={"name", "description", "geo"})
        blob = json.dumps(data, sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]


# --------------------------------------------------------------------------- methods
def _builtin_name(enum: type[StrEnum]) -> AfterValidator:
    """Stage names are open (a package may register its own); built-in ones become members."""

    def convert(name: str) -> str:
        try:
            return enum(name)
        except ValueError:
            return name

    return AfterValidator(convert)


class DiffusionForm(StrEnum):
    """How the directional Laplacian is discretised (:mod:`crsaet.prediction.graph`)."""

    ROW_SUM = "row-sum"
    """SPEC Eq. 29: cells gather from upwind."""
    FLUX = "flux"
    """Conservative for every heading field."""


class PredictorKind(StrEnum):
    """The built-in predictors (others may be registered: :mod:`crsaet.registry`)."""

    NONE = "none"
    GAUSSIAN = "gaussian"
    ISOTROPIC = "isotropic"
    DIRECTIONAL = "directional"


class PredictionConfig(Frozen):
    """Prediction stage parameters (SPEC §5)."""

    kind: Annotated[str, _builtin_name(PredictorKind)] = PredictorKind.DIRECTIONAL
    """A registered predictor's name (``crsaet methods`` lists them)."""
    gamma: Annotated[float, Field(ge=0.0)] = 0.1
    """Diffusion coefficient gamma."""
    dt: PositiveFloat = 1.0
    """Diffusion time step."""
    sigma_s: PositiveFloat = 100.0
    """Edge-weight length scale [m]."""
    sigma_theta: PositiveFloat = math.pi / 6
    """Directional kernel width [rad]."""
    lambda_d: NonNegFloat = 0.5
    """Stretching gain."""
    w_o: PositiveFloat = 2.0
    """Stretching boost inside the escape sector."""
    influence_radius: PositiveFloat | None = None
    """R_inf [m]; None = the prior's spread delta_0."""
    connectivity: Literal[4, 8] = 8
    """Grid-graph connectivity, 4 or 8."""
    adaptive: bool = False
    """Re-estimate the escape direction from the track's own motion each step."""
    diffusion_form: DiffusionForm = DiffusionForm.ROW_SUM
    """Directional Laplacian: "row-sum" (SPEC Eq. 29, cells gather from upwind) or "flux"
    (conservative for every heading field); see docs/prediction.md."""
    substeps: Annotated[int, Field(ge=1)] | None = None
    """Forward-Euler substeps per prediction (each of dt / substeps); None = the fewest
    that keep gamma * dt / substeps * max degree < 1 (1 for the defaults)."""
    gate_steps: Annotated[int, Field(ge=1)] = 3
    """P of the track gate R_gate = v T_s P + 2 dx [steps] (the planner horizon)."""
    adaptive_gain: Annotated[float, Field(gt=0.0, le=1.0)] = 0.5
    """Exponential smoothing gain of a track's velocity, used when ``adaptive``."""
    peak_hold: bool = False
    """Never let prediction lower a cell: p_s = max(p, predicted p) (an option beyond the
    paper: diffusion then carries probability along with the targets without eroding the
    evidence a confirmation needs; docs/prediction.md)."""
    reacquire: bool = True
    """When no cell of the gate holds a fix (one detection's evidence over the background),
    search the disc the target can have reached since the track's last fix for one (False:
    the SPEC §5.1 gate only)."""


class AllocatorKind(StrEnum):
    """The built-in allocators (others may be registered: :mod:`crsaet.registry`)."""

    NONE = "none"
    IMRAA = "imraa"
    DHBA = "dhba"


class TrackSource(StrEnum):
    """Where the tracks that the allocator works on come from."""

    BELIEF = "belief"
    """Each UAV's own tracks, kept from its maps and the intel reports (every method)."""
    TRUTH = "truth"
    """The targets' true states (a truth-fed tracker): only reference methods, such as the
    ``oracle`` preset, may choose it, and they must say ``reference = true``."""


class AllocationConfig(Frozen):
    """Allocation stage parameters (SPEC §6)."""

    kind: Annotated[str, _builtin_name(AllocatorKind)] = AllocatorKind.IMRAA
    """A registered allocator's name (``crsaet methods`` lists them)."""
    tracks: TrackSource = TrackSource.BELIEF
    """The tracks allocated on: the UAVs' own (``belief``) or the truth (``truth``)."""
    alpha: float = 0.4
    beta: float = 0.3
    rho: float = 0.3
    n_max: Annotated[int, Field(ge=1)] = 2
    d_max: PositiveFloat = 6000.0
    """[m]."""
    mu: NonNegFloat = 0.2
    """Neighbour-utility propagation weight (subtracted, SPEC §6 sign Decision)."""
    nu: NonNegFloat = 0.1
    """Target-graph propagation weight."""
    price: float = 0.8
    """Local public price p_ij."""
    max_rounds: Annotated[int, Field(ge=1)] = 100
    bearing_limit: bool = False
    """Algorithm 1 line 7 eligibility limit |dpsi_ij| <= dpsi_max (off by default)."""
    target_graph: bool = False
    """P_target from a target-proximity graph instead of the identity."""
    target_graph_radius: PositiveFloat = 1600.0
    """[m] Two track estimates closer than this are linked in the target-proximity graph
    (default 2 R_s: one sensor footprint's width, so one pass can cover both)."""
    bearing_limit_angle: PositiveFloat | None = None
    """[rad] |dpsi_ij| allowed by the bearing limit; None = the fleet's dpsi_max."""
    clip_distance: bool = True
    """Clip d_ij / d_max to [0, 1] in Eq. 31 (beyond d_max the quadratic term would make
    the farthest target the most attractive)."""
    min_bid: float | None = None
    """Bids b_ij below this are withdrawn; None keeps every bid (the price is uniform, so
    with utilities <= 1 and price 0.8 bids are usually negative and still win)."""
    fill_first: bool = True
    """Raise target capacity level by level (every target gets its first UAV before any
    gets a second, up to n_max); False = capacity n_max from the first round."""
    dhba_load_term: bool = True
    """DHBA: keep Eq. 31's load term as slot values rho (1 - k / n_max) of the k-th copy of
    each target; False drops the term."""

    @model_validator(mode="before")
    @classmethod
    def _removed_kinds(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("kind") == "oracle":
            raise Problems(
                [
                    (
                        ("kind",),
                        "'oracle' is no longer an allocator kind: use the method preset "
                        '\'oracle\', or kind = "imraa" with tracks = "truth" and the '
                        "method's reference = true",
                    )
                ]
            )
        return data


class PlannerKind(StrEnum):
    """The built-in planners (others may be registered: :mod:`crsaet.registry`)."""

    DCRTO = "dcrto"
    GREEDY = "greedy"
    SWEEP = "sweep"


class PlannerConfig(Frozen):
    """Planning stage parameters (SPEC §7)."""

    kind: Annotated[str, _builtin_name(PlannerKind)] = PlannerKind.DCRTO
    """A registered planner's name (``crsaet methods`` lists them)."""
    horizon: Annotated[int, Field(ge=1, le=10)] = 3
    """P = N [steps]."""
    w1: float = 100.0
    """Weight of J_T."""
    w2: float = 80.0
    """Weight of J_F."""
    w3: float = 20.0
    """Weight of C1."""
    w4: float = 100.0
    """Weight of C2."""
    w5: float = 1.0e5
    """Weight of C3."""
    w_assign: float = 50.0
    """w_A, weight of the progress towards the assigned target [per step of d]."""
    w_border: float = 1.0e3
    """Weight of the soft border cost [per m outside]."""
    particles: Annotated[int, Field(ge=2)] = 20
    iterations: Annotated[int, Field(ge=1)] = 50
    inertia: float = 0.72
    cognitive: float = 1.49
    social: float = 1.49
    sweep_overlap: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.1
    """Fraction of a sweep lane's width shared with the next lane."""
    velocity_clamp: Annotated[float, Field(gt=0.0, le=1.0)] = 0.25
    """PSO speed limit per iteration, as a fraction of the box width 2 dpsi_max."""
    repulsion_gain: NonNegFloat = 1.0
    """k_f of Eq. 13 (C2)."""
    repulsion_decay: NonNegFloat = 0.1
    """omega_f of Eq. 13 per D_safe: F = k_f exp(-omega_f D / D_safe) (docs/planning.md)."""
    repulsion_sector: Annotated[float, Field(gt=0.0, le=math.pi)] = 0.75 * math.pi
    """phi_max [rad]: half-angle of the sector ahead in which neighbours repel (C2)."""
    greedy_candidates: Annotated[int, Field(ge=2)] = 15
    """Heading changes the greedy planner compares, evenly spread over +-dpsi_max."""
    safety_candidates: Annotated[int, Field(ge=3)] = 61
    """First commands examined when the optimised one fails the no-fly-zone check."""
    safety_samples: Annotated[int, Field(ge=2)] = 16
    """Path samples per step in the no-fly-zone and separation checks."""
    separation_guard: bool = True
    """Beyond the paper: the separation guarantee (docs/planning.md). Every UAV's committed
    plan (this step, then a loiter circle) stays D_safe from its neighbours' committed
    plans; lower UAV ids have right of way; zones take priority. False leaves the paper's
    soft C2 alone."""


class MethodConfig(Frozen):
    """A complete method: prediction + allocation + planning stages."""

    name: str = "custom"
    description: str = ""
    reference: bool = False
    """True for reference bounds that read ground truth (oracle); marked in every output."""
    prediction: PredictionConfig = PredictionConfig()
    allocation: AllocationConfig = AllocationConfig()
    planner: PlannerConfig = PlannerConfig()

    @model_validator(mode="after")
    def _truth_is_a_reference(self) -> Self:
        if self.allocation.tracks is TrackSource.TRUTH and not self.reference:
            raise Problems(
                [
                    (
                        ("allocation", "tracks"),
                        "'truth' reads the targets' true states: only a reference method "
                        "may do so (set reference = true)",
                    )
                ]
            )
        return self

    def with_overrides(
        self, overrides: dict[str, Any] | None, source: str = "method"
    ) -> MethodConfig:
        """Return a copy with nested overrides applied (and validated).

        ``source`` names where the overrides came from in an error (``--set``).
        """
        if not overrides:
            return self
        data = _deep_merge(self.model_dump(), overrides)
        try:
            return MethodConfig.model_validate(data)
        except ValidationError as exc:
            raise MethodError(format_validation_error(exc, source, MethodConfig)) from None


def _deep_merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = value
    return out


# --------------------------------------------------------------------------- IO
def located_problems(
    exc: ValidationError, root: type[BaseModel] | None = None
) -> list[tuple[tuple[str | int, ...], str]]:
    """Every problem of ``exc`` as ``(key path, message)``, one per mistake.

    A model validator's :class:`Problems` are unfolded under the model's own path; errors of
    the alternatives of one union (``int | None``) are reported once.
    """
    out: list[tuple[tuple[str | int, ...], str]] = []
    seen: set[tuple[str | int, ...]] = set()
    model = root or Scenario
    for err in exc.errors():
        loc = tuple(err["loc"])
        kind = err["type"]
        cause = (err.get("ctx") or {}).get("error")
        if isinstance(cause, Problems):
            for sub, msg in cause.problems:
                out.append(((*loc, *sub), msg))
            continue
        # the union member tag ("int", "none", "function-after[...]") is not a key
        while loc and isinstance(loc[-1], str) and not _is_key(loc, model):
            loc = loc[:-1]
        if loc in seen:
            continue
        seen.add(loc)
        if kind == "extra_forbidden":
            allowed = _allowed_keys(loc[:-1], model)
            hint = (
                f"unknown key; allowed keys here: {', '.join(allowed)}"
                if allowed
                else "unknown key"
            )
            out.append((loc, hint))
        elif kind == "missing":
            out.append((loc, "required key is missing"))
        else:
            msg = err["msg"].removeprefix("Value error, ")
            if kind == "finite_number":
                msg = "must be a finite number (nan and inf are not allowed)"
            inp = err.get("input")
            if loc and not isinstance(inp, dict | list | tuple):
                msg += f" (got {_show(inp)})"
            out.append((loc, msg))
    return out


def _show(value: Any) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, Enum):
        return repr(value.value)
    return repr(value)


_UNION_TAGS = {"int", "float", "bool", "str", "none", "tuple", "list", "dict"}


def _is_key(loc: tuple[Any, ...], root: type[BaseModel]) -> bool:
    """False when the last element of ``loc`` is a union member's tag, not a key."""
    last = str(loc[-1])
    if "[" not in last and last not in _UNION_TAGS:
        return True
    return last in _allowed_keys(loc[:-1], root)


def format_validation_error(
    exc: ValidationError, source: str, root: type[BaseModel] | None = None
) -> str:
    """One line per mistake, each naming the source, the key path and the fix.

    ``root`` is the model the key paths start from (default: :class:`Scenario`).
    """
    lines = []
    for loc, msg in located_problems(exc, root):
        lines.append(f"{source}: {_path(loc) or '(whole file)'}: {msg}")
    return "\n".join(lines)


def _allowed_keys(loc: tuple[Any, ...], root: type[BaseModel]) -> list[str]:
    model: Any = root
    for part in loc:
        if isinstance(part, int):
            continue
        field = getattr(model, "model_fields", {}).get(part)
        if field is None:
            return []
        ann = field.annotation
        inner = getattr(ann, "__args__", None)
        candidates = [ann, *(inner or [])]
        nxt = next(
            (c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None
        )
        if nxt is None:
            for c in candidates:
                for a in getattr(c, "__args__", ()) or ():
                    if isinstance(a, type) and issubclass(a, BaseModel):
                        nxt = a
        if nxt is None:
            return []
        model = nxt
    return sorted(getattr(model, "model_fields", {}))


MEMORY_LIMIT_ENV = "CRSAET_MEMORY_LIMIT"
"""Environment variable holding the belief-map memory limit (bytes, or e.g. ``16GiB``)."""
DEFAULT_MEMORY_LIMIT = 4 * 1024**3
"""Default belief-map memory limit [bytes]."""
BYTES_PER_CELL = 8
"""float64 per cell and map."""
MAPS_PER_UAV = 4
"""Maps of one grid size held per UAV at once: probability, uncertainty, the predicted
prior and the planner's working copy."""

_UNITS = {"": 1, "b": 1, "k": 1024, "kb": 1024, "kib": 1024, "m": 1024**2, "mb": 1024**2}
_UNITS |= {"mib": 1024**2, "g": 1024**3, "gb": 1024**3, "gib": 1024**3}
_UNITS |= {"t": 1024**4, "tb": 1024**4, "tib": 1024**4}


def parse_bytes(text: str, what: str = MEMORY_LIMIT_ENV) -> int:
    """``"512MiB"`` -> 536870912; a plain number is bytes.

    Example:
        >>> parse_bytes("2GiB")
        2147483648
    """
    t = text.strip().lower().replace(" ", "")
    num = t.rstrip("abcdefghijklmnopqrstuvwxyz")
    unit = t[len(num) :]
    try:
        value = float(num)
    except ValueError:
        value = -1.0
    if unit not in _UNITS or not math.isfinite(value) or value <= 0:
        raise ScenarioError(
            f"{what}: {text!r} is not a memory size; give a positive number of bytes or "
            "one with a unit, e.g. 8GiB or 512MiB"
        )
    return int(value * _UNITS[unit])


def memory_limit() -> int:
    """The belief-map memory limit [bytes]: ``$CRSAET_MEMORY_LIMIT`` or 4 GiB."""
    raw = os.environ.get(MEMORY_LIMIT_ENV)
    return DEFAULT_MEMORY_LIMIT if not raw else parse_bytes(raw)


def belief_bytes(scenario: Scenario) -> int:
    """Estimated bytes of the fleet's maps: UAVs x cells x bytes per cell x maps."""
    return scenario.n_uavs * scenario.grid.n_cells * BYTES_PER_CELL * MAPS_PER_UAV


def _gib(n: float) -> str:
    """A byte count in the largest binary unit that keeps it at least 1."""
    for unit, size in (("TiB", 1024**4), ("GiB", 1024**3), ("MiB", 1024**2), ("KiB", 1024)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


def check_memory(scenario: Scenario, source: str, limit: int | None = None) -> None:
    """Refuse a scenario whose belief maps would not fit in ``limit`` bytes."""
    limit = memory_limit() if limit is None else limit
    need = belief_bytes(scenario)
    if need > limit:
        nx, ny = scenario.area.cells
        raise ScenarioError(
            f"{source}: area.cells: [{nx}, {ny}] cells x {scenario.n_uavs} UAVs need about "
            f"{_gib(need)} of belief maps ({scenario.n_uavs} x {nx * ny} cells x "
            f"{BYTES_PER_CELL} B x {MAPS_PER_UAV} maps), over the limit of {_gib(limit)}; "
            f"use fewer cells, or raise the limit with --memory-limit or {MEMORY_LIMIT_ENV}"
        )


def start_problems(scenario: Scenario) -> list[tuple[tuple[str | int, ...], str]]:
    """Starts a mission must not have: UAVs closer than D_safe, or inside a zone's margin.

    These hold for a mission's first step, not for any state a model may describe (a test
    may put a UAV beside a zone on purpose), so they are checked where scenarios are read
    (:func:`load_scenario`, through :func:`check_mission`), not by :class:`Scenario` itself.
    """
    problems: list[tuple[tuple[str | int, ...], str]] = []
    d_safe = scenario.uav.safe_distance
    uavs = scenario.uavs
    for i, u in enumerate(uavs):
        for i2 in range(i):
            d = math.dist(u.position, uavs[i2].position)
            if d < d_safe:
                problems.append(
                    (
                        ("uavs", i, "position"),
                        f"{list(u.position)} is {d:g} m from uavs.{i2}.position; UAVs must "
                        f"start at least uav.safe_distance = {d_safe:g} m apart",
                    )
                )
    for f, z in enumerate(scenario.no_fly_zones):
        for i, u in enumerate(uavs):
            d = math.dist(u.position, z.center)
            if z.radius < d <= z.cost_radius:
                problems.append(
                    (
                        ("uavs", i, "position"),
                        f"{list(u.position)} is {d:g} m from the centre of no_fly_zones.{f}, "
                        f"inside its margin; a UAV must start beyond radius + margin "
                        f"({z.radius:g} + {z.margin:g} = {z.cost_radius:g} m)",
                    )
                )
    return problems


def check_mission(scenario: Scenario, source: str) -> Scenario:
    """The checks of a scenario file beyond the model: safe starts and the memory limit.

    Raises:
        ScenarioError: one line per problem (:func:`start_problems`), or the belief maps
            would not fit :func:`memory_limit`.
    """
    problems = start_problems(scenario)
    if problems:
        raise ScenarioError("\n".join(f"{source}: {_path(loc)}: {msg}" for loc, msg in problems))
    check_memory(scenario, source)
    return scenario


def scenario_from_dict(data: dict[str, Any], source: str = "scenario") -> Scenario:
    """Validate a scenario mapping, raising :class:`ScenarioError` with a clear message."""
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(format_validation_error(exc, source)) from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file (the model, safe starts, the memory limit)."""
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(
            f"{p}: no such scenario file; give a path to a .toml file or a built-in name "
            "(list them with `crsaet scenarios`)"
        )
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{p}: not UTF-8 text (byte {exc.start}: {exc.object[exc.start : exc.start + 1]!r});"
            " save the scenario as UTF-8"
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: not valid TOML: {exc}") from None
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read the scenario file: {exc.strerror}") from None
    data.setdefault("name", p.stem)
    return check_mission(scenario_from_dict(data, str(p)), str(p))


def dump_scenario(scenario: Scenario) -> str:
    """The scenario as TOML text (round-trips through :func:`load_scenario`)."""
    data = scenario.model_dump(mode="json", exclude_none=True)
    return tomli_w.dumps(data)
