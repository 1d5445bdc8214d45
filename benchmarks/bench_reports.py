"""CPU time of the first step's intel reports: ``apply_reports`` on uniform maps.

Every UAV holds the same prior at the first step; ``0.6 n`` report bumps (spread 600 m,
amplitude 0.5, random positions) are fused into ``n`` maps of 1000 x 1000 cells, as in
``scale_scenario(n, 1000)``. Timings are printed, never asserted::

    python benchmarks/bench_reports.py 50 200
"""

from __future__ import annotations

import sys
import time

import numpy as np

from crsaet.belief.reports import Report, apply_reports, report_bump
from crsaet.geometry.grid import Grid


def main(argv: list[str]) -> None:
    grid = Grid((60_000.0, 60_000.0), (1000, 1000))
    for n in [int(a) for a in argv] or [50, 200]:
        rng = np.random.default_rng(0)
        bumps = [
            report_bump(
                Report(k, 0, tuple(rng.uniform(0.0, 60_000.0, 2)), 0.0, 8.0), grid, 600.0, 0.5
            )
            for k in range(round(0.6 * n))
        ]
        prior = np.full((n, grid.n_cells), 0.01)
        for _ in range(2):
            maps = prior.copy()
            t0 = time.process_time()
            apply_reports(maps, bumps)
            print(f"{n} UAVs, {len(bumps)} reports: {time.process_time() - t0:.2f} s CPU")


if __name__ == "__main__":
    main(sys.argv[1:])
