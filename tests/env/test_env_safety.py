"""Both guards on learned actions (crsaet.env.safety): random and straight-flying agents in a
crowded fleet come within D_safe / 2 of each other without the guard and never with it
(measured on the engine's continuous paths), every intervention is reported in info and
priced by the reward, and a method's own guarded commands pass with the planner's
commitments untouched."""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
import pytest

from crsaet.config import Scenario, scenario_from_dict
from crsaet.env import ENV_ID, parallel_env
from crsaet.env.policies import MethodPolicy, RandomPolicy
from crsaet.planning.safety import Kinematics
from crsaet.planning.separation import SeparationGuard, initial_directions
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method
from crsaet.world import world as world_module

D_SAFE = 100.0
SIZE = 3000.0


def crowd(n: int = 6, radius: float = 700.0, loss: float = 0.0, steps: int = 40) -> Scenario:
    """``n`` UAVs on a ring of ``radius`` around the centre, every one heading at it.

    The one target sits still in a corner behind a weak sensor, so nothing ends the episode
    early and nothing but the guard keeps the UAVs apart.
    """
    c = SIZE / 2
    uavs = []
    for k in range(n):
        a = 2.0 * math.pi * k / n
        uavs.append(
            {
                "position": [c + radius * math.cos(a), c + radius * math.sin(a)],
                "heading": math.remainder(a + math.pi, 2.0 * math.pi),
            }
        )
    return scenario_from_dict(
        {
            "name": "crowd",
            "max_steps": steps,
            "area": {"size": [SIZE, SIZE], "cells": [50, 50]},
            "uavs": uavs,
            "targets": [{"position": [200.0, 200.0], "speed": 0.0}],
            "comms": {"loss_rate": loss},
            "uav": {"detection_prob": 0.51, "false_alarm_prob": 0.49},
        }
    )


def starts_separated(sc: Scenario) -> bool:
    """The guarantee's precondition: the first committed circles keep D_safe."""
    kin = Kinematics.build(sc, 16)
    g = SeparationGuard(sc, kin.model, kin.loiter, 16)
    poses = np.array([[u.position[0], u.position[1], u.heading] for u in sc.uavs])
    n = len(poses)
    d = initial_directions(kin.loiter, poses, np.ones(n, dtype=bool), g.circle, g.distance)
    cx, cy = kin.loiter.world_centers(poses[:, 0], poses[:, 1], poses[:, 2])
    c = np.stack([cx, cy], axis=-1)[d, np.arange(n)]
    gap = np.linalg.norm(c[:, None] - c[None], axis=-1) + np.eye(n) * 1e9
    return bool(gap.min() - 2.0 * g.circle - g.distance >= 0.0 and g.assumption_holds)


class Straight:
    """Every agent flies straight (the head-on case)."""

    def act(self, observations: Any, env: Any) -> dict[str, Any]:
        return {a: np.zeros(1) for a in env.agents}


def episode(sc: Scenario, policy: Any, seed: int, **options: Any) -> tuple[Any, dict[str, int]]:
    """Fly one episode; the result and the info counts (checked step by step)."""
    env = parallel_env(sc, **options)
    obs, _ = env.reset(seed=seed)
    counts = {"zone": 0, "separation": 0, "unsafe": 0, "steps": 0}
    while env.agents:
        obs, rew, _, _, infos = env.step(policy.act(obs, env))
        counts["steps"] += 1
        for a, i in infos.items():
            assert i["guard_intervened"] == (i["zone_intervened"] or i["separation_intervened"])
            assert i["guard_unsafe"] == (i["zone_unsafe"] or i["separation_unsafe"])
            if i["guard_intervened"]:
                assert i["applied_turn"] != i["requested_turn"]
            else:
                assert i["applied_turn"] == pytest.approx(i["requested_turn"], abs=1e-12)
            expected = 10.0 * i["confirmed"] + i["information"] - i["zone_intervened"]
            expected -= i["separation_intervened"] + i["separation_violation"]
            expected -= 10.0 * i["zone_entry"]
            assert rew[a] == pytest.approx(expected)
            counts["zone"] += i["zone_intervened"]
            counts["separation"] += i["separation_intervened"]
            counts["unsafe"] += i["guard_unsafe"]
    return env.mission_result, counts


def test_the_crowd_meets_the_guarantee_precondition_and_paths_are_sampled_finely() -> None:
    for loss in (0.0, 0.3):
        assert starts_separated(crowd(loss=loss))
    # the engine's min_separation_m compares the paths at least every 10 m of flight
    assert crowd().step_distance / world_module.PATH_SAMPLES <= 10.0


def test_head_on_straight_flight_collides_without_the_guard_and_not_with_it() -> None:
    sc = crowd()
    free, _ = episode(sc, Straight(), 0, safety=False)
    assert free.min_separation_m < 10.0  # six UAVs meet at the centre (7.8 m samples)
    guarded, counts = episode(sc, Straight(), 0)
    assert guarded.min_separation_m >= D_SAFE / 2
    assert guarded.separation_interventions == counts["separation"]  # result.json agrees
    assert guarded.separation_violations == 0  # the precondition holds: D_safe itself
    assert counts["separation"] >= 6 and counts["unsafe"] == 0 and counts["zone"] == 0


@pytest.mark.parametrize("loss", [0.0, 0.3])
def test_random_turns_come_within_half_d_safe_without_the_guard_and_never_with_it(
    loss: float,
) -> None:
    sc = crowd(loss=loss)
    free_min, guarded_min, interventions = [], [], 0
    for seed in range(4):
        free, _ = episode(sc, RandomPolicy(seed), seed, safety=False)
        free_min.append(free.min_separation_m)
        guarded, counts = episode(sc, RandomPolicy(seed), seed)
        guarded_min.append(guarded.min_separation_m)
        interventions += counts["separation"]
        assert counts["unsafe"] == 0 and guarded.nfz_entries == 0
        assert guarded.separation_violations == 0
    assert min(free_min) < D_SAFE / 2  # the crowd is crowded enough
    assert min(guarded_min) >= D_SAFE / 2
    assert interventions > 0


def test_the_gymnasium_env_reports_the_interventions_as_fleet_arrays() -> None:
    env = gymnasium.make(ENV_ID, scenario=crowd(steps=12), reward={"give_way": 3.0})
    env.action_space.seed(5)
    env.reset(seed=5)
    gave_way = 0
    for _ in range(12):
        _, reward, term, trunc, info = env.step(np.zeros(6))
        assert info["separation_intervened"].shape == (6,)
        r = (
            10.0 * info["confirmed"]
            + info["information"]
            - info["zone_intervened"]
            - 3.0 * info["separation_intervened"]
            - info["separation_violation"]
        )
        assert reward == pytest.approx(float(r.sum()))
        gave_way += int(info["separation_intervened"].sum())
        if term or trunc:
            break
    assert gave_way > 0
    assert env.unwrapped.mission_result.min_separation_m >= D_SAFE  # type: ignore[attr-defined]


def test_the_layer_guards_with_the_planners_separation_guard() -> None:
    env = parallel_env("scenario1", method="sweep", max_steps=5)
    env.reset(seed=0)
    first = getattr(env.core.live.stages.planner, "separation", None)
    assert isinstance(first, SeparationGuard)
    assert env.core.safety.separation is first  # one committed state, not a copy
    env.reset(seed=1)  # a new mission: the layer follows its planner
    second = getattr(env.core.live.stages.planner, "separation", None)
    assert second is not first and env.core.safety.separation is second


@pytest.mark.parametrize(
    ("scenario", "method"),
    [("scenario1", "crs-aet+"), ("scenario3", "greedy"), ("scenario2", "sweep")],
)
def test_guarding_a_methods_guarded_commands_changes_neither_them_nor_the_commitments(
    scenario: str, method: str
) -> None:
    fast = {"planner": {"pso": {"particles": 8, "iterations": 6}}} if method == "crs-aet+" else None
    env = parallel_env(scenario, method=method, method_overrides=fast, max_steps=40)
    policy = MethodPolicy(method, fast)
    obs, _ = env.reset(seed=2)
    policy.reset(env)
    core = env.core
    gave_way = 0
    while env.agents:
        actions = policy.act(obs, env)
        decision = core.pending
        assert decision is not None
        committed = core.safety.separation.direction
        assert committed is not None
        committed = committed.copy()
        know = core.know
        assert know is not None
        act = know.active
        # guard the method's commands from the step's opening state, as for any agent
        out = core.safety.apply(know, np.where(act, decision.plan.commands, 0.0))
        assert not out.adopted and not out.intervened.any()
        assert np.array_equal(out.commands[act], decision.plan.commands[act])
        after = core.safety.separation.direction
        assert after is not None and np.array_equal(after, committed)
        assert decision.plan.gave_way is not None
        gave_way += int(decision.plan.gave_way.sum())
        obs, *_ = env.step(actions)
    if method != "sweep":
        assert gave_way > 0  # the planners gave way: the check is not vacuous


def test_a_decision_that_is_not_flown_leaves_no_commitment_behind() -> None:
    """Random agents fly the same episode whether or not a method decided beforehand."""

    def rollout(decide: bool) -> tuple[list[float], float]:
        env = parallel_env(crowd(steps=25), method="sweep")
        method, agent = MethodPolicy("sweep"), RandomPolicy(3)
        obs, _ = env.reset(seed=3)
        method.reset(env)
        applied: list[float] = []
        while env.agents:
            if decide:
                method.act(obs, env)
            obs, _, _, _, infos = env.step(agent.act(obs, env))
            applied += [i["applied_turn"] for i in infos.values()]
        return applied, env.mission_result.min_separation_m

    plain, with_decisions = rollout(False), rollout(True)
    assert plain == with_decisions and plain[1] >= D_SAFE / 2


def test_episodes_replay_after_reset() -> None:
    env = parallel_env(crowd(loss=0.3, steps=20))

    def rollout() -> list[tuple[float, bool]]:
        policy = RandomPolicy(1)
        obs, _ = env.reset(seed=7)
        out = []
        while env.agents:
            obs, _, _, _, infos = env.step(policy.act(obs, env))
            out += [(i["applied_turn"], i["separation_intervened"]) for i in infos.values()]
        return out

    first, second = rollout(), rollout()
    assert first == second and any(g for _, g in first)


def test_a_method_without_the_guarantee_is_guarded_like_an_agent() -> None:
    """With ``planner.separation_guard`` off the planner has no guard to share: the layer
    guards the method's commands with its own."""
    off = {"planner": {"safety": {"separation_guard": False}}}
    sc = crowd()
    unguarded = Mission(sc, get_method("greedy", off), 0, record=False).run()
    sep = unguarded.min_separation_m
    assert sep is not None and sep < D_SAFE / 2  # greedy alone collides in the crowd
    env = parallel_env(sc, method="greedy", method_overrides=off)
    policy = MethodPolicy("greedy", off)
    obs, _ = env.reset(seed=0)
    policy.reset(env)
    assert not env.core.safety.shared
    while env.agents:
        obs, *_ = env.step(policy.act(obs, env))
    res = env.mission_result
    assert res.min_separation_m >= D_SAFE and res.separation_interventions > 0
    assert res.separation_unsafe_steps == 0


def two_uavs(first: tuple[float, float, float], second: tuple[float, float, float]) -> Scenario:
    """scenario1 (its zones) flown by two UAVs from the given poses (x, y, heading)."""
    from crsaet.scenarios import resolve

    d = resolve("scenario1").model_dump()
    d["method"] = None
    d["uavs"] = [dict(position=p[:2], heading=p[2]) for p in (first, second)]
    return Scenario.model_validate(d)


@pytest.mark.parametrize("rule", ["zone", "separation"])
def test_the_agents_own_command_as_the_last_resort_is_unsafe_not_replaced(rule: str) -> None:
    """Where no command passes a rule, the last resort may be the agent's own command: it is
    flown and flagged unsafe, and it is not an intervention (no flag, no penalty)."""
    if rule == "zone":  # UAV 1 starts 5 m outside a zone's R_w = 300 m, heading at its centre
        sc = two_uavs((1600.0, 3695.0, math.pi / 2), (3000.0, 100.0, math.pi / 2))
    else:  # head-on, 105 m apart: no plan keeps D_safe
        sc = two_uavs((3000.0, 3000.0, 0.0), (3105.0, 3000.0, math.pi))
    env = parallel_env(sc, max_steps=3)
    env.reset(seed=0)
    mt = env.core.max_turn  # the last resort here: a full-rate right turn, a candidate
    _, rewards, _, _, infos = env.step({"uav_1": np.array([-mt]), "uav_2": np.zeros(1)})
    info = infos["uav_1"]
    assert info["applied_turn"] == info["requested_turn"] == -mt
    assert info[f"{rule}_unsafe"] and not info["guard_intervened"]
    w = env.core.config.reward
    expected = w.information * info["information"] - w.zone_entry * info["zone_entry"]
    expected -= w.separation * info["separation_violation"]
    assert rewards["uav_1"] == pytest.approx(expected + w.confirm * info["confirmed"])
