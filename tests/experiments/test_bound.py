"""The perfect-information bound: hand-computed cases, brute force, monotonicity, validity."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from typing import Any

import numpy as np
import pytest

from crsaet.config import Scenario
from crsaet.experiments.bound import (
    LegModel,
    brute_force_routing,
    compute_bound,
    confirm_readings,
    lower_bound,
    relaxation,
    solve_routing,
)
from crsaet.scenarios import resolve
from crsaet.scenarios.generate import generate


def scenario(uavs: list[dict[str, Any]], targets: list[dict[str, Any]], **extra: Any) -> Scenario:
    data: dict[str, Any] = {"area": {"size": [12000.0, 12000.0], "cells": [200, 200]}}
    data.update(extra)
    return Scenario.model_validate({**data, "uavs": uavs, "targets": targets})


EAST = {"position": [500.0, 3000.0], "heading": 0.0}


def test_straight_flight_to_a_static_target() -> None:
    # 4000 m ahead, in view from 800 m: ceil(3200 / 125) = 26 steps, one reading suffices
    s = scenario([EAST], [{"position": [4500.0, 3000.0], "speed": 0.0}])
    b = compute_bound(s)
    assert b.bound_steps == 26 and b.confirm_readings == 1
    # the lower bound reaches R_s + half a cell diagonal (42.4 m): ceil(3157.6 / 125) = 26
    assert b.lower_bound_steps == 26


def test_a_fleeing_target_is_intercepted_at_the_closing_speed() -> None:
    # target 2000 m ahead running east at 8 m/s (40 m per step): the gap closes 85 m per
    # step, from 2000 - 800 = 1200 m: ceil(1200 / 85) = 15
    s = scenario([EAST], [{"position": [2500.0, 3000.0], "speed": 8.0, "heading": 0.0}])
    assert compute_bound(s).bound_steps == 15
    # head-on at 8 m/s: ceil(1200 / 165) = 8; the lower bound assumes exactly this
    s = scenario([EAST], [{"position": [2500.0, 3000.0], "speed": 8.0, "heading": math.pi}])
    b = compute_bound(s)
    assert b.bound_steps == 8
    assert b.lower_bound_steps == math.ceil((2000 - 800 - 30 * math.sqrt(2)) / 165)


def test_without_intel_two_readings_cost_one_more_step() -> None:
    s = scenario([EAST], [{"position": [4500.0, 3000.0], "speed": 0.0}], prior={"kind": "uniform"})
    b = compute_bound(s)
    assert b.confirm_readings == 2 and b.bound_steps == 27
    # two UAVs side by side could give both readings in one step
    s2 = scenario(
        [EAST, {"position": [500.0, 3200.0], "heading": 0.0}],
        [{"position": [4500.0, 3000.0], "speed": 0.0}],
        prior={"kind": "uniform"},
    )
    assert lower_bound(s2)[0] == 26 and lower_bound(s)[0] == 27


def test_confirm_readings_follow_the_bayes_odds() -> None:
    s = resolve("scenario1")
    assert confirm_readings(s) == 1
    strict = s.model_copy(update={"uav": s.uav.model_copy(update={"confirm_threshold": 0.99})})
    assert confirm_readings(strict) == 3  # odds 3 * 4^3 = 192 >= 99, 3 * 4^2 = 48 < 99
    flat = strict.model_copy(update={"prior": s.prior.model_copy(update={"kind": "uniform"})})
    assert confirm_readings(flat) == 4  # 4^4 = 256 >= 99 > 64


def test_a_late_target_counts_from_its_appearance() -> None:
    s = scenario([EAST], [{"position": [1500.0, 3000.0], "speed": 0.0, "appears_at": 40}])
    b = compute_bound(s)
    assert b.bound_steps == 41 and b.lower_bound_steps == 41
    # known only when it appears, 3500 m ahead of the waiting UAV: 40 + ceil(2700 / 125)
    far = scenario([EAST], [{"position": [4000.0, 3000.0], "speed": 0.0, "appears_at": 40}])
    b = compute_bound(far)
    assert b.bound_steps == 41 and b.causal_bound_steps == 40 + 22
    assert compute_bound(resolve("scenario1")).causal_bound_steps == 39  # nothing is late


def test_a_target_appearing_after_the_horizon_makes_the_bound_undefined() -> None:
    late = {"position": [1500.0, 3000.0], "speed": 0.0, "appears_at": 40}
    s = scenario([EAST], [late]).model_copy(update={"max_steps": 4})
    b = compute_bound(s)
    assert b.bound_steps is None


def test_a_uav_that_fails_first_cannot_serve_the_target() -> None:
    near = {"position": [500.0, 3000.0], "heading": 0.0, "fails_at": 10}
    far = {"position": [500.0, 1000.0], "heading": 0.0}
    s = scenario([near, far], [{"position": [4500.0, 3000.0], "speed": 0.0}])
    b = compute_bound(s)
    assert b.sequences == [[], [0]]
    assert b.bound_steps > 26 and b.lower_bound_steps > 26
    assert compute_bound(scenario([far], s.model_dump()["targets"])).bound_steps == b.bound_steps


def _random_instance(rng: np.random.Generator, n_u: int, n_t: int) -> Scenario:
    uavs = [
        {"position": [float(x), 100.0 + 250.0 * i], "heading": float(h)}
        for i, (x, h) in enumerate(
            zip(rng.uniform(0, 6000, n_u), rng.uniform(-3, 3, n_u), strict=True)
        )
    ]
    targets = [
        {
            "position": [float(p[0]), float(p[1])],
            "speed": float(v),
            "heading": float(h),
            "appears_at": int(a),
        }
        for p, v, h, a in zip(
            rng.uniform(500, 11500, (n_t, 2)),
            rng.choice([0.0, 5.0, 12.0], n_t),
            rng.uniform(-3, 3, n_t),
            rng.choice([0, 0, 20], n_t),
            strict=True,
        )
    ]
    return scenario(uavs, targets)


@pytest.mark.parametrize("seed", range(6))
def test_branch_and_bound_matches_brute_force_on_tiny_instances(seed: int) -> None:
    rng = np.random.default_rng(seed)
    s = _random_instance(rng, int(rng.integers(1, 4)), int(rng.integers(2, 5)))
    model = LegModel(s)
    exact = solve_routing(model)
    assert exact.optimal
    assert exact.steps == brute_force_routing(model)
    assert relaxation(model) <= exact.steps
    assert lower_bound(s)[0] <= exact.steps


@pytest.mark.parametrize("seed", range(4))
def test_adding_a_uav_never_increases_and_adding_a_target_never_decreases(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    s = _random_instance(rng, 3, 4)
    data = s.model_dump()
    base = compute_bound(s)
    fewer_uavs = compute_bound(Scenario.model_validate({**data, "uavs": data["uavs"][:2]}))
    fewer_targets = compute_bound(Scenario.model_validate({**data, "targets": data["targets"][:3]}))
    for smaller in (fewer_uavs, fewer_targets):
        assert base.bound_steps is not None and smaller.bound_steps is not None
    assert base.bound_steps <= fewer_uavs.bound_steps  # type: ignore[operator]
    assert base.lower_bound_steps <= fewer_uavs.lower_bound_steps  # type: ignore[operator]
    assert fewer_targets.bound_steps <= base.bound_steps  # type: ignore[operator]
    assert fewer_targets.lower_bound_steps <= base.lower_bound_steps  # type: ignore[operator]


@pytest.mark.parametrize("family", ["edge-zones", "few-uavs", "sides-short-radio"])
def test_lower_bound_relaxation_and_reference_are_ordered(family: str) -> None:
    b = compute_bound(generate(family, 0))
    assert b.lower_bound_steps is not None and b.relaxation_steps is not None
    assert b.lower_bound_steps <= b.relaxation_steps <= b.bound_steps  # type: ignore[operator]
    assert all(t is not None for t in b.target_steps)
    assert sorted(j for seq in b.sequences for j in seq) == list(range(len(b.target_steps)))


def test_no_simulated_mission_beats_the_lower_bound() -> None:
    from crsaet.sim.engine import Mission
    from crsaet.sim.methods import get_method

    s = resolve("multi-entry")
    lb = compute_bound(s).lower_bound_steps
    for seed in (0, 1):
        res = Mission(s, get_method("crs-aet+"), seed, record=False, max_steps=80).run()
        assert res.found_all and lb is not None
        assert min(x for x in res.detection_steps if x is not None) >= 1
        assert res.steps_to_all is not None and res.steps_to_all >= lb


def test_paper_references_agree_with_the_hand_written_ones() -> None:
    # SPEC section 9 wrote 34, 40 and 53 (straight flight of the fastest UAV, + 1 step to
    # confirm); with reports one reading confirms, so the entry step is the confirmation
    got = {
        n: compute_bound(resolve(n)).bound_steps for n in ("prediction", "scenario1", "scenario3")
    }
    assert got == {"prediction": 33, "scenario1": 39, "scenario3": 53}


def test_cli_json_is_strict_and_names_its_claim() -> None:
    r = subprocess.run(
        [sys.executable, "-m", "crsaet.cli", "bound", "scenario2", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout, parse_constant=lambda c: pytest.fail(f"not strict JSON: {c}"))
    assert r.stdout.startswith('{"bound_steps": 40,')
    assert out["bound_steps"] == 40 and out["is_lower_bound"] is False
    assert out["lower_bound_steps"] <= out["relaxation_steps"] <= out["bound_steps"]
    assert "no-fly zones" in out["assumptions"]
