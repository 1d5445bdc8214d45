"""Decision time per step (prediction + allocation + planning) on a built-in scenario.

The same measurement as ``crsaet bench step``::

    python benchmarks/bench_step.py scenario1 crs-aet crs-aet+ dhba sweep
"""

from __future__ import annotations

import sys

from crsaet.bench import bench_step


def main(argv: list[str]) -> None:
    scenario = argv[0] if argv else "scenario1"
    methods = argv[1:] or ["crs-aet"]
    for m in methods:
        r = bench_step(scenario, m, steps=60)
        print(
            f"{scenario} {m}: median {r['median_ms']:.2f} ms, p95 {r['p95_ms']:.2f} ms "
            f"over {r['steps']:.0f} steps"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
