"""Env throughput of two source trees, alternated: is a change faster, on a noisy machine?

Each run is a fresh process with ``PYTHONPATH`` pointing at one tree's ``src``; runs of the
two trees alternate, so slow minutes of the machine fall on both. A run warms up on
``--warmup`` untimed steps (an env of its own), then times ``--steps`` random-action steps
of ``crsaet.bench.bench_env`` on the size given, the same actions in both trees::

    git worktree add /tmp/before <commit>
    python benchmarks/ab_env.py /tmp/before . --size 4x40x40 --runs 4

Prints steps per CPU second and steps/s without resets for every run, then each tree's
median and range.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

RUN = """
import inspect, sys
from crsaet.bench import ENV_SIZES, bench_env, env_scenario
from crsaet.scenarios import resolve
spec = ENV_SIZES[sys.argv[1]][0]
sc = resolve(spec) if isinstance(spec, str) else env_scenario(*spec)
steps, warmup = int(sys.argv[2]), int(sys.argv[3])
# the same workload in every tree: a warm-up on an env of its own, then no warm-up of
# bench_env's own (trees that have one), so the timed actions are the same stream
own = {"warmup": 0} if "warmup" in inspect.signature(bench_env).parameters else {}
if warmup:
    bench_env(sc, warmup, seed=10_000, **own)
r = bench_env(sc, steps, **own)
print(r["steps_per_cpu_s"], r["steps_per_s_without_resets"])
"""


def run(tree: Path, size: str, steps: int, warmup: int) -> tuple[float, float]:
    env = {**os.environ, "PYTHONPATH": str(tree.resolve() / "src")}
    out = subprocess.run(
        [sys.executable, "-c", RUN, size, str(steps), str(warmup)],
        capture_output=True, text=True, env=env, check=True,
    )  # fmt: skip
    cpu, no_resets = map(float, out.stdout.split()[-2:])
    return cpu, no_resets


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path, help="the tree before (its src/ is imported)")
    ap.add_argument("after", type=Path, help="the tree after")
    ap.add_argument("--size", default="4x40x40", help="a size of crsaet bench env")
    ap.add_argument("--runs", type=int, default=4, help="runs of each tree")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--warmup", type=int, default=300)
    args = ap.parse_args()
    if args.runs < 1 or args.steps < 1 or args.warmup < 0:
        ap.error("--runs and --steps must be at least 1, --warmup at least 0")
    for tree in (args.before, args.after):
        if not (tree / "src" / "crsaet").is_dir():
            ap.error(f"{tree}: no src/crsaet in it; give a checkout of the project")
    got: dict[str, list[float]] = {"before": [], "after": []}
    for _ in range(args.runs):
        for name in ("before", "after"):
            cpu, fast = run(getattr(args, name), args.size, args.steps, args.warmup)
            got[name].append(cpu)
            print(f"{name:6s} {cpu:7.0f} steps per CPU s  {fast:7.0f} steps/s without resets")
    for name, v in got.items():
        print(f"{name}: median {statistics.median(v):.0f} ({min(v):.0f}-{max(v):.0f})")


if __name__ == "__main__":
    main()
