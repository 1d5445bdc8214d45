"""Cost per step over fleet size x grid size, each configuration in a fresh process.

The same measurement as ``crsaet bench scale``::

    python benchmarks/bench_scale.py --uavs 7 --uavs 20 --cells 100 --steps 5

(all the options of ``crsaet bench scale``; writes scale.csv and scale.png under --out).
"""

from __future__ import annotations

import sys

from crsaet.cli import app

if __name__ == "__main__":
    app(["bench", "scale", *sys.argv[1:]])
