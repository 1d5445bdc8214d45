"""Scenario families: seeded generators of missions beyond the paper's layouts.

A family is a named recipe: ranges for the area, the fleet, the targets, the no-fly zones,
the events and the radios, and an entry layout (one edge, a corner, several sides, one
launch point). ``generate(family, seed)`` draws one scenario from it; the same family and
seed always give the same scenario, on every machine (one ``numpy`` generator seeded from
``SeedSequence([seed, family code])``, no global state).

Every generated scenario passes :func:`check_generated`, a stricter check than the
scenario model's own validation: UAV starts at least ``2 D_safe`` apart and outside every
zone's cost radius R_all (plus a turning allowance), targets outside every R_all, events
before ``max_steps``, at least one UAV that never fails, finite numbers only.

:func:`scale_scenario` is the parametric layout of the scale benchmarks: ``n_uavs`` along
the south edge heading north, over ``n_cells`` x ``n_cells`` cells of 60 m, with 8 m/s
targets at random positions.

Example:
    >>> s = generate("edge-zones", seed=3)
    >>> s.n_uavs, len(s.no_fly_zones), s == generate("edge-zones", seed=3)
    (10, 3, True)
    >>> check_generated(s)
    []
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from crsaet.config import (
    NoFlyZoneConfig,
    PriorKind,
    Scenario,
    TargetConfig,
    UavConfig,
    scenario_from_dict,
    start_circle_problems,
)
from crsaet.errors import ScenarioError

__all__ = [
    "FAMILIES",
    "Entry",
    "Family",
    "check_generated",
    "family_names",
    "generate",
    "scale_scenario",
]

CELL_SIZE = 60.0
"""[m] Cell width of every generated grid (the paper's 6 km / 100 cells)."""
EDGE_OFFSET = 100.0
"""[m] Distance of an entry start from its border (the paper's y = 100 m)."""
ZONE_MARGIN = 150.0
"""[m] R_m of every generated zone (the paper's)."""
START_CLEARANCE = 300.0
"""[m] Extra distance between a UAV start and a zone's R_all: room for a first turn."""
TARGET_START_GAP = 300.0
"""[m] A target starts at least R_s + this from every UAV start (not seen at step 1)."""
MIN_SPACING_FACTOR = 2.0
"""UAV starts are at least this many D_safe apart."""
CORNER_SPACING = 450.0
"""[m] Start spacing of the corner lattice, whose UAVs head the same way: above the 427.2 m
centre distance that separated start circles need at the default fleet parameters
(docs/planning.md), so the separation guarantee can begin separated."""
LAUNCH_SPACING = 750.0
"""[m] Chord between neighbours on the launch circle, headings fanned outward: the last UAV
closes the ring, and both its circles lie about 150 m towards a neighbour, so the chord
must exceed 427.2 m plus twice that for separated start circles (docs/planning.md)."""
_TRIES = 500


class Entry(StrEnum):
    """Where the fleet enters the area."""

    EDGE = "edge"
    """All UAVs spread along one border, heading inward."""
    CORNER = "corner"
    """All UAVs in a tight lattice at one corner, heading along the diagonal."""
    SIDES = "sides"
    """UAVs shared between two to four borders, each group spread along its border."""
    LAUNCH = "launch"
    """All UAVs on a small circle around one launch point, headings fanned outward."""


@dataclass(frozen=True)
class Family:
    """A scenario family: ranges every draw respects (integers inclusive).

    Attributes:
        name: the family's name (``crsaet generate NAME``).
        description: one line for ``crsaet generate --list`` and the docs.
        area: side length range of the square area [m].
        n_uavs, n_targets: fleet and target count ranges.
        entry: the entry layout.
        sides: how many borders a ``sides`` entry uses (range, 2 to 4).
        zones: no-fly zone count range.
        zone_radius: R_w range [m].
        late: fraction of targets that appear after step 0 (range).
        late_steps: appearance step range of the late targets [steps].
        prior: intelligence reports or a uniform prior (no intel at all).
        failures: number of UAVs that fail (range; never the whole fleet).
        failure_steps: failure step range [steps].
        comm_radius: R_comm range [m].
        static: fraction of targets that never move (range).
        fast: fraction of the moving targets at 12-15 m/s (range).
        speed: speed range of the other moving targets [m/s].
        max_steps: mission length [steps].
    """

    name: str
    description: str
    area: tuple[float, float]
    n_uavs: tuple[int, int]
    n_targets: tuple[int, int]
    entry: Entry
    sides: tuple[int, int] = (2, 4)
    zones: tuple[int, int] = (0, 0)
    zone_radius: tuple[float, float] = (250.0, 450.0)
    late: tuple[float, float] = (0.0, 0.0)
    late_steps: tuple[int, int] = (10, 80)
    prior: PriorKind = PriorKind.REPORTS
    failures: tuple[int, int] = (0, 0)
    failure_steps: tuple[int, int] = (20, 90)
    comm_radius: tuple[float, float] = (2000.0, 2000.0)
    static: tuple[float, float] = (0.0, 0.2)
    fast: tuple[float, float] = (0.0, 0.0)
    speed: tuple[float, float] = (3.0, 10.0)
    max_steps: int = 300

    def __post_init__(self) -> None:
        for field in ("area", "n_uavs", "n_targets", "zones", "late", "failures", "speed"):
            lo, hi = getattr(self, field)
            if lo > hi:
                raise ValueError(f"family {self.name}: {field} range {lo}..{hi} is empty")
        if not 2 <= self.sides[0] <= self.sides[1] <= 4:
            raise ValueError(f"family {self.name}: sides must lie in 2..4")
        if self.failures[1] >= self.n_uavs[0]:
            raise ValueError(f"family {self.name}: failures must leave a UAV flying")
        if max(self.late_steps[1], self.failure_steps[1]) >= self.max_steps:
            raise ValueError(f"family {self.name}: events must come before max_steps")


FAMILIES: dict[str, Family] = {
    f.name: f
    for f in [
        Family(
            "edge-zones",
            "10 UAVs from one edge of an 8 km square; 6 targets, 3 appearing late; 3 no-fly zones",
            area=(8000.0, 8000.0),
            n_uavs=(10, 10),
            n_targets=(6, 6),
            entry=Entry.EDGE,
            zones=(3, 3),
            late=(0.5, 0.5),
        ),
        Family(
            "corner-no-intel",
            "6 UAVs from one corner of a 6-8 km square; 10 targets, no intel reports "
            "(uniform prior)",
            area=(6000.0, 8000.0),
            n_uavs=(6, 6),
            n_targets=(10, 10),
            entry=Entry.CORNER,
            zones=(0, 1),
            prior=PriorKind.UNIFORM,
        ),
        Family(
            "sides-short-radio",
            "12 UAVs from four sides of an 8-10 km square; 800 m radios, 2 failures, fast "
            "(12-15 m/s) and late targets",
            area=(8000.0, 10000.0),
            n_uavs=(12, 12),
            n_targets=(6, 8),
            entry=Entry.SIDES,
            sides=(4, 4),
            zones=(0, 2),
            late=(0.3, 0.5),
            failures=(2, 2),
            comm_radius=(800.0, 800.0),
            fast=(0.4, 0.6),
        ),
        Family(
            "launch-point",
            "6-10 UAVs from one launch point in a 6-10 km square; 6-12 targets, static and "
            "moving mixed; 0-2 zones",
            area=(6000.0, 10000.0),
            n_uavs=(6, 10),
            n_targets=(6, 12),
            entry=Entry.LAUNCH,
            zones=(0, 2),
            static=(0.2, 0.5),
        ),
        Family(
            "few-uavs",
            "4-5 UAVs from one edge of a 5-7 km square against 8-12 targets (fewer UAVs than "
            "targets), 0-2 zones",
            area=(5000.0, 7000.0),
            n_uavs=(4, 5),
            n_targets=(8, 12),
            entry=Entry.EDGE,
            zones=(0, 2),
            static=(0.1, 0.3),
        ),
        Family(
            "cluttered",
            "5-8 UAVs from two or three sides of a 5-7 km square with 4-6 no-fly zones; 4-8 "
            "targets, static to 15 m/s",
            area=(5000.0, 7000.0),
            n_uavs=(5, 8),
            n_targets=(4, 8),
            entry=Entry.SIDES,
            sides=(2, 3),
            zones=(4, 6),
            zone_radius=(200.0, 400.0),
            fast=(0.2, 0.4),
        ),
        Family(
            "late-no-intel",
            "8 UAVs from one edge of a 7-9 km square; 6-10 targets, half appearing late, no "
            "intel reports (uniform prior); 1 failure",
            area=(7000.0, 9000.0),
            n_uavs=(8, 8),
            n_targets=(6, 10),
            entry=Entry.EDGE,
            zones=(0, 2),
            late=(0.4, 0.6),
            prior=PriorKind.UNIFORM,
            failures=(1, 1),
        ),
        Family(
            "wide-area",
            "20-30 UAVs from two to four sides of a 12-15 km square; 14-20 targets at 3-15 m/s, "
            "some late; 1-3 failures; 0-3 zones",
            area=(12000.0, 15000.0),
            n_uavs=(20, 30),
            n_targets=(14, 20),
            entry=Entry.SIDES,
            zones=(0, 3),
            late=(0.1, 0.3),
            failures=(1, 3),
            comm_radius=(1500.0, 2500.0),
            fast=(0.1, 0.3),
            max_steps=400,
        ),
    ]
}
"""The built-in families, by name."""


def family_names() -> list[str]:
    """Names of the families (``scale`` is the parametric scale layout)."""
    return [*FAMILIES, "scale"]


def _family_code(name: str) -> int:
    return int.from_bytes(hashlib.sha256(name.encode()).digest()[:8], "little")


def _rng(name: str, seed: int) -> np.random.Generator:
    if seed < 0:
        raise ScenarioError(f"generator seed must be >= 0, got {seed}")
    return np.random.default_rng(np.random.SeedSequence([int(seed), _family_code(name)]))


def _pick(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(lo) if lo == hi else float(rng.uniform(lo, hi))


def _count(rng: np.random.Generator, lo: int, hi: int) -> int:
    return int(lo) if lo == hi else int(rng.integers(lo, hi + 1))


def _inward(side: int) -> float:
    """Heading [rad] pointing into the area from side 0 south, 1 east, 2 north, 3 west."""
    return (0.5 * math.pi, math.pi, -0.5 * math.pi, 0.0)[side]


def _along_side(side: int, n: int, size: float) -> list[tuple[float, float, float]]:
    """``n`` poses evenly spread along one border, ``EDGE_OFFSET`` inside, heading in."""
    out = []
    for i in range(n):
        s = (i + 0.5) * size / n
        x, y = {
            0: (s, EDGE_OFFSET),
            1: (size - EDGE_OFFSET, s),
            2: (size - s, size - EDGE_OFFSET),
            3: (EDGE_OFFSET, size - s),
        }[side]
        out.append((x, y, _inward(side)))
    return out


def _entry_poses(
    rng: np.random.Generator, fam: Family, n: int, size: float, spacing: float
) -> list[tuple[float, float, float]]:
    entry = fam.entry
    if entry is Entry.EDGE:
        return _along_side(int(rng.integers(4)), n, size)
    if entry is Entry.SIDES:
        k = min(_count(rng, *fam.sides), n)
        sides = sorted(rng.choice(4, size=k, replace=False).tolist())
        counts = [n // k + (1 if i < n % k else 0) for i in range(k)]
        return [
            p for side, c in zip(sides, counts, strict=True) for p in _along_side(side, c, size)
        ]
    if entry is Entry.CORNER:
        corner = int(rng.integers(4))
        cols = math.ceil(math.sqrt(n))
        poses = []
        for i in range(n):
            u = EDGE_OFFSET + spacing * (i % cols)
            v = EDGE_OFFSET + spacing * (i // cols)
            x = u if corner in (0, 3) else size - u
            y = v if corner in (0, 1) else size - v
            poses.append((x, y, math.atan2(size / 2 - y, size / 2 - x)))
        return poses
    # one launch point: a circle whose chords keep the spacing, headings fanned outward
    radius = max(spacing, spacing / (2.0 * math.sin(math.pi / n))) if n > 1 else 0.0
    pad = EDGE_OFFSET + radius
    cx = _pick(rng, pad, size - pad)
    cy = _pick(rng, pad, min(size - pad, pad + 0.25 * size))
    phase = _pick(rng, -math.pi, math.pi)
    poses = []
    for i in range(n):
        a = phase + 2.0 * math.pi * i / n
        poses.append((cx + radius * math.cos(a), cy + radius * math.sin(a), a))
    return poses


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def _place_zones(
    rng: np.random.Generator,
    fam: Family,
    size: float,
    starts: Sequence[tuple[float, float, float]],
    n_zones: int,
) -> list[NoFlyZoneConfig]:
    zones: list[NoFlyZoneConfig] = []
    for _ in range(_TRIES * max(n_zones, 1)):
        if len(zones) == n_zones:
            break
        r = round(_pick(rng, *fam.zone_radius), 1)
        r_all = r + ZONE_MARGIN
        c = (round(_pick(rng, r_all, size - r_all), 1), round(_pick(rng, r_all, size - r_all), 1))
        if any(math.dist(c, p[:2]) < r_all + START_CLEARANCE for p in starts):
            continue
        if any(math.dist(c, z.center) < r_all + z.cost_radius + 200.0 for z in zones):
            continue
        zones.append(NoFlyZoneConfig(center=c, radius=r, margin=ZONE_MARGIN))
    if len(zones) < n_zones:
        raise ScenarioError(f"family {fam.name}: could not place {n_zones} no-fly zones")
    return zones


def _place_targets(
    rng: np.random.Generator,
    fam: Family,
    size: float,
    starts: Sequence[tuple[float, float, float]],
    zones: Sequence[NoFlyZoneConfig],
    n_targets: int,
    sensor_radius: float,
) -> list[TargetConfig]:
    n_late = round(_pick(rng, *fam.late) * n_targets)
    n_static = round(_pick(rng, *fam.static) * n_targets)
    n_fast = round(_pick(rng, *fam.fast) * (n_targets - n_static))
    kinds = ["static"] * n_static + ["fast"] * n_fast
    kinds += ["moving"] * (n_targets - len(kinds))
    late = set(rng.choice(n_targets, size=n_late, replace=False).tolist()) if n_late else set()
    targets = []
    border = 300.0
    for j, kind in enumerate(kinds):
        for _ in range(_TRIES):
            p = (
                round(_pick(rng, border, size - border), 1),
                round(_pick(rng, border, size - border), 1),
            )
            if any(math.dist(p, s[:2]) < sensor_radius + TARGET_START_GAP for s in starts):
                continue
            if any(math.dist(p, z.center) <= z.cost_radius + 50.0 for z in zones):
                continue
            break
        else:
            raise ScenarioError(f"family {fam.name}: could not place target {j}")
        speed = {
            "static": 0.0,
            "fast": _pick(rng, 12.0, 15.0),
            "moving": _pick(rng, *fam.speed),
        }[kind]
        heading = _pick(rng, -math.pi, math.pi)
        appears = _count(rng, *fam.late_steps) if j in late else 0
        targets.append(
            TargetConfig(
                position=p,
                speed=round(speed, 2),
                heading=round(heading, 4),
                appears_at=appears,
            )
        )
    return targets


def generate(family: str, seed: int) -> Scenario:
    """One scenario of ``family``, the same for the same ``(family, seed)``.

    Args:
        family: a name of :data:`FAMILIES`, or ``"scale"`` (the 20-UAV, 300-cell scale
            layout; :func:`scale_scenario` takes its parameters).
        seed: generator seed (>= 0); unrelated to the run seeds of a study.

    Raises:
        ScenarioError: an unknown family or a negative seed.
    """
    if family == "scale":
        return scale_scenario(20, 300, seed=seed)
    fam = FAMILIES.get(family)
    if fam is None:
        raise ScenarioError(
            f"unknown scenario family {family!r}; choose one of: {', '.join(family_names())} "
            "(list them with `crsaet generate --list`)"
        )
    rng = _rng(family, seed)
    n_cells = math.ceil(_pick(rng, *fam.area) / CELL_SIZE - 1e-9)
    size = n_cells * CELL_SIZE
    n_uavs = _count(rng, *fam.n_uavs)
    n_targets = _count(rng, *fam.n_targets)
    sc_defaults = Scenario.model_fields["uav"].default
    spacing = max(250.0, MIN_SPACING_FACTOR * sc_defaults.safe_distance + 50.0)
    if fam.entry is Entry.CORNER:
        spacing = max(spacing, CORNER_SPACING)
    elif fam.entry is Entry.LAUNCH:
        spacing = max(spacing, LAUNCH_SPACING)
    starts = _entry_poses(rng, fam, n_uavs, size, spacing)
    zones = _place_zones(rng, fam, size, starts, _count(rng, *fam.zones))
    targets = _place_targets(rng, fam, size, starts, zones, n_targets, sc_defaults.sensor_radius)
    n_fail = _count(rng, *fam.failures)
    failing = set(rng.choice(n_uavs, size=n_fail, replace=False).tolist()) if n_fail else set()
    uavs = [
        UavConfig(
            position=(round(x, 1), round(y, 1)),
            heading=round(_wrap(h), 6),
            fails_at=_count(rng, *fam.failure_steps) if i in failing else None,
        )
        for i, (x, y, h) in enumerate(starts)
    ]
    comm = round(_pick(rng, *fam.comm_radius), 1)
    data = {
        "name": f"{family}-{seed}",
        "description": f"{fam.description} (generated, seed {seed})",
        "max_steps": fam.max_steps,
        "area": {"size": [size, size], "cells": [n_cells, n_cells]},
        "uav": {"comm_radius": comm},
        "uavs": [u.model_dump(exclude_none=True) for u in uavs],
        "targets": [t.model_dump() for t in targets],
        "no_fly_zones": [z.model_dump() for z in zones],
        "prior": {"kind": fam.prior.value},
    }
    scenario = scenario_from_dict(data, f"family {family}, seed {seed}")
    problems = check_generated(scenario)
    if problems:  # a generator defect, not a user error
        raise AssertionError(f"generated {scenario.name} is invalid: {'; '.join(problems)}")
    return scenario


def scale_scenario(
    n_uavs: int, n_cells: int, *, n_targets: int | None = None, seed: int = 0
) -> Scenario:
    """The scale-benchmark layout: ``n_uavs`` along the south edge, random 8 m/s targets.

    Args:
        n_uavs: fleet size; the UAVs are spread evenly along the south edge at y = 100 m,
            heading north.
        n_cells: cells per side (60 m each): the area is ``60 n_cells`` metres square.
        n_targets: targets (default ``round(0.6 n_uavs)``, as in scale-20x300: 12 and
            scale-50x1000: 30), at uniform random positions with random headings, 8 m/s.
        seed: generator seed.

    Example:
        >>> s = scale_scenario(20, 300)
        >>> s.name, s.area.size, s.n_targets
        ('scale-20x300', (18000.0, 18000.0), 12)
    """
    if n_uavs < 1 or n_cells < 1:
        raise ScenarioError(f"need n_uavs >= 1 and n_cells >= 1, got {n_uavs}, {n_cells}")
    size = CELL_SIZE * n_cells
    if size / n_uavs < MIN_SPACING_FACTOR * 100.0:
        raise ScenarioError(
            f"{n_uavs} UAVs do not fit along a {size:g} m edge {MIN_SPACING_FACTOR:g} D_safe apart"
        )
    n_t = round(0.6 * n_uavs) if n_targets is None else n_targets
    if n_t < 1:
        raise ScenarioError(f"need at least one target, got {n_t}")
    rng = _rng(f"scale-{n_uavs}x{n_cells}", seed)
    data = {
        "name": f"scale-{n_uavs}x{n_cells}",
        "description": f"{n_uavs} UAVs along the south edge of a {size / 1000:g} km square, "
        f"{n_t} random 8 m/s targets",
        "max_steps": 300,
        "area": {"size": [size, size], "cells": [n_cells, n_cells]},
        "uavs": [
            {"position": [round(x, 1), y], "heading": h} for x, y, h in _along_side(0, n_uavs, size)
        ],
        "targets": [
            {
                "position": [round(float(p[0]), 1), round(float(p[1]), 1)],
                "speed": 8.0,
                "heading": round(float(h), 3),
            }
            for p, h in zip(
                rng.uniform(0.0, size, (n_t, 2)), rng.uniform(0.0, 2 * math.pi, n_t), strict=True
            )
        ],
    }
    return scenario_from_dict(data, f"scale-{n_uavs}x{n_cells}")


def check_generated(scenario: Scenario) -> list[str]:
    """Problems that make a scenario unfit for a benchmark (empty list: fit).

    Stricter than the model's validation: UAV starts at least ``2 D_safe`` apart, with
    separated start circles (:func:`crsaet.config.start_circle_problems`) and outside every
    zone's R_all, targets outside every zone's R_all, every event before
    ``max_steps``, at least one UAV that never fails, every number finite.
    """
    problems = []
    d_safe = scenario.uav.safe_distance
    pts = [u.position for u in scenario.uavs]
    for a in range(len(pts)):
        for b in range(a + 1, len(pts)):
            if math.dist(pts[a], pts[b]) < MIN_SPACING_FACTOR * d_safe:
                problems.append(f"uavs[{a}] and uavs[{b}] start closer than 2 D_safe")
    for loc, msg in start_circle_problems(scenario):
        problems.append(f"uavs[{loc[1]}]: {msg}")
    for f, z in enumerate(scenario.no_fly_zones):
        for i, p in enumerate(pts):
            if math.dist(p, z.center) <= z.cost_radius:
                problems.append(f"uavs[{i}] starts within R_all of no_fly_zones[{f}]")
        for j, t in enumerate(scenario.targets):
            if math.dist(t.position, z.center) <= z.cost_radius:
                problems.append(f"targets[{j}] starts within R_all of no_fly_zones[{f}]")
    for i, u in enumerate(scenario.uavs):
        if u.fails_at is not None and u.fails_at >= scenario.max_steps:
            problems.append(f"uavs[{i}].fails_at is not before max_steps")
    if all(u.fails_at is not None for u in scenario.uavs):
        problems.append("every UAV fails")
    for j, t in enumerate(scenario.targets):
        if t.appears_at >= scenario.max_steps:
            problems.append(f"targets[{j}].appears_at is not before max_steps")
    numbers = [v for u in scenario.uavs for v in (*u.position, u.heading)]
    numbers += [v for t in scenario.targets for v in (*t.position, t.speed, t.heading)]
    numbers += [v for z in scenario.no_fly_zones for v in (*z.center, z.radius, z.margin)]
    if not all(math.isfinite(v) for v in numbers):
        problems.append("a number is not finite")
    return problems
