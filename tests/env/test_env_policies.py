"""A method driving the env as a policy flies the very mission ``crsaet run`` flies."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import pytest

from crsaet.config import Scenario, scenario_from_dict
from crsaet.env import ENV_ID, parallel_env
from crsaet.env.policies import MethodPolicy, RandomPolicy
from crsaet.errors import MethodError
from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method

FAST = {"planner": {"pso": {"particles": 8, "iterations": 6}}}


def overrides(method: str) -> dict[str, Any] | None:
    return FAST if get_method(method).planner.kind == "dcrto" else None


def run_reference(scenario: str | Scenario, method: str, seed: int, max_steps: int) -> Any:
    m = get_method(method, overrides(method))
    sc = resolve(scenario) if isinstance(scenario, str) else scenario
    return Mission(sc, m, seed, record=False, max_steps=max_steps).run()


def with_message_loss(scenario: str, loss: float) -> Scenario:
    data = resolve(scenario).model_dump(mode="json")
    return scenario_from_dict({**data, "comms": {**data["comms"], "loss_rate": loss}})


@pytest.mark.parametrize(
    ("scenario", "method", "seed"),
    [
        ("scenario1", "sweep", 0),
        ("scenario1", "sweep", 3),
        ("scenario2", "greedy", 1),
        ("scenario1", "crs-aet+", 0),
        ("scenario3", "crs-aet+", 2),
        ("scenario2", "dhba", 0),
        ("scenario2", "crs-aet-escape+", 1),  # the default: escape-field advection too
    ],
)
def test_method_policy_in_the_parallel_env_matches_crsaet_run(
    scenario: str, method: str, seed: int
) -> None:
    max_steps = 80
    ref = run_reference(scenario, method, seed, max_steps)
    env = parallel_env(
        scenario, method=method, method_overrides=overrides(method), max_steps=max_steps
    )
    policy = MethodPolicy(method, overrides(method))
    obs, _ = env.reset(seed=seed)
    policy.reset(env)
    steps = 0
    while env.agents:
        obs, _, _, _, _ = env.step(policy.act(obs, env))
        steps += 1
    res = env.mission_result
    assert steps == ref.steps
    assert res.steps_to_all == ref.steps_to_all
    assert res.detection_steps == ref.detection_steps
    assert res.deterministic_dict() == ref.deterministic_dict()


@pytest.mark.parametrize(
    ("scenario", "method", "seed"),
    [("scenario1", "crs-aet+", 1), ("scenario3", "greedy", 0), ("scenario2", "sweep", 2)],
)
def test_method_policy_matches_crsaet_run_under_message_loss(
    scenario: str, method: str, seed: int
) -> None:
    """Lost plan messages are drawn from the planner's stream once, as in ``crsaet run``."""
    sc = with_message_loss(scenario, 0.3)
    ref = run_reference(sc, method, seed, 60)
    assert ref.separation_interventions > 0  # lost plans made UAVs keep their circles
    env = parallel_env(sc, method=method, method_overrides=overrides(method), max_steps=60)
    policy = MethodPolicy(method, overrides(method))
    obs, _ = env.reset(seed=seed)
    policy.reset(env)
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs, env))
        assert not any(i["guard_intervened"] for i in infos.values())
    assert env.mission_result.deterministic_dict() == ref.deterministic_dict()


@pytest.mark.parametrize(("method", "seed"), [("sweep", 1), ("crs-aet+", 1)])
def test_method_policy_in_the_gymnasium_env_matches_crsaet_run(method: str, seed: int) -> None:
    ref = run_reference("scenario1", method, seed, 60)
    env = gymnasium.make(
        ENV_ID,
        scenario="scenario1",
        method=method,
        method_overrides=overrides(method),
        max_steps=60,
    )
    policy = MethodPolicy(method, overrides(method))
    obs, _ = env.reset(seed=seed)
    policy.reset(env)
    done = False
    while not done:
        obs, _, term, trunc, _ = env.step(policy.act(obs, env))
        done = term or trunc
    res = env.unwrapped.mission_result  # type: ignore[attr-defined]
    assert res.steps_to_all == ref.steps_to_all
    assert res.detection_steps == ref.detection_steps
    assert res.coverage_curve == ref.coverage_curve


def test_method_policy_refuses_an_env_with_another_belief_pipeline() -> None:
    env = parallel_env("scenario1", max_steps=5)  # no prediction
    env.reset(seed=0)
    with pytest.raises(MethodError, match="method='crs-aet\\+'"):
        MethodPolicy("crs-aet+").reset(env)


def test_random_policy_is_reproducible() -> None:
    def rollout() -> list[float]:
        env = parallel_env("scenario1", max_steps=15)
        policy = RandomPolicy(seed=4)
        obs, _ = env.reset(seed=2)
        out = []
        while env.agents:
            obs, rew, _, _, _ = env.step(policy.act(obs, env))
            out.append(sum(rew.values()))
        return out

    a, b = rollout(), rollout()
    assert a == b and len(a) == 15 and np.std(a) > 0
