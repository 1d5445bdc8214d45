"""Env throughput next to DSSE, on 4 UAVs / drones and a 40 x 40 grid, in one run.

DSSE (the PettingZoo drone-swarm-search environment) is installed only for this script, in
a throwaway virtual environment under the system's temporary directory (created on the
first run, reused after). It is never a dependency of crs-aet. Both envs take uniformly
random actions; episodes reset when they end (DSSE: every agent done; ours: every target
found or max_steps). Both get 300 untimed warm-up steps first. Each round runs DSSE, then
ours with the guards on and off; rounds alternate, so that a slow minute of the machine
falls on both, and the ratio is reported per round and as the median over rounds. Run::

    python benchmarks/bench_env_dsse.py [steps] [--rounds 3]

The machine's load is printed with the numbers: on a shared machine both are noisy.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import venv
from pathlib import Path

from crsaet.bench import bench_env, env_scenario, load_average

DSSE_VERSION = "1.1.9"
VENV = Path(tempfile.gettempdir()) / "crsaet-bench-dsse"

DSSE_RUN = """
import json, sys, time
import numpy as np
from DSSE import DroneSwarmSearch
steps = int(sys.argv[1])
env = DroneSwarmSearch(grid_size=40, render_mode="ansi", render_grid=False,
    render_gradient=False, vector=(1, 1), timestep_limit=300, person_amount=1,
    dispersion_inc=0.05, person_initial_position=(20, 20), drone_amount=4,
    drone_speed=10, probability_of_detection=0.9, pre_render_time=0)
def run(n, first_seed):
    done = episodes = 0
    while done < n:
        env.reset(seed=first_seed + episodes)
        episodes += 1
        while env.agents and done < n:
            env.step({a: env.action_space(a).sample() for a in env.agents})
            done += 1
    return done, episodes
run(300, 10_000)  # warm-up, untimed (DSSE compiles kernels with numba on first use)
done = episodes = 0
t0, c0 = time.perf_counter(), time.process_time()
while done < steps:
    obs, info = env.reset(seed=episodes)
    episodes += 1
    while env.agents and done < steps:
        actions = {a: env.action_space(a).sample() for a in env.agents}
        obs, rew, term, trunc, info = env.step(actions)
        done += 1
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
print(json.dumps({"steps": done, "episodes": episodes, "steps_per_s": done / wall,
                  "steps_per_cpu_s": done / cpu}))
"""


def dsse_python() -> Path:
    """The throwaway environment's interpreter, with DSSE installed."""
    py = VENV / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
    if not py.exists():
        venv.EnvBuilder(system_site_packages=True, with_pip=True).create(VENV)
    probe = subprocess.run([py, "-c", "import DSSE"], capture_output=True)
    if probe.returncode != 0:
        subprocess.run([py, "-m", "pip", "install", "-q", f"dsse=={DSSE_VERSION}"], check=True)
    return py


def dsse_run(py: Path, steps: int) -> dict[str, float]:
    """One timed DSSE run in its environment's interpreter."""
    out = subprocess.run([py, "-c", DSSE_RUN, str(steps)], capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"DSSE run failed:\n{out.stderr}")
    result: dict[str, float] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("steps", nargs="?", type=int, default=3000, help="timed steps per run")
    ap.add_argument(
        "--rounds", type=int, default=3, help="rounds of DSSE then ours, alternated (1 or more)"
    )
    args = ap.parse_args(argv)
    if args.steps < 1 or args.rounds < 1:
        ap.error("steps and --rounds must be 1 or more")
    py = dsse_python()
    print(f"machine: {load_average()}")
    # DSSE has no safety layer; ours is reported with its guards (the default) and without
    kinds = (("guards on", {}), ("guards off", {"safety": False}))
    ratios: dict[str, list[float]] = {label: [] for label, _ in kinds}
    sc = env_scenario(4, 40, n_targets=1)
    for k in range(args.rounds):
        dsse = dsse_run(py, args.steps)
        print(
            f"round {k + 1}: DSSE {DSSE_VERSION}, 4 drones, 40x40: {dsse['steps_per_s']:.0f} "
            f"steps/s ({dsse['steps_per_cpu_s']:.0f} per CPU s, {dsse['episodes']} episodes)"
        )
        for label, options in kinds:
            ours = bench_env(sc, args.steps, warmup=300, options=options)  # 300 untimed
            ratio = ours["steps_per_s"] / dsse["steps_per_s"]
            ratio_cpu = ours["steps_per_cpu_s"] / dsse["steps_per_cpu_s"]
            ratios[label].append(ratio_cpu)
            print(
                f"round {k + 1}: crs-aet parallel_env, 4 UAVs, 40x40, {label}: "
                f"{ours['steps_per_s']:.0f} steps/s ({ours['steps_per_cpu_s']:.0f} per CPU s, "
                f"{ours['episodes']:.0f} episodes, reset {ours['reset_ms']:.1f} ms; "
                f"{ours['steps_per_s_without_resets']:.0f} steps/s without the resets)"
            )
            print(
                f"round {k + 1}: ratio ({label}) / DSSE: {ratio:.3f} (wall), {ratio_cpu:.3f} (CPU)"
            )
    for label, values in ratios.items():
        print(
            f"ratio crs-aet ({label}) / DSSE per CPU s over {args.rounds} rounds: median "
            f"{statistics.median(values):.3f} ({min(values):.3f}-{max(values):.3f})"
        )
    print(f"machine: {load_average()}")


if __name__ == "__main__":
    main(sys.argv[1:])
