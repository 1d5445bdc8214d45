"""Train a PPO policy on a small search scenario (stable-baselines3; ``pip install
'crs-aet[train]'``), and compare its steps-to-all with the sweep and crs-aet+.

    python examples/train_ppo.py [timesteps] [out.csv]

The scenario: 2 UAVs, 2 slow targets off the UAVs' straight tracks, 2400 m x 2400 m
(40 x 40 cells), 120 steps. The
centralised env (crsaet/Search-v0) is flattened for the MLP policy. Every ``eval_every``
timesteps the policy is evaluated on seeds 1000-1009 and one CSV row written (timesteps,
mean return, fraction of episodes that found every target, mean steps to all with the
step limit for failures); the sweep, crs-aet+ and straight flight on the same seeds give
the reference lines.
"""

from __future__ import annotations

import csv
import sys

import gymnasium
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from crsaet.config import Scenario
from crsaet.env.policies import MethodPolicy
from crsaet.env.search import SearchEnv

SCENARIO = Scenario.model_validate(
    {
        "name": "ppo-small",
        "max_steps": 120,
        "area": {"size": [2400.0, 2400.0], "cells": [40, 40]},
        "uav": {"sensor_radius": 400.0, "comm_radius": 1500.0},
        "uavs": [
            {"position": [600.0, 100.0], "heading": 1.5707963267948966},
            {"position": [1800.0, 100.0], "heading": 1.5707963267948966},
        ],
        # off the UAVs' straight tracks (x = 600 +- 400 and 1800 +- 400): flying straight
        # never finds them
        "targets": [
            {"position": [1200.0, 1800.0], "speed": 3.0, "heading": 0.0},
            {"position": [2300.0, 900.0], "speed": 3.0, "heading": 1.5707963267948966},
        ],
    }
)
EVAL_SEEDS = range(1000, 1010)
OPTIONS = {"window": 11, "max_neighbours": 1}


def make_env(method: str | None = None) -> gymnasium.Env:  # type: ignore[type-arg]
    env: gymnasium.Env = SearchEnv(SCENARIO, method=method, **OPTIONS)  # type: ignore[type-arg]
    return gymnasium.wrappers.FlattenObservation(env)


def evaluate(act, method: str | None = None) -> tuple[float, float, float]:  # type: ignore[no-untyped-def]
    """Mean return, success rate, mean steps to all (max_steps when not all found)."""
    env = make_env(method)
    rets, found, steps = [], [], []
    for seed in EVAL_SEEDS:
        obs, _ = env.reset(seed=seed)
        if isinstance(act, MethodPolicy):
            act.reset(env)
        done, ret = False, 0.0
        while not done:
            a = act.act(obs, env) if isinstance(act, MethodPolicy) else act(obs)
            obs, r, term, trunc, _ = env.step(a)
            ret += r
            done = term or trunc
        res = env.unwrapped.mission_result  # type: ignore[attr-defined]
        rets.append(ret)
        found.append(res.found_all)
        steps.append(res.steps_to_all if res.found_all else SCENARIO.max_steps)
    return float(np.mean(rets)), float(np.mean(found)), float(np.mean(steps))


class Evaluate(BaseCallback):
    def __init__(self, every: int, writer) -> None:  # type: ignore[no-untyped-def]
        super().__init__()
        self.every, self.writer, self.next = every, writer, 0

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next:
            self.next += self.every
            model = self.model
            ret, ok, st = evaluate(lambda o: model.predict(o, deterministic=True)[0])
            self.writer.writerow(["ppo", self.num_timesteps, f"{ret:.2f}", ok, st])
            print(f"ppo @ {self.num_timesteps}: return {ret:.1f}, found all {ok:.0%}, steps {st}")
        return True


if __name__ == "__main__":
    timesteps = int(sys.argv[1]) if len(sys.argv) > 1 else 20_000
    out = sys.argv[2] if len(sys.argv) > 2 else "ppo_learning_curve.csv"
    with open(out, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["policy", "timesteps", "mean_return", "found_all_rate", "mean_steps"])
        for name in ("sweep", "crs-aet+"):
            ret, ok, st = evaluate(MethodPolicy(name), method=name)
            writer.writerow([name, 0, f"{ret:.2f}", ok, st])
            print(f"{name}: return {ret:.1f}, found all {ok:.0%}, steps {st}")
        ret, ok, st = evaluate(lambda o: np.zeros(2))
        writer.writerow(["straight", 0, f"{ret:.2f}", ok, st])
        print(f"straight: return {ret:.1f}, found all {ok:.0%}, steps {st}")
        model = PPO("MlpPolicy", make_env(), n_steps=512, batch_size=128, seed=0, verbose=0)
        model.learn(timesteps, callback=Evaluate(max(timesteps // 10, 512), writer))
