"""A random-policy rollout of the PettingZoo env (one agent per UAV).

python examples/env_random_rollout.py [scenario] [seed]
"""

from __future__ import annotations

import sys

from crsaet.env import parallel_env
from crsaet.env.policies import RandomPolicy

scenario = sys.argv[1] if len(sys.argv) > 1 else "scenario1"
seed = int(sys.argv[2]) if len(sys.argv) > 2 else 0

env = parallel_env(scenario)
policy = RandomPolicy(seed=seed)
obs, infos = env.reset(seed=seed)
total = 0.0
interventions = 0
while env.agents:
    obs, rewards, terminations, truncations, infos = env.step(policy.act(obs, env))
    total += sum(rewards.values())
    interventions += sum(i["guard_intervened"] for i in infos.values())

res = env.mission_result
print(
    f"{scenario} seed {seed}: {res.steps} steps, found {sum(res.detected_curve[-1:])}"
    f"/{len(res.detection_steps)} targets, detection steps {res.detection_steps}"
)
print(
    f"team return {total:.1f}, guard interventions {interventions}, "
    f"zone entries {res.nfz_entries}, coverage {res.coverage_final:.1%}"
)
