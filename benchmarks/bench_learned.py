"""Inference cost of the learned predictor per map: ns per cell on maps that differ
everywhere and on uniform ground (a background with a few patches), 100^2 to 1000^2 cells.

Run: ``python benchmarks/bench_learned.py [--repeat N]``. Timings are printed, never
asserted; the first call (numba import and kernel load or compile) is left out.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np

from crsaet.prediction.learned import LearnedWeights, forward, node_features


def maps(n: int, uniform: bool, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Features ``(1, n, n, 4)`` and probability ``(1, n, n)`` of one UAV's map."""
    rng = np.random.default_rng(seed)
    if uniform:
        p, chi = np.full(n * n, 0.5), np.full(n * n, 0.7)
        for r, c in rng.integers(0, n - 20, (8, 2)):  # eight 20 x 20 patches of evidence
            block = (np.arange(r, r + 20)[:, None] * n + np.arange(c, c + 20)).ravel()
            p[block], chi[block] = rng.random(block.size), rng.random(block.size)
    else:
        p, chi = rng.random(n * n), rng.random(n * n)
    cy, cx = np.divmod(np.arange(n * n), n)
    edge = np.minimum.reduce([cy, cx, n - 1 - cy, n - 1 - cx]) / 13.0  # R_s: 13 cells
    geo = np.stack([np.minimum(edge, 1.0), np.zeros(n * n)], axis=1)
    x = node_features(p[None], chi[None], geo).reshape(1, n, n, 4)
    return x, p.reshape(1, n, n)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}")
    w = LearnedWeights.load()
    for n in (100, 300, 1000):
        for uniform in (False, True):
            x, p = maps(n, uniform)
            forward(w, x, p)
            times = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                forward(w, x, p)
                times.append(time.perf_counter() - t0)
            t = statistics.median(times)
            kind = "uniform ground + 8 patches" if uniform else "every cell differs"
            print(f"{n:5d}^2 {kind:28s} {t * 1e3:9.2f} ms/map {t / n / n * 1e9:7.1f} ns/cell")


if __name__ == "__main__":
    main()
