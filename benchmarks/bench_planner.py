"""Benchmark of the planning stage (issue 4): one DcRto.plan for 7 UAVs, paper sizes.

Run: ``python benchmarks/bench_planner.py`` (``--repeat N`` plans per case, ``--no-step``
skips the whole-decision-step timing). Timings are printed, never asserted.

Cases, all on the paper's 100 x 100 grid with 20 particles x 50 iterations and P = 3:

- ``synthetic``: scenario1's zones, UAVs spread over the area, maps with report bumps and
  noise, neighbours within R_comm, every UAV assigned a goal.
- ``mission``: the planning contexts a scenario1 CRS-AET mission actually produces at steps
  5..40 (UAVs near each other, near zones and near the border, as they are in a mission).

It also times one swarm evaluation (the compiled objective, and its numpy reference with
two of its parts: the union-of-footprints sum and the whole-horizon motion), the greedy
planner, the planners' phases (``PlanningResult.timings``: problem, solve, guard, terms) and
the whole decision step (prediction + allocation + planning) of a scenario1 mission.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from collections.abc import Callable, Mapping

import numpy as np

from crsaet.belief.assignment import Assignment
from crsaet.belief.knowledge import Knowledge
from crsaet.config import PlannerConfig, PlannerKind
from crsaet.planning.dmpc import DcRto
from crsaet.planning.greedy import Greedy
from crsaet.planning.objective import PlanningObjective
from crsaet.planning.problem import PlanningContext, PlanningResult
from crsaet.scenarios import resolve


def _times(fn: Callable[[], object], repeat: int) -> list[float]:
    """Wall times [ms] of ``repeat`` calls, after one warm-up call."""
    fn()
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e3)
    return out


def synthetic_context(seed: int = 0) -> PlanningContext:
    """Seven spread UAVs on scenario1 with report-bump maps, neighbours and goals."""
    sc = resolve("scenario1")
    rng = np.random.default_rng(seed)
    n = sc.n_uavs
    poses = np.column_stack([rng.uniform(600, 5400, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    g = sc.grid.centers
    prob = np.full((n, sc.grid.n_cells), 0.5)
    for t in sc.targets:
        d2 = (g[:, 0] - t.position[0]) ** 2 + (g[:, 1] - t.position[1]) ** 2
        prob = 1.0 - (1.0 - prob) * (1.0 - 0.5 * np.exp(-d2 / (2 * 600.0**2)))
    prob = np.clip(prob + rng.normal(0.0, 0.1, prob.shape), 1e-6, 1 - 1e-6)
    unc = rng.uniform(0.2, 1.0, prob.shape)
    dist = np.linalg.norm(poses[:, None, :2] - poses[None, :, :2], axis=-1)
    nbrs = (dist <= sc.uav.comm_radius) & ~np.eye(n, dtype=bool)
    know = Knowledge(step=10, poses=poses, active=np.ones(n, dtype=bool), neighbours=nbrs)
    goals = rng.uniform(500, 5500, (n, 2))
    assignment = Assignment(target=np.arange(n) % sc.n_targets, goal=goals)
    return PlanningContext(know, prob, unc, assignment)


def mission_contexts(steps: int = 40) -> list[tuple[PlanningContext, np.ndarray]]:
    """(context, previous plans) pairs from a scenario1 CRS-AET mission, steps 5..``steps``."""
    from crsaet.sim.engine import Mission
    from crsaet.sim.methods import get_method

    mission = Mission(resolve("scenario1"), get_method("crs-aet"), 0, record=False, max_steps=steps)
    planner = mission.stages.planner
    plan = planner.plan
    captured: list[tuple[PlanningContext, np.ndarray]] = []

    def keep(ctx: PlanningContext, rng: np.random.Generator) -> PlanningResult:
        if ctx.knowledge.step >= 5:
            captured.append((ctx, planner.last.copy()))  # type: ignore[attr-defined]
        return plan(ctx, rng)

    planner.plan = keep  # type: ignore[method-assign]
    mission.run()
    return captured


def phases(name: str, laps: list[Mapping[str, float]]) -> str:
    """Median of each planner phase (``PlanningResult.timings``) over ``laps``."""
    med = {k: statistics.median(lap.get(k, 0.0) for lap in laps) for k in laps[0]}
    return f"{name:44s} " + "  ".join(f"{k} {v:.2f}" for k, v in med.items()) + " ms"


def summary(name: str, t: list[float]) -> str:
    p95 = float(np.percentile(t, 95))
    return f"{name:44s} median {statistics.median(t):7.2f} ms   p95 {p95:7.2f} ms   n={len(t)}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20, help="plans per case")
    ap.add_argument("--no-step", action="store_true", help="skip the decision-step timing")
    args = ap.parse_args()
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, "
        f"{platform.machine()} {platform.processor() or ''}".rstrip()
    )
    sc = resolve("scenario1")
    cfg = PlannerConfig()
    print(
        f"scenario1: {sc.n_uavs} UAVs, {sc.grid.n_cells} cells, P = {cfg.horizon}, "
        f"{cfg.pso.particles} particles x {cfg.pso.iterations} iterations"
    )

    # --- synthetic case
    ctx = synthetic_context()
    planner = DcRto(cfg, sc)
    rng = np.random.default_rng(0)
    print(summary("DcRto.plan, synthetic", _times(lambda: planner.plan(ctx, rng), args.repeat)))

    # --- parts of one swarm evaluation (synthetic case)
    act = np.arange(sc.n_uavs)
    obj = PlanningObjective(planner.problem(ctx, act))
    x0 = rng.uniform(-planner.max_turn, planner.max_turn, (sc.n_uavs, cfg.pso.particles, 3))
    flat = np.ascontiguousarray(x0.reshape(-1, 3).T)
    poses = np.repeat(ctx.knowledge.poses, cfg.pso.particles, axis=0)
    x, y, _ = planner.motion.rollout_steps(poses, flat)
    cand = np.repeat(act, cfg.pso.particles)
    reps = 50 * args.repeat
    for name, fn in [
        ("  one swarm evaluation (Eq. 18, 140 cand.)", lambda: obj(x0)),
        ("  the same in numpy (.reference)", lambda: obj.reference(x0)),
        (
            "    numpy union-of-footprints sums (J_T + J_F)",
            lambda: obj.coverage.union_sum(x[1:], y[1:], cand),
        ),
        ("    numpy whole-horizon motion", lambda: planner.motion.rollout_steps(poses, flat)),
        ("  objective set-up per step", lambda: PlanningObjective(planner.problem(ctx, act))),
    ]:
        t = _times(fn, reps)
        print(f"{name:44s} median {statistics.median(t) * 1e3:7.1f} us")

    # --- mission contexts
    pairs = mission_contexts()
    times = []
    laps = []
    for rep in range(3):  # the first pass warms the allocator; passes 2-3 are reported
        for ctx_k, last in pairs:
            p = DcRto(cfg, sc)
            p.last[:] = last
            t0 = time.perf_counter()
            res = p.plan(ctx_k, np.random.default_rng(1))
            if rep:
                times.append((time.perf_counter() - t0) * 1e3)
                laps.append(res.timings)
    print(summary("DcRto.plan, scenario1 mission steps 5-40", times))
    print(phases("  phases (PlanningResult.timings)", laps))

    greedy = Greedy(PlannerConfig(kind=PlannerKind.GREEDY), sc)
    print(summary("Greedy.plan, synthetic", _times(lambda: greedy.plan(ctx, rng), args.repeat)))
    glaps = [greedy.plan(ctx, rng).timings for _ in range(args.repeat)]
    print(phases("  phases (PlanningResult.timings)", glaps))

    if not args.no_step:
        from crsaet.bench import bench_step

        r = bench_step("scenario1", "crs-aet", 40)
        print(
            f"{'decision step (predict+allocate+plan)':44s} median {r['median_ms']:7.2f} ms"
            f"   p95 {r['p95_ms']:7.2f} ms   n={r['steps']:.0f}"
        )


if __name__ == "__main__":
    main()
