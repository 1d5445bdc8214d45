"""Cost of building one step's planning objective (DC-RTO's Eq. 18) at scale.

Run: ``python benchmarks/bench_objective.py [UAVS CELLS ...]`` (default ``7 100 50 1000``:
7 UAVs on 100 x 100 cells and 50 UAVs on 1000 x 1000). For each case it builds the
scale-benchmark scenario (:func:`crsaet.scenarios.generate.scale_scenario`), random
per-UAV prior and uncertainty maps, and times ``DcRto.objective`` for every UAV: the
weights, the windows and the neighbour predictions of one step. It prints the median wall
and CPU time of five builds (CPU time is the steadier figure on a shared machine).
Timings are printed, never asserted.
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np

from crsaet.belief.assignment import Assignment
from crsaet.belief.knowledge import Knowledge
from crsaet.config import PlannerConfig
from crsaet.planning.dmpc import DcRto
from crsaet.planning.objective import PlanningObjective
from crsaet.planning.problem import PlanningContext
from crsaet.scenarios.generate import scale_scenario


def case(n_uavs: int, cells: int, repeat: int = 5) -> tuple[float, float]:
    """Median wall and CPU time [ms] of one objective build for the whole fleet."""
    sc = scale_scenario(n_uavs, cells)
    rng = np.random.default_rng(0)
    m = sc.grid.n_cells
    prob = rng.uniform(0.0, 1.0, (n_uavs, m))
    unc = rng.uniform(0.0, 1.0, (n_uavs, m))
    poses = np.array([[u.position[0], u.position[1], u.heading] for u in sc.uavs])
    know = Knowledge(
        step=0,
        poses=poses,
        active=np.ones(n_uavs, dtype=bool),
        neighbours=np.ones((n_uavs, n_uavs), dtype=bool),
    )
    ctx = PlanningContext(know, prob, unc, Assignment.unassigned(n_uavs))
    planner = DcRto(PlannerConfig(), sc)
    uavs = np.arange(n_uavs)
    wall, cpu = [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        PlanningObjective(planner.problem(ctx, uavs))
        wall.append((time.perf_counter() - t) * 1e3)
        cpu.append((time.process_time() - c) * 1e3)
    return statistics.median(wall), statistics.median(cpu)


def main(argv: list[str]) -> None:
    args = [int(a) for a in argv] or [7, 100, 50, 1000]
    for n, c in zip(args[::2], args[1::2], strict=True):
        wall, cpu = case(n, c)
        print(f"{n} UAVs x {c}^2 cells: objective build {wall:.2f} ms wall, {cpu:.2f} ms CPU")


if __name__ == "__main__":
    main(sys.argv[1:])
