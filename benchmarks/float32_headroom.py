"""Would float32 belief maps lose anything? The probability maps of whole missions, rounded.

For each step of a mission (crs-aet+, seed 0) it rounds every UAV's probability map to
float32 and reports the largest rounding error, and how many cells strictly inside (0, 1)
float32 would turn into exactly 0 or 1 (which no later observation could undo)::

    python benchmarks/float32_headroom.py
    python benchmarks/float32_headroom.py scenario2 --method crs-aet
"""

from __future__ import annotations

import argparse

import numpy as np

from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission, StepInfo
from crsaet.sim.methods import get_method


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=["scenario1", "prediction", "multi-entry"])
    ap.add_argument("--method", default="crs-aet+")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    for name in args.scenarios:
        m = Mission(resolve(name), get_method(args.method), args.seed, record=False)
        worst = {"to_one": 0, "to_zero": 0, "error": 0.0, "low": 1.0, "high": 0.0}

        def on_step(info: StepInfo, m: Mission = m, worst: dict[str, float] = worst) -> None:
            p = m.beliefs.prob
            f = p.astype(np.float32).astype(np.float64)
            inside = (p > 0.0) & (p < 1.0)
            worst["to_one"] = max(worst["to_one"], int((inside & (f == 1.0)).sum()))
            worst["to_zero"] = max(worst["to_zero"], int((inside & (f == 0.0)).sum()))
            worst["error"] = max(worst["error"], float(np.abs(f - p).max()))
            worst["low"] = min(worst["low"], float(p.min()))
            worst["high"] = max(worst["high"], float(p.max()))

        res = m.run(on_step)
        print(
            f"{name} ({res.steps} steps): values in [{worst['low']:.3g}, "
            f"1 - {1.0 - worst['high']:.3g}]; float32 rounding at most {worst['error']:.3g}; "
            f"cells it would set to 1: {worst['to_one']}, to 0: {worst['to_zero']}"
        )


if __name__ == "__main__":
    main()
