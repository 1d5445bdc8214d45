"""Benchmark of one prediction step for 7 UAVs (issue 3): 100 x 100 and 1000 x 1000 grids.

Run: ``python benchmarks/bench_prediction.py`` (``--quick`` skips the sparse reference on the
large grid, which takes tens of seconds per call). Timings are printed, never asserted.
``stencil`` is the numba kernel and ``numpy`` its bit-exact reference; the first line gives
the first call's time in this process (importing numba and loading the cached kernel, or
compiling it on a machine's first run), which the medians leave out.

The 100 x 100 grid is the paper's 6 km area (60 m cells); the 1000 x 1000 grid keeps the
60 m cells over a 60 km area, so edge weights, the Euler bound and the kernels are those of
the paper and only M grows. Each UAV holds 4 tracks.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from collections.abc import Callable

import numpy as np

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.reports import Report, apply_reports, report_bump
from crsaet.config import PredictionConfig, PredictorKind, Scenario
from crsaet.prediction import Tracker, make_predictor
from crsaet.prediction.directional import DirectionalPredictor
from crsaet.prediction.graph import diffuse


def _timeit(fn: Callable[[], object], repeat: int) -> float:
    """Median wall time [ms] of ``repeat`` calls (after one warm-up call)."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def first_call_ms() -> float:
    """Wall time [ms] of the first diffusion in this process (numba import, kernel load)."""
    from crsaet.geometry.grid import Grid

    g = Grid((600.0, 600.0), (10, 10))
    t0 = time.perf_counter()
    diffuse(np.full(g.shape, 0.5), g, 0.1)
    return (time.perf_counter() - t0) * 1e3


def setup(n: int, n_uavs: int = 7, n_targets: int = 4, seed: int = 0) -> dict[str, object]:
    """A scenario on an ``n x n`` grid of 60 m cells, maps with report bumps, a tracker."""
    size = 60.0 * n
    rng = np.random.default_rng(seed)
    uavs = [{"position": [size * (i + 1) / (n_uavs + 1), 100.0]} for i in range(n_uavs)]
    targets = [
        {"position": [float(x), float(y)]}
        for x, y in rng.uniform(0.2 * size, 0.8 * size, (n_targets, 2))
    ]
    scen = Scenario.model_validate(
        {"area": {"size": [size, size], "cells": [n, n]}, "uavs": uavs, "targets": targets}
    )
    grid = scen.grid
    reports = tuple(
        Report(j, 0, tuple(t["position"]), float(rng.uniform(-3, 3)), 8.0)
        for j, t in enumerate(targets)
    )
    prob = np.full((n_uavs, grid.n_cells), 0.5)
    apply_reports(prob, [report_bump(r, grid, 600.0, 0.5) for r in reports])
    prob = np.clip(prob + rng.normal(0.0, 0.05, prob.shape), 0.0, 1.0)
    poses = np.array([[u["position"][0], u["position"][1], np.pi / 2] for u in uavs])
    nb = np.ones((n_uavs, n_uavs), dtype=bool)
    np.fill_diagonal(nb, False)
    know = Knowledge(
        step=1,
        poses=poses,
        active=np.ones(n_uavs, dtype=bool),
        neighbours=nb,
        reports=reports,
        found=np.zeros(n_targets, dtype=bool),
    )
    tracker = Tracker(grid, PredictionConfig(), scen)
    for r in reports:
        tracker.start(r)
    return {"scenario": scen, "grid": grid, "prob": prob, "knowledge": know, "tracker": tracker}


def bench(n: int, repeat: int, sparse: bool) -> list[tuple[str, float]]:
    """Timings [ms] of the prediction stage's parts on an ``n x n`` grid."""
    s = setup(n)
    scen, grid, prob, know = s["scenario"], s["grid"], s["prob"], s["knowledge"]
    tracker: Tracker = s["tracker"]  # type: ignore[assignment]
    assert isinstance(scen, Scenario) and isinstance(prob, np.ndarray)
    assert isinstance(know, Knowledge)
    tracks = tracker.update(prob, know)
    out = [
        (
            "tracker.update (7 UAVs x 4 tracks)",
            _timeit(lambda: tracker.update(prob, know), repeat),
        )
    ]
    for kind in PredictorKind:
        pred = make_predictor(PredictionConfig(kind=kind), scen)
        out.append(
            (
                f"predict: {kind.value}",
                _timeit(lambda p=pred: p.predict(prob, know, tracks), repeat),
            )
        )
    d = DirectionalPredictor(PredictionConfig(), scen)
    rows = np.arange(prob.shape[0])
    f = d.fields(tracks, rows)
    maps = prob.reshape(-1, *grid.shape)  # type: ignore[attr-defined]
    out.append(("  directional: fields", _timeit(lambda: d.fields(tracks, rows), repeat)))
    for method in ("stencil", "numpy", "sparse") if sparse else ("stencil", "numpy"):
        reps = repeat if method == "stencil" or n <= 200 else 1
        out.append(
            (
                f"  diffuse isotropic, {method}",
                _timeit(lambda m=method: diffuse(maps, grid, 0.1, method=m), reps),
            )
        )
        out.append(
            (
                f"  diffuse directional field, {method}",
                _timeit(
                    lambda m=method: diffuse(maps, grid, 0.1, heading=f.heading, method=m), reps
                ),
            )
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--quick", action="store_true", help="skip sparse on the large grid")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, "
        f"{platform.processor() or platform.machine()}"
    )
    print(f"first diffusion call (numba import + kernel load or compile): {first_call_ms():.0f} ms")
    for n in (100, 1000):
        res = bench(
            n,
            args.repeat if n <= 200 else max(1, args.repeat // 2),
            sparse=not (args.quick and n > 200),
        )
        print(f"\n{n} x {n} grid ({n * n} cells), 7 UAVs, median ms per call")
        for name, ms in res:
            print(f"  {name:<42s} {ms:10.2f}")


if __name__ == "__main__":
    main()
