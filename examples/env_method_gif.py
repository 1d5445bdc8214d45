"""A built-in method drives the env; the episode is written as a GIF.

    python examples/env_method_gif.py [method] [scenario] [seed] [out.gif]

The detection steps printed are those of ``crsaet run <scenario> --method <method> --seed
<seed>``: the policy flies the same mission.
"""

from __future__ import annotations

import sys

from matplotlib.animation import PillowWriter
from matplotlib.figure import Figure

from crsaet.env import parallel_env
from crsaet.env.policies import MethodPolicy

method = sys.argv[1] if len(sys.argv) > 1 else "crs-aet+"
scenario = sys.argv[2] if len(sys.argv) > 2 else "scenario1"
seed = int(sys.argv[3]) if len(sys.argv) > 3 else 0
out = sys.argv[4] if len(sys.argv) > 4 else f"{scenario}-{method}-{seed}.gif"

env = parallel_env(scenario, method=method, render_mode="rgb_array")
policy = MethodPolicy(method)
obs, _ = env.reset(seed=seed)
policy.reset(env)
frames = [env.render()]
while env.agents:
    obs, *_ = env.step(policy.act(obs, env))
    frames.append(env.render())
env.close()

fig = Figure(figsize=(frames[0].shape[1] / 80, frames[0].shape[0] / 80), dpi=80)
ax = fig.add_axes((0, 0, 1, 1))
ax.set_axis_off()
image = ax.imshow(frames[0])
writer = PillowWriter(fps=env.metadata["render_fps"])
with writer.saving(fig, out, dpi=80):
    for f in frames:
        image.set_data(f)
        writer.grab_frame()

res = env.mission_result
print(
    f"{method} on {scenario}, seed {seed}: steps to all {res.steps_to_all}, "
    f"detection steps {res.detection_steps}; {len(frames)} frames -> {out}"
)
