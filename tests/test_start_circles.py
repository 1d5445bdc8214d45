"""Scenario validation of the separation guarantee's start assumption (docs/planning.md).

A scenario is accepted exactly when the first loiter circles the guard itself commits
(:meth:`SeparationGuard.begin`) are separated; a refused start really is unsafe and an
accepted one is flown safely.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crsaet.config import (
    Scenario,
    check_mission,
    scenario_from_dict,
    scenario_start_circles,
    start_circle_problems,
    start_problems,
)
from crsaet.errors import ScenarioError
from crsaet.planning.safety import Kinematics
from crsaet.planning.separation import SeparationGuard
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method

SIZE = 3000.0
D_SAFE = 100.0


def scenario(
    uavs: list[tuple[float, float, float]],
    zones: list[tuple[float, float, float]] | None = None,
    fails: dict[int, int] | None = None,
    steps: int = 20,
) -> Scenario:
    data: dict[str, Any] = {
        "name": "start-circles",
        "max_steps": steps,
        "area": {"size": [SIZE, SIZE], "cells": [50, 50]},
        "uavs": [
            {"position": [x, y], "heading": h}
            | ({"fails_at": fails[i]} if fails and i in fails else {})
            for i, (x, y, h) in enumerate(uavs)
        ],
        "targets": [{"position": [SIZE / 2, SIZE / 2], "speed": 0.0}],
        "no_fly_zones": [
            {"center": [x, y], "radius": r, "margin": 150.0} for x, y, r in zones or []
        ],
    }
    return scenario_from_dict(data)


def guard_separated(sc: Scenario) -> bool:
    """Independent reference: the circles the guard commits at its first step, every pair
    at least 2 x circle + distance apart (centre distance)."""
    kin = Kinematics.build(sc, 16)
    guard = SeparationGuard(sc, kin.model, kin.loiter, 16)
    poses = np.array([[u.position[0], u.position[1], u.heading] for u in sc.uavs])
    active = np.array([u.fails_at is None or u.fails_at > 0 for u in sc.uavs])
    n = len(poses)
    guard.begin(poses, active, np.ones((n, n), dtype=bool), zone=kin.guard)
    assert guard.direction is not None
    cx, cy = kin.loiter.world_centers(poses[:, 0], poses[:, 1], poses[:, 2])
    c = np.stack([cx, cy], axis=-1)[guard.direction, np.arange(n)]
    ids = np.flatnonzero(active)
    need = 2.0 * guard.circle + guard.distance
    return all(math.dist(c[a], c[b]) >= need for k, a in enumerate(ids) for b in ids[k + 1 :])


fleet = st.lists(
    st.tuples(st.floats(800.0, 1500.0), st.floats(800.0, 1500.0), st.floats(-math.pi, math.pi)),
    min_size=2,
    max_size=5,
)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(uavs=fleet, zone=st.booleans(), fail=st.integers(-1, 4))
def test_the_rule_accepts_exactly_what_the_guard_starts_separated(
    uavs: list[tuple[float, float, float]], zone: bool, fail: int
) -> None:
    zones = [(2300.0, 2300.0, 300.0)] if zone else None
    fails = {fail: 0} if 0 <= fail < len(uavs) else None
    sc = scenario(uavs, zones, fails)
    assert (start_circle_problems(sc) == []) == guard_separated(sc)


def test_the_start_circles_are_the_guards_own_directions() -> None:
    uavs = [(1000.0, 1000.0, 0.0), (1000.0, 1300.0, 0.0), (1500.0, 1000.0, math.pi / 2)]
    sc = scenario(uavs, [(1800.0, 1600.0, 200.0)])
    kin = Kinematics.build(sc, 16)
    guard = SeparationGuard(sc, kin.model, kin.loiter, 16)
    poses = np.array([[*u.position, u.heading] for u in sc.uavs])
    guard.begin(poses, np.ones(3, dtype=bool), np.ones((3, 3), dtype=bool), zone=kin.guard)
    circles = scenario_start_circles(sc)
    assert guard.direction is not None
    assert circles.direction.tolist() == guard.direction.tolist()
    assert circles.need == 2.0 * guard.circle + guard.distance
    assert circles.need == pytest.approx(427.18, abs=0.01)  # 2 x (162.09 + 1) + 101


def test_a_head_on_pair_d_safe_apart_is_refused_naming_both_uavs() -> None:
    sc = scenario([(1500.0, 1000.0, math.pi / 2), (1500.0, 1100.0, -math.pi / 2)])
    assert start_problems(sc) == start_circle_problems(sc) != []
    with pytest.raises(ScenarioError) as err:
        check_mission(sc, "pair.toml")
    (line,) = str(err.value).splitlines()
    assert line.startswith("pair.toml: uavs.1.position: ")
    assert "uavs.0.position" in line and "needs 427.2 m" in line
    gap = float(scenario_start_circles(sc).gap[1])
    assert f"{gap:.1f} m" in line and gap < 427.2


def test_a_failed_at_start_uav_is_not_checked() -> None:
    uavs = [(1500.0, 1000.0, math.pi / 2), (1500.0, 1100.0, -math.pi / 2)]
    assert start_circle_problems(scenario(uavs, fails={1: 0})) == []
    assert start_circle_problems(scenario(uavs, fails={1: 3})) != []


def fly(sc: Scenario, method: str) -> Any:
    return Mission(sc, get_method(method), 0, record=False).run()


@pytest.mark.parametrize("method", ["greedy", "crs-aet+"])
def test_a_refused_start_is_unsafe_under_the_guard_and_an_accepted_one_is_safe(
    method: str,
) -> None:
    head_on = [(1500.0, 1000.0, math.pi / 2), (1500.0, 1100.0, -math.pi / 2)]
    refused = scenario(head_on)
    assert start_circle_problems(refused) != []
    bad = fly(refused, method)
    assert bad.min_separation_m is not None
    assert bad.min_separation_m < D_SAFE / 2 or bad.separation_unsafe_steps > 0
    apart = [(1500.0, 600.0, math.pi / 2), (1500.0, 1500.0, -math.pi / 2)]
    accepted = scenario(apart)
    assert start_problems(accepted) == []
    good = fly(accepted, method)
    assert good.min_separation_m is not None and good.min_separation_m >= D_SAFE
    assert good.separation_violations == 0 and good.separation_unsafe_steps == 0
