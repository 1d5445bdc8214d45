"""Where a step's time goes at scale: cProfile of a few mission steps on a generated scenario.

The scenarios of ``crsaet bench scale`` (UAVs along the south edge, 8 m/s targets)::

    python benchmarks/profile_scale.py --uavs 50 --cells 1000 --steps 3
    python benchmarks/profile_scale.py --uavs 200 --cells 1000 --steps 3 --sort tottime

Prints each step's wall seconds, then the top functions by ``--sort`` (cumulative or
tottime). The first step includes the first touch of the maps' memory (docs/performance.md).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

from crsaet.scenarios.generate import scale_scenario
from crsaet.sim.engine import Mission, StepInfo
from crsaet.sim.methods import get_method


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--uavs", type=int, default=50)
    ap.add_argument("--cells", type=int, default=1000, help="cells per side (60 m each)")
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--method", default="crs-aet+")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sort", default="cumulative", choices=["cumulative", "tottime"])
    ap.add_argument("--top", type=int, default=30)
    args = ap.parse_args()
    scenario = scale_scenario(args.uavs, args.cells, seed=args.seed)
    mission = Mission(
        scenario, get_method(args.method), args.seed, record=False, max_steps=args.steps
    )
    last = [time.perf_counter()]

    def on_step(info: StepInfo) -> None:
        now = time.perf_counter()
        print(f"step {info.step}: {now - last[0]:.2f} s")
        last[0] = now

    profile = cProfile.Profile()
    profile.enable()
    mission.run(on_step)
    profile.disable()
    pstats.Stats(profile).sort_stats(args.sort).print_stats(args.top)


if __name__ == "__main__":
    main()
