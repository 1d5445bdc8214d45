"""Train PPO on randomised layouts and compare it with the sweep and crs-aet+ on unseen ones
(stable-baselines3; ``pip install 'crs-aet[train]'``).

    python examples/train_ppo.py [timesteps] [--seeds 0 1 2] [--out curve.csv] [--figure f.png]

Every layout has the same shape: 2 UAVs entering from the south edge, 2 targets at 3 m/s,
2400 m x 2400 m (40 x 40 cells), 120 steps; :func:`layout` draws the UAVs' start abscissae
and the targets' start positions and headings from a seeded numpy Generator. Training
(:class:`RandomLayouts`) draws a new layout and episode seed at every reset, from layout
seeds below ``EVAL_BASE``; evaluation uses the held-out layouts ``EVAL_BASE + i``, each run
once with episode seed ``EVAL_BASE + i``, the same for PPO, the sweep, crs-aet+ and straight
flight. Every ``--eval-every`` timesteps the deterministic policy is evaluated and one CSV
row written (policy, training seed, timesteps, mean return, fraction of episodes that found
every target, mean steps to all with the step limit for failures).
"""

from __future__ import annotations

import argparse
import csv
import functools
import math
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback

from crsaet.config import Scenario
from crsaet.env.policies import MethodPolicy
from crsaet.env.search import SearchEnv

SIZE, MAX_STEPS, SENSOR, SEPARATION = 2400.0, 120, 400.0, 600.0
OPTIONS: dict[str, Any] = {"window": 11, "max_neighbours": 1}
EVAL_BASE = 1_000_000
"""Training layout seeds lie in [0, EVAL_BASE), held-out ones from EVAL_BASE up."""
FIELDS = ["policy", "train_seed", "timesteps", "mean_return", "found_all_rate", "mean_steps"]
Act = Callable[[Any, gymnasium.Env[Any, Any]], Any]


def layout(seed: int) -> Scenario:
    """A random layout: UAV abscissae on the south edge >= 600 m apart, heading north;
    targets anywhere at least R_s + 200 m from every UAV start, with uniform headings."""
    rng = np.random.default_rng(seed)
    while True:
        xs = np.sort(rng.uniform(200.0, SIZE - 200.0, 2))
        if xs[1] - xs[0] >= SEPARATION:
            break
    uavs = [{"position": [float(x), 100.0], "heading": math.pi / 2} for x in xs]
    targets: list[dict[str, Any]] = []
    while len(targets) < 2:
        p = rng.uniform(100.0, SIZE - 100.0, 2)
        if np.min(np.hypot(xs - p[0], 100.0 - p[1])) >= SENSOR + 200.0:
            heading = float(rng.uniform(0.0, 2 * math.pi))
            targets.append({"position": p.tolist(), "speed": 3.0, "heading": heading})
    return Scenario.model_validate(
        {
            "name": f"ppo-layout-{seed}",
            "max_steps": MAX_STEPS,
            "area": {"size": [SIZE, SIZE], "cells": [40, 40]},
            "uav": {"sensor_radius": SENSOR, "comm_radius": 1500.0},
            "uavs": uavs,
            "targets": targets,
        }
    )


def make_env(scenario: Scenario, method: str | None = None) -> gymnasium.Env[Any, Any]:
    """The real centralised env on ``scenario``, flattened for the MLP policy."""
    return gymnasium.wrappers.FlattenObservation(SearchEnv(scenario, method=method, **OPTIONS))


class RandomLayouts(gymnasium.Env[Any, Any]):
    """SearchEnv on a new training layout at every reset (the spaces never change)."""

    def __init__(self) -> None:
        self.env = make_env(layout(0))
        self.observation_space = self.env.observation_space
        self.action_space = self.env.action_space

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)  # a seed restarts the stream of training layouts
        layout_seed, episode_seed = (int(s) for s in self.np_random.integers(EVAL_BASE, size=2))
        self.env = make_env(layout(layout_seed))
        return self.env.reset(seed=episode_seed)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, float(reward), terminated, truncated, info


def evaluate(
    act: Act | MethodPolicy, n_layouts: int, method: str | None = None
) -> tuple[float, float, float]:
    """Mean return, found-all rate, mean steps to all (max_steps when not all found)."""
    step = act.act if isinstance(act, MethodPolicy) else act
    rets, found, steps = [], [], []
    for i in range(n_layouts):
        env = make_env(layout(EVAL_BASE + i), method)
        obs, _ = env.reset(seed=EVAL_BASE + i)
        if isinstance(act, MethodPolicy):
            act.reset(env)
        done, ret = False, 0.0
        while not done:
            obs, r, term, trunc, _ = env.step(step(obs, env))
            ret += float(r)
            done = term or trunc
        res = env.unwrapped.mission_result  # type: ignore[attr-defined]
        rets.append(ret)
        found.append(res.found_all)
        steps.append(res.steps_to_all if res.found_all else MAX_STEPS)
    return float(np.mean(rets)), float(np.mean(found)), float(np.mean(steps))


def ppo_act(model: BaseAlgorithm) -> Act:
    """The trained policy's deterministic action."""
    return lambda obs, env: model.predict(obs, deterministic=True)[0]


class Evaluate(BaseCallback):
    """Evaluates the policy every ``every`` timesteps; ``row(timesteps, *metrics)``."""

    def __init__(self, every: int, n_layouts: int, row: Callable[..., None]) -> None:
        super().__init__()
        self.every, self.n_layouts, self.row, self.next = every, n_layouts, row, every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next:
            self.next += self.every
            self.row(self.num_timesteps, *evaluate(ppo_act(self.model), self.n_layouts))
        return True


def plot(csv_path: str, png_path: str, n_layouts: int) -> None:
    """Found-all rate and mean steps against timesteps: one line per seed, references flat."""
    import matplotlib.pyplot as plt

    with open(csv_path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    seeds = sorted({r["train_seed"] for r in rows if r["policy"] == "ppo"}, key=int)
    for ax, key, label in zip(
        axes,
        ("found_all_rate", "mean_steps"),
        ("found every target", "mean steps to all"),
        strict=True,
    ):
        for s in seeds:
            pts = [(int(r["timesteps"]), float(r[key])) for r in rows if r["train_seed"] == s]
            ax.plot(*zip(*pts, strict=True), marker="o", ms=3, label=f"PPO, training seed {s}")
        refs = [r for r in rows if r["policy"] != "ppo"]
        for r, style, color in zip(
            refs, ("--", "-.", ":"), ("k", "tab:red", "tab:gray"), strict=True
        ):
            ax.axhline(float(r[key]), color=color, ls=style, lw=1.2, label=r["policy"])
        ax.set_xlabel("timesteps")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=8)
    fig.suptitle(f"PPO on random layouts, evaluated on {n_layouts} unseen layouts")
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)


def straight(obs: Any, env: gymnasium.Env[Any, Any]) -> Any:
    return np.zeros(env.action_space.shape)


if __name__ == "__main__":
    cli = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    cli.add_argument("timesteps", nargs="?", type=int, default=60_000, help="per training seed")
    cli.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="training seeds")
    cli.add_argument("--eval-every", type=int, default=6000, help="timesteps between evaluations")
    cli.add_argument("--eval-layouts", type=int, default=20, help="held-out layouts")
    cli.add_argument("--out", default="ppo_random_layouts.csv", help="learning-curve CSV")
    cli.add_argument("--figure", help="also draw the curves to this PNG")
    args = cli.parse_args()
    with open(args.out, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(FIELDS)

        def row(policy: str, seed: str, timesteps: int, ret: float, ok: float, st: float) -> None:
            writer.writerow([policy, seed, timesteps, f"{ret:.2f}", f"{ok:.3f}", f"{st:.2f}"])
            fh.flush()
            print(
                f"{policy} {seed} @ {timesteps}: return {ret:.1f}, all found {ok:.0%}, {st} steps"
            )

        for name in ("sweep", "crs-aet+"):
            row(name, "-", 0, *evaluate(MethodPolicy(name), args.eval_layouts, method=name))
        row("straight", "-", 0, *evaluate(straight, args.eval_layouts))
        for seed in args.seeds:
            model = PPO(
                "MlpPolicy", RandomLayouts(), n_steps=512, batch_size=128, seed=seed, device="cpu"
            )
            ppo_row = functools.partial(row, "ppo", str(seed))
            ppo_row(0, *evaluate(ppo_act(model), args.eval_layouts))
            model.learn(
                args.timesteps, callback=Evaluate(args.eval_every, args.eval_layouts, ppo_row)
            )
    if args.figure:
        plot(args.out, args.figure, args.eval_layouts)
