"""Scenario models (SPEC §10): area, fleet, targets, zones, priors, comms, geo-reference."""

from __future__ import annotations

import hashlib
import json
import math
from enum import StrEnum
from typing import Annotated, Any, Self

from pydantic import (
    Field,
    PrivateAttr,
    ValidationError,
    field_serializer,
    model_validator,
)

from crsaet.config.base import (
    Frozen,
    NonNegFloat,
    Point,
    PositiveFloat,
    Probability,
    Problems,
    located_problems,
)
from crsaet.config.method import MethodConfig, MethodOverrides, _deep_merge
from crsaet.geometry.grid import Grid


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
    confirm_by_reading: bool = False
    """Credit a detection only to a UAV that applied a positive reading of the target's cell
    taken at that step (its own or a neighbour's; a reading delayed by ``comms.latency`` is
    an older one) and whose map then holds p >= delta_p there. False: SPEC §8
    as written, any active UAV's map holding p >= delta_p in the cell, read or not, so a
    cell left high by false alarms or raised by prediction "detects" a target that walks
    into it (docs/model.md, "Detection")."""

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


class ReplayFormat(StrEnum):
    SDD = "sdd"
    CSV = "csv"


class ReplayConfig(Frozen):
    """Targets that replay recorded trajectories (docs/prediction.md, "Replayed target motion").

    Each target replays one segment of a recorded track, drawn with ``seed``: the segment's
    displacements, resampled at one scenario step = ``time_scale * step_seconds`` recorded
    seconds, are laid from the target's configured position; with ``preserve_speed`` off they
    are scaled so that the segment's mean speed is the target's ``speed``. Evasion (``evade``)
    replaces a step's replayed displacement by the Eq. 6 move; the replay then goes on from
    where the target is. After its segment a target continues with the routine random walk.
    """

    source: str
    """An SDD annotations.txt, an SDD root (``<scene>/<video>/annotations.txt``) or a CSV file
    ``t, id, x, y`` [s, -, m, m]; ``$VARS`` such as ``$CRSAET_SDD_ROOT`` are expanded."""
    format: ReplayFormat = ReplayFormat.SDD
    pixel_scale: PositiveFloat | None = None
    """SDD metres per pixel; None = the video's scale in the root's estimated_scales.yaml."""
    time_scale: PositiveFloat = 1.0
    """Recorded seconds per scenario second."""
    preserve_speed: bool = False
    """Keep the recorded metres (True) or scale each segment to the target's speed (False)."""
    seed: int = 0
    """Shuffles the eligible tracks; target j replays the (index + j)-th of the shuffle."""
    index: Annotated[int, Field(ge=0)] = 0
    """First track of the shuffle to replay (so seeds of a study can take distinct tracks)."""
    min_speed: NonNegFloat = 0.3
    """Segments whose recorded mean speed is below this [m/s] (people standing) are skipped."""


class TargetModelConfig(Frozen):
    """Ground-truth target behaviour (SPEC §3)."""

    walk_sigma: NonNegFloat = 0.1
    """sigma_walk [rad] per step of the routine heading random walk."""
    evade: bool = True
    """Targets flee UAVs within their sense radius."""
    annulus: bool = False
    """The paper's literal R_s < dist <= R_t evasion annulus (off: dist <= R_t)."""
    replay: ReplayConfig | None = None
    """Replay recorded trajectories instead of the random walk (None: SPEC §3 walk)."""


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
    no_fly_zones: list[NoFlyZoneConfig] = []  # noqa: RUF012 (a pydantic field, copied per model)
    prior: PriorConfig = PriorConfig()
    comms: CommsConfig = CommsConfig()
    target_model: TargetModelConfig = TargetModelConfig()
    method: MethodOverrides | None = None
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
                MethodConfig.model_validate(
                    _deep_merge(MethodConfig().model_dump(), self.method.values())
                )
            except ValidationError as exc:
                problems += [
                    (("method", *loc), msg) for loc, msg in located_problems(exc, MethodConfig)
                ]
        if problems:
            raise Problems(problems)
        return self

    @field_serializer("method")
    def _method_as_written(self, method: MethodOverrides | None) -> dict[str, Any] | None:
        # as written, so the content hash and a dumped scenario keep the user's table
        return None if method is None else method.source

    # derived values
    @property
    def grid(self) -> Grid:
        """The search grid, built once per area (its cell centres with it).

        The cache is keyed on the ``area`` object itself, so a copy with another area
        (``model_copy(update=...)``) builds its own grid.
        """
        # read off the private values themselves: ``self._grid_cache`` goes through
        # pydantic's ``__getattr__`` fallback, about ten times slower (missions and reports
        # read it)
        private = self.__pydantic_private__
        cached = private.get("_grid_cache") if private is not None else None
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
        mission does, so stored results stay current when a scenario is placed on a map. An
        unset ``target_model.replay`` and an unset ``uav.confirm_by_reading`` are left out too
        (hashes from before the options hold).
        """
        data = self.model_dump(mode="json", exclude={"name", "description", "geo"})
        if data["target_model"].get("replay") is None:
            # scenarios without replayed targets keep the hash they had before the option
            data["target_model"].pop("replay", None)
        if not data["uav"].get("confirm_by_reading"):
            data["uav"].pop("confirm_by_reading", None)  # the same for the detection rule
        blob = json.dumps(data, sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]
