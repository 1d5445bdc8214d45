"""Several Search-v0 envs stepped together with gymnasium.vector (random actions).

    python examples/env_vector.py [n_envs] [steps]

SyncVectorEnv steps the copies in this process; AsyncVectorEnv (``--async``) runs each in
its own process. Finished episodes reset automatically.
"""

from __future__ import annotations

import sys
import time

import gymnasium
import numpy as np

import crsaet.env  # noqa: F401 - registers crsaet/Search-v0

args = [a for a in sys.argv[1:] if not a.startswith("--")]
n_envs = int(args[0]) if args else 4
steps = int(args[1]) if len(args) > 1 else 200
make = gymnasium.vector.AsyncVectorEnv if "--async" in sys.argv else gymnasium.vector.SyncVectorEnv

if __name__ == "__main__":
    envs = make([lambda: gymnasium.make("crsaet/Search-v0", scenario="scenario1")] * n_envs)
    envs.action_space.seed(0)
    obs, infos = envs.reset(seed=list(range(n_envs)))
    returns = np.zeros(n_envs)
    finished: list[float] = []
    t0 = time.perf_counter()
    for _ in range(steps):
        obs, reward, term, trunc, infos = envs.step(envs.action_space.sample())
        returns += reward
        for i in np.flatnonzero(term | trunc):
            finished.append(float(returns[i]))
            returns[i] = 0.0
    wall = time.perf_counter() - t0
    envs.close()
    print(
        f"{n_envs} envs x {steps} steps: {n_envs * steps / wall:.0f} env steps/s, "
        f"belief windows {obs['belief'].shape}, {len(finished)} episodes finished"
    )
