"""Timings of the UAV step model and of the exact Dubins solver.

Run with ``python benchmarks/bench_step_model.py``. Prints microseconds per element for
``StepModel.advance`` on 420 poses (about 20 particles x 7 UAVs x P = 3, the planner's batch),
``StepModel.rollout`` over a 3-step horizon, the exact step, and ``shortest_length`` on
1000 random pose pairs.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from crsaet.geometry.dubins import shortest_length
from crsaet.world.uav import StepModel


def per_call(fn: Callable[[], object], min_time: float = 0.5) -> float:
    """Best mean wall time [s] of one call over five rounds of at least ``min_time / 5`` s."""
    fn()
    best = math.inf
    for _ in range(5):
        n, start = 0, time.perf_counter()
        while True:
            fn()
            n += 1
            elapsed = time.perf_counter() - start
            if elapsed >= min_time / 5:
                break
        best = min(best, elapsed / n)
    return best


def main() -> None:
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    model = StepModel(step_distance=125.0, min_turn_radius=80.0, max_turn=math.pi / 4)
    build = time.perf_counter() - start

    n = 420
    poses = np.column_stack([rng.uniform(0, 6000, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    dpsi = rng.uniform(-math.pi / 4, math.pi / 4, n)
    seq = rng.uniform(-math.pi / 4, math.pi / 4, (n, 3))
    q0 = np.column_stack([rng.uniform(0, 6000, (1000, 2)), rng.uniform(-np.pi, np.pi, 1000)])
    q1 = np.column_stack([rng.uniform(0, 6000, (1000, 2)), rng.uniform(-np.pi, np.pi, 1000)])

    rows = [
        ("StepModel.advance", n, per_call(lambda: model.advance(poses, dpsi))),
        ("StepModel.rollout (P=3)", 3 * n, per_call(lambda: model.rollout(poses, seq))),
        ("StepModel.paths (n=16)", n, per_call(lambda: model.paths(poses, dpsi, 16))),
        ("StepModel.exact_advance", n, per_call(lambda: model.exact_advance(poses, dpsi))),
        ("shortest_length (exact)", 1000, per_call(lambda: shortest_length(q0, q1, 80.0))),
    ]
    print(f"table build: {build * 1e3:.1f} ms, max table error {model.max_table_error():.2e} m")
    print(f"{'operation':28s} {'elements':>8s} {'us/call':>10s} {'us/element':>11s}")
    for name, count, t in rows:
        print(f"{name:28s} {count:8d} {t * 1e6:10.1f} {t * 1e6 / count:11.3f}")


if __name__ == "__main__":
    main()
