"""Inference cost of the learned predictor: ns per cell on a mission's maps (scenario1,
the 7 maps of step 20, which differ nearly everywhere), on random maps, and on uniform ground
(a background with a few patches) of 300^2 and 1000^2 cells.

Run: ``python benchmarks/bench_learned.py [--repeat N]``. Timings are printed, never
asserted; each figure is the fastest of ``--repeat`` calls after a warm-up call.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

import crsaet.prediction.learned as learned
from crsaet.prediction.learned import LearnedWeights, forward, node_features
from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method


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


def mission_maps(step: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """The features and maps the predictor runs on at ``step`` of scenario1, seed 0."""
    calls: list[tuple[np.ndarray, np.ndarray]] = []
    original = learned.forward

    def keep(w: LearnedWeights, x: np.ndarray, p: np.ndarray, *rest: object) -> np.ndarray:
        calls.append((x.copy(), p.copy()))
        return original(w, x, p, *rest)  # type: ignore[arg-type]

    learned.forward = keep  # type: ignore[assignment]
    try:
        method = get_method("crs-aet-learned+")
        Mission(resolve("scenario1"), method, 0, record=False, max_steps=step + 1).run()
    finally:
        learned.forward = original  # type: ignore[assignment]
    return calls[step - 1]


def timed(w: LearnedWeights, x: np.ndarray, p: np.ndarray, repeat: int) -> float:
    """The fastest of ``repeat`` calls [s] after one warm-up call."""
    forward(w, x, p)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        forward(w, x, p)
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--repeat", type=int, default=10)
    args = ap.parse_args()
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}")
    w = LearnedWeights.load()
    x, p = mission_maps()
    t = timed(w, x, p, args.repeat)
    label = f"scenario1 step 20, {p.shape[0]} maps of 100^2"
    print(f"{label:38s} {t * 1e3:9.2f} ms  {t / p.size * 1e9:7.1f} ns/cell")
    for n in (100, 300, 1000):
        for uniform in (False, True):
            x, p = maps(n, uniform)
            t = timed(w, x, p, args.repeat)
            kind = "uniform ground + 8 patches" if uniform else "random, every cell differs"
            label = f"{n:5d}^2 {kind}"
            print(f"{label:38s} {t * 1e3:9.2f} ms  {t / n / n * 1e9:7.1f} ns/cell")


if __name__ == "__main__":
    main()
