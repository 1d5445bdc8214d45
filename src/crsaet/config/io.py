"""TOML input/output, the validation-error formatter and the mission checks."""

from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w
from pydantic import (
    ValidationError,
)

from crsaet.config.base import (
    _path,
    format_validation_error,
)
from crsaet.config.method import SafetyConfig
from crsaet.config.scenario import (
    Scenario,
)
from crsaet.errors import ScenarioError
from crsaet.geometry.loiter import (
    SEPARATION_MARGIN,
    Loiter,
    StartCircles,
    circle_zone_clearance,
    start_circles,
    zone_circle_slack,
)
from crsaet.geometry.step import shared_step_model

# --------------------------------------------------------------------------- IO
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
    if not problems:
        problems.extend(start_circle_problems(scenario))
    return problems


def scenario_start_circles(scenario: Scenario) -> StartCircles:
    """The first committed loiter circles the separation guarantee will choose.

    The same step model, loiter circles, margins, zone clearances and id-order choice as
    :class:`crsaet.planning.separation.SeparationGuard` (through
    :func:`crsaet.geometry.loiter.start_circles`), for the UAVs active at step 0, with the
    default ``planner.safety.samples`` in the zone clearance's slack.
    """
    model = shared_step_model(
        scenario.step_distance, scenario.uav.min_turn_radius, scenario.uav.max_turn
    )
    loiter = Loiter.from_model(model)
    poses = np.array([[*u.position, u.heading] for u in scenario.uavs], dtype=np.float64)
    poses = poses.reshape(-1, 3)
    active = np.array([u.fails_at is None or u.fails_at > 0 for u in scenario.uavs], dtype=bool)
    zones = scenario.no_fly_zones
    centers = np.array([z.center for z in zones], dtype=np.float64).reshape(-1, 2)
    radius = np.array([z.radius for z in zones], dtype=np.float64)
    circle = float(loiter.radius) + SEPARATION_MARGIN
    distance = float(scenario.uav.safe_distance) + SEPARATION_MARGIN
    slack = zone_circle_slack(
        scenario.step_distance, SafetyConfig().samples, scenario.uav.min_turn_radius
    )
    zc = circle_zone_clearance(loiter, poses, centers, radius, slack)
    return start_circles(loiter, poses, active, circle, distance, zc)


def start_circle_problems(scenario: Scenario) -> list[tuple[tuple[str | int, ...], str]]:
    """Starts from which the separation guarantee cannot begin separated.

    The guarantee (docs/planning.md) holds from separated start circles: each UAV's first
    loiter circle at least ``2 x circle + D_safe`` (centre distance) from the others', as
    the guard chooses them in id order (:func:`scenario_start_circles`). From starts merely
    D_safe apart no planner can keep D_safe/2, so such a scenario is refused.
    """
    if not scenario.uavs:
        return []
    sc = scenario_start_circles(scenario)
    d_safe = scenario.uav.safe_distance
    radius = (sc.need - d_safe) / 2.0 - 1.5 * SEPARATION_MARGIN
    problems: list[tuple[tuple[str | int, ...], str]] = []
    for i in np.flatnonzero(~sc.separated).tolist():
        problems.append(
            (
                ("uavs", i, "position"),
                f"its first loiter circle is {float(sc.gap[i]):.1f} m (centre distance) from "
                f"that of uavs.{int(sc.nearest[i])}.position; the separation guarantee needs "
                f"{sc.need:.1f} m (2 x loiter radius {radius:.1f} m + D_safe {d_safe:g} m "
                "+ margins, docs/planning.md); move the two starts apart or turn one so their "
                "circles part",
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
