"""Where an env step's CPU time goes: per-part ``time.process_time`` or ``cProfile``.

Random actions on ``parallel_env(scenario)``, resets included, after untimed warm-up steps::

    python benchmarks/profile_env.py                      # scenario1 (7 UAVs, 10^4 cells)
    python benchmarks/profile_env.py --size 4x40x40 --steps 3000
    python benchmarks/profile_env.py --cprofile           # cProfile, top functions

The parts are timed by wrapping the functions named in :data:`PARTS` (nested parts are
included in their parents: ``advance (all)`` holds sensing, fusion, ...).
"""

from __future__ import annotations

import argparse
import collections
import cProfile
import importlib
import pstats
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from crsaet.bench import ENV_SIZES, env_scenario
from crsaet.env import parallel_env
from crsaet.scenarios import resolve

PARTS: list[tuple[str, str, str]] = [
    ("crsaet.env.parallel:ParallelSearchEnv", "step", "env.step (all)"),
    ("crsaet.env.safety:SafetyLayer", "apply", "safety layer"),
    ("crsaet.sim.engine:Mission", "advance", "advance (all)"),
    ("crsaet.world.world:World", "move_uavs", "UAV flight, zone check"),
    ("crsaet.world.world:World", "move_targets", "target motion"),
    ("crsaet.world.world", "observe", "sensing"),
    ("crsaet.world.world", "sense", "sensing"),
    ("crsaet.belief.comms:Exchange", "deliver", "exchange"),
    ("crsaet.sim.engine", "delivery_matrix", "exchange"),
    ("crsaet.belief.maps:BeliefMaps", "fuse", "fusion"),
    ("crsaet.sim.kernels", "fuse", "fusion"),
    ("crsaet.sim.kernels", "fuse_sensed", "fusion"),
    ("crsaet.sim.engine:Mission", "_detection_check", "detection check"),
    ("crsaet.sim.engine", "separation_stats", "separation metric"),
    ("crsaet.sim.kernels", "separation_stats", "separation metric"),
    ("crsaet.sim.engine:Mission", "start_step", "start_step"),
    ("crsaet.env.core:SearchCore", "_record", "reward terms"),
    ("crsaet.env.core:SearchCore", "observations", "observations"),
]
"""(module[:class], attribute, label) of the timed functions; those the code at hand does
not have are skipped (so the script also profiles earlier versions)."""


def owner(spec: str) -> Any:
    module, _, cls = spec.partition(":")
    try:
        mod = importlib.import_module(module)
    except ImportError:
        return None
    return getattr(mod, cls, None) if cls else mod


def timed(totals: collections.Counter[str]) -> None:
    clock = time.process_time
    for spec, name, label in PARTS:
        obj = owner(spec)
        f = getattr(obj, name, None)
        if f is None:
            continue

        def g(*a: Any, _f: Callable[..., Any] = f, _label: str = label, **k: Any) -> Any:
            t = clock()
            r = _f(*a, **k)
            totals[_label] += clock() - t
            return r

        setattr(obj, name, g)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="7x1e4", choices=sorted(ENV_SIZES))
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--cprofile", action="store_true")
    args = ap.parse_args()
    spec = ENV_SIZES[args.size][0]
    sc = resolve(spec) if isinstance(spec, str) else env_scenario(*spec)
    totals: collections.Counter[str] = collections.Counter()
    if not args.cprofile:
        timed(totals)
    env = parallel_env(sc)
    rng = np.random.default_rng(0)
    mt = env.core.max_turn
    episodes = 0

    def run(n: int) -> None:
        nonlocal episodes
        done = 0
        while done < n:
            env.reset(seed=episodes)
            episodes += 1
            while env.agents and done < n:
                env.step({a: rng.uniform(-mt, mt, 1) for a in env.agents})
                done += 1

    run(args.warmup)
    totals.clear()
    n = args.steps
    if args.cprofile:
        prof = cProfile.Profile()
        prof.enable()
        run(n)
        prof.disable()
        stats = pstats.Stats(prof)
        stats.sort_stats("cumulative").print_stats(40)
        stats.sort_stats("tottime").print_stats(30)
        return
    t = time.process_time()
    run(n)
    total = time.process_time() - t
    for label, v in sorted(totals.items(), key=lambda kv: -kv[1]):
        print(f"{label:24s} {v / n * 1e6:7.0f} us")
    print(f"{'total per step':24s} {total / n * 1e6:7.0f} us ({n / total:.0f} steps per CPU s)")


if __name__ == "__main__":
    main()
