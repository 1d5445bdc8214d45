"""Beliefs and prediction at scale: the per-step belief work of 50 UAVs on 1000 x 1000 cells.

Run: ``python benchmarks/bench_belief_scale.py [--uavs 50] [--cells 1000] [--targets 30]``.
Times, in wall and CPU seconds (CPU time is the steadier figure on a shared machine):

- the fusion of one report per target into every UAV's map (``apply_reports``);
- one crs-aet+ prediction (tracks, DG-Prediction, peak hold) of every map; the first call,
  which imports numba and loads or compiles the diffusion kernel, is reported apart;
- one Bayes and uncertainty fusion (``BeliefMaps.fuse``) of one observation per UAV.

Timings are printed, never asserted.
"""

from __future__ import annotations

import argparse
import platform
import time
from collections.abc import Callable

import numpy as np

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.maps import BeliefMaps
from crsaet.belief.reports import Report, apply_reports, report_bump
from crsaet.config import Scenario
from crsaet.prediction import Tracker, make_predictor
from crsaet.sim.methods import get_method
from crsaet.world.sensor import Observation


def timed(fn: Callable[[], object]) -> tuple[float, float]:
    """(wall s, CPU s) of one call."""
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--uavs", type=int, default=50)
    ap.add_argument("--cells", type=int, default=1000, help="cells per side (60 m cells)")
    ap.add_argument("--targets", type=int, default=30)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    n, side, n_t = args.uavs, args.cells, args.targets
    size = 60.0 * side
    rng = np.random.default_rng(0)
    uavs = [{"position": [size * (i + 0.5) / n, 100.0], "heading": np.pi / 2} for i in range(n)]
    targets = [{"position": [float(x), float(y)]} for x, y in rng.uniform(0, size, (n_t, 2))]
    scen = Scenario.model_validate(
        {"area": {"size": [size, size], "cells": [side, side]}, "uavs": uavs, "targets": targets}
    )
    grid = scen.grid
    reports = tuple(
        Report(j, 0, tuple(t["position"]), float(rng.uniform(-3, 3)), 8.0)
        for j, t in enumerate(targets)
    )
    maps = BeliefMaps.uniform(n, grid.n_cells, scen.prior.background)
    print(
        f"{n} UAVs, {side} x {side} cells, {n_t} targets; python {platform.python_version()}, "
        f"numpy {np.__version__}, {platform.processor() or platform.machine()}"
    )
    bumps = [report_bump(r, grid, scen.prior.spread, scen.prior.amplitude) for r in reports]
    w, c = timed(lambda: apply_reports(maps.prob, bumps))
    print(f"  {f'reports ({n_t} bumps into {n} maps)':<40s} wall {w:7.3f} s  cpu {c:7.3f} s")
    know = Knowledge(
        step=1,
        poses=np.array([[u["position"][0], u["position"][1], np.pi / 2] for u in uavs]),
        active=np.ones(n, dtype=bool),
        neighbours=np.zeros((n, n), dtype=bool),
        reports=reports,
        found=np.zeros(n_t, dtype=bool),
    )
    method = get_method("crs-aet+")
    tracker = Tracker(grid, method.prediction, scen)
    pred = make_predictor(method.prediction, scen)

    def predict() -> None:
        maps.prob = pred.predict(maps.prob, know, tracker.update(maps.prob, know))

    for k in range(args.repeat + 1):
        w, c = timed(predict)
        label = "first prediction (numba load/compile)" if k == 0 else "prediction (crs-aet+)"
        print(f"  {label:<40s} wall {w:7.3f} s  cpu {c:7.3f} s")
    cells = grid.footprint_indices(know.poses[:, :2], scen.uav.sensor_radius)
    obs = [Observation(i, 1, cells[i], rng.random(cells[i].size) < 0.1) for i in range(n)]
    for _ in range(args.repeat):
        w, c = timed(
            lambda: maps.fuse(
                [obs] * n,
                know.active,
                scen.uav.detection_prob,
                scen.uav.false_alarm_prob,
                scen.uav.uncertainty_decay,
            )
        )
        print(f"  {'fusion (all observations to all UAVs)':<40s} wall {w:7.3f} s  cpu {c:7.3f} s")


if __name__ == "__main__":
    main()
