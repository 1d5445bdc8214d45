"""The compiled DC-RTO objective (crsaet.planning.kernel) against its numpy reference.

The kernel must give the reference's values bit for bit (``np.array_equal``, not a
tolerance): the planners' choices, and so every mission result, depend on them.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from crsaet import parallel
from crsaet.config import PlannerConfig, Scenario
from crsaet.config.method import PlannerWeights
from crsaet.planning import kernel as K
from crsaet.planning.dmpc import DcRto
from crsaet.planning.objective import PlanningObjective
from crsaet.planning.problem import PlanningContext
from crsaet.planning.pso import maximise
from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method
from crsaet.world.uav import StepModel

needs_kernel = pytest.mark.skipif(
    K.objective_kernel() is None,
    reason="this machine's BLAS rounds the chord products neither way the kernel knows",
)


def _objective(
    model: StepModel,
    make_scenario: Callable[..., Scenario],
    make_context: Callable[..., PlanningContext],
    *,
    horizon: int,
    seed: int,
    cells: tuple[int, int] = (100, 100),
    size: tuple[float, float] = (6000.0, 6000.0),
) -> tuple[PlanningObjective, np.random.Generator]:
    """Eight UAVs: some crossing each other's predicted paths within D_safe (C2),
    some at the map corners and edges (windows clipped, border cost), two near zones,
    random maps with confirmed cells, goals for some."""
    rng = np.random.default_rng(seed)
    lx, ly = size
    xy = [
        (lx / 2, ly / 2),
        (lx / 2 + 250.0, ly / 2 + 60.0),
        (60.0, 80.0),
        (lx - 50.0, 200.0),
        (lx - 150.0, 260.0),
        (300.0, ly - 40.0),
        (0.3 * lx, 0.4 * ly),
        (0.3 * lx + 90.0, 0.4 * ly - 80.0),
    ]
    headings = rng.uniform(-np.pi, np.pi, len(xy))
    headings[:2] = 0.0, np.pi  # UAV 1 crosses just ahead of UAV 0: C2 hits
    uavs = [(x, y, h) for (x, y), h in zip(xy, headings, strict=True)]
    zones = [(0.3 * lx + 260.0, 0.4 * ly, 150.0), (lx - 500.0, 500.0, 120.0)]
    sc = make_scenario(uavs, zones=zones, size=size, cells=cells)
    n = len(uavs)
    poses = np.array(uavs)
    m = sc.grid.n_cells
    prob = rng.uniform(0.0, 1.0, (n, m))
    prob[rng.random((n, m)) < 0.05] = 0.95  # confirmed cells earn nothing
    unc = rng.uniform(0.0, 1.0, (n, m))
    goals = rng.uniform(0.0, lx, (n, 2))
    goals[rng.random(n) < 0.4] = np.nan
    nbrs = ~np.eye(n, dtype=bool)
    ctx = make_context(sc, poses, prob, unc, goals, nbrs)
    planner = DcRto(PlannerConfig(horizon=horizon), sc, model)
    planner.last[:] = rng.uniform(-model.max_turn, model.max_turn, planner.last.shape)
    planner.last[1] = 0.0
    return PlanningObjective(planner.problem(ctx, np.arange(n))), rng


def _no_reference(*args: Any, **kwargs: Any) -> Any:
    raise AssertionError("the compiled kernel fell back to the numpy reference")


@needs_kernel
@pytest.mark.parametrize("horizon", [1, 2, 3, 5, 9])
@pytest.mark.parametrize(
    ("cells", "size"),
    [
        ((100, 100), (6000.0, 6000.0)),  # the paper's grid: one mask word per row
        ((80, 120), (6000.0, 6000.0)),  # 75 x 50 m cells: discs are ellipses in cells
        ((300, 250), (6000.0, 5000.0)),  # 20 m cells: windows of two mask words
    ],
)
def test_kernel_equals_the_reference_bit_for_bit(
    model: StepModel,
    make_scenario: Callable[..., Scenario],
    make_context: Callable[..., PlanningContext],
    monkeypatch: pytest.MonkeyPatch,
    horizon: int,
    cells: tuple[int, int],
    size: tuple[float, float],
) -> None:
    obj, rng = _objective(
        model, make_scenario, make_context, horizon=horizon, seed=horizon, cells=cells, size=size
    )
    n = obj.n_uav
    mt = model.max_turn
    batches = [
        rng.uniform(-mt, mt, (n, 20, horizon)),
        rng.uniform(-1.3 * mt, 1.3 * mt, (n, 7, horizon)),  # beyond the bounds: clamped
        np.concatenate(  # straight, full-rate turns and the bounds exactly
            [
                np.zeros((n, 1, horizon)),
                np.full((n, 1, horizon), mt),
                np.full((n, 1, horizon), -mt),
            ],
            axis=1,
        ),
    ]
    subset = np.array([6, 0, 7])
    reference = {id(b): obj.reference(b) for b in batches}
    sub_ref = obj.reference(batches[0][: subset.size], rows=subset)
    one_ref = obj.reference(batches[0][:1, :2], rows=np.array([3]))
    pair = np.array([0, 2])  # one candidate near a neighbour: its C2 sum is numpy's pairwise
    straight = np.zeros((2, 1, horizon))  # UAV 0 flies into UAV 1's path
    pair_ref = obj.reference(straight, rows=pair)
    pair_c2 = obj.terms(straight, rows=pair).collision[:, 0]
    terms = obj.terms(batches[0])
    monkeypatch.setattr(obj, "reference", _no_reference)  # the kernel must do every batch
    for b in batches:
        assert np.array_equal(obj(b), reference[id(b)])
    assert np.array_equal(obj(batches[0][: subset.size], rows=subset), sub_ref)
    assert np.array_equal(obj(batches[0][:1, :2], rows=np.array([3])), one_ref)
    assert np.array_equal(obj(straight, rows=pair), pair_ref)
    # The cases the kernel must get right are all present.
    assert (terms.collision > 0.0).any() or horizon == 1  # C2 reads steps 0..P-1
    assert (terms.zone > 0.0).any()
    assert (terms.border > 0.0).any()
    assert (terms.assignment != 0.0).any() and (terms.assignment == 0.0).any()
    assert (pair_c2[0] > 0.0 or horizon == 1) and pair_c2[1] == 0.0


@needs_kernel
def test_a_batch_of_one_candidate_goes_to_the_reference(
    model: StepModel,
    make_scenario: Callable[..., Scenario],
    make_context: Callable[..., PlanningContext],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """numpy sums a one-candidate batch pairwise, so the reference computes it."""
    obj, rng = _objective(model, make_scenario, make_context, horizon=3, seed=9)
    dpsi = rng.uniform(-model.max_turn, model.max_turn, (1, 1, 3))
    calls: list[int] = []
    real = obj.reference

    def counted(d: np.ndarray, rows: Any = None) -> np.ndarray:
        calls.append(1)
        return real(d, rows)

    monkeypatch.setattr(obj, "reference", counted)
    value = obj(dpsi, rows=np.array([4]))
    assert calls == [1]
    assert np.array_equal(value, real(dpsi, rows=np.array([4])))


def test_the_chord_products_round_as_the_blas_does() -> None:
    """The rounding :func:`chord_rounding` found reproduces ``np.matmul`` on every batch
    shape the window uses (2 or more scan rows and candidates)."""
    fused = K.chord_rounding()
    if fused < 0:
        pytest.skip("this machine's BLAS rounds the chord products neither way")
    rng = np.random.default_rng(4)
    for rows in (2, 3, 8, 17, 41, 64):
        k = np.arange(rows, dtype=np.float64)
        powers = np.column_stack([np.ones(rows), k, k * k])
        for p in (1, 3, 5):
            for n in (2, 3, 5, 8, 9, 33, 140):
                aspect2 = rng.uniform(0.3, 3.0)
                y = rng.uniform(-2.0, rows + 2.0, (p, n))
                coef = np.empty((p, 3, n))
                coef[:, 0] = y * y * -aspect2 + rng.uniform(1.0, 400.0)
                coef[:, 1] = y * (2.0 * aspect2)
                coef[:, 2] = -aspect2
                mine = np.empty((p, rows, n))
                K.kernels().chords(coef, rows, fused == 1, mine)
                assert np.array_equal(mine, np.matmul(powers, coef)), (rows, p, n)


@needs_kernel
@pytest.mark.parametrize("method", ["crs-aet+", "greedy"])
def test_missions_are_the_same_with_the_reference(
    monkeypatch: pytest.MonkeyPatch, method: str
) -> None:
    """A mission planned with the kernel equals the one planned with the numpy reference."""
    sc = resolve("scenario1")
    fast = Mission(sc, get_method(method), 0, record=False, max_steps=12).run()
    monkeypatch.setattr(PlanningObjective, "__call__", PlanningObjective.reference)
    slow = Mission(sc, get_method(method), 0, record=False, max_steps=12).run()
    assert fast.deterministic_dict() == slow.deterministic_dict()


@needs_kernel
def test_one_candidate_alongside_a_neighbour_over_a_long_horizon(
    model: StepModel,
    make_scenario: Callable[..., Scenario],
    make_context: Callable[..., PlanningContext],
) -> None:
    """One near candidate, whose C2 numpy sums pairwise over P = 9 steps (eight
    accumulators), drifting towards a neighbour flying alongside (a force at most steps).
    Only C2 is weighted, so the order of that sum shows in the values."""
    uavs = [(3000.0, 3000.0, 0.0), (3000.0, 3101.0, 0.0), (600.0, 600.0, 1.0)]
    sc = make_scenario(uavs)
    ctx = make_context(sc, np.array(uavs), neighbours=~np.eye(3, dtype=bool))
    zero = dict.fromkeys(("w1", "w2", "w3", "w5", "w_assign", "w_border"), 0.0)
    cfg = PlannerConfig(horizon=9, weights=PlannerWeights(**zero))
    obj = PlanningObjective(DcRto(cfg, sc, model).problem(ctx, np.arange(3)))
    rows = np.array([0, 2])
    rng = np.random.default_rng(12)
    for _ in range(40):
        dpsi = rng.uniform(-0.01, 0.03, (2, 1, 9))
        assert np.array_equal(obj(dpsi, rows=rows), obj.reference(dpsi, rows=rows))
    assert obj.terms(dpsi, rows=rows).collision[0, 0] > 0.0


def _count_finishes(obj: PlanningObjective, monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The ``hits`` of every pass the swarm loop hands back to ``obj.finish``, as they come."""
    hits: list[int] = []
    finish = obj.finish

    def counted(*args: Any) -> Any:
        hits.append(args[2])
        return finish(*args)

    monkeypatch.setattr(obj, "finish", counted)
    return hits


def _apart(
    model: StepModel,
    make_scenario: Callable[..., Scenario],
    make_context: Callable[..., PlanningContext],
) -> PlanningObjective:
    """Three neighbours too far apart for C2 to arise."""
    uavs = [(1000.0, 1000.0, 0.0), (3000.0, 1000.0, 3.0), (1000.0, 4000.0, 1.0)]
    sc = make_scenario(uavs)
    prob = np.random.default_rng(3).uniform(0.0, 1.0, (3, sc.grid.n_cells))
    ctx = make_context(sc, np.array(uavs), prob, None, None, ~np.eye(3, dtype=bool))
    return PlanningObjective(DcRto(PlannerConfig(), sc, model).problem(ctx, np.arange(3)))


@needs_kernel
@pytest.mark.parametrize("case", ["crossing", "apart"])
def test_the_compiled_swarm_loop_equals_the_python_loop(
    model: StepModel,
    make_scenario: Callable[..., Scenario],
    make_context: Callable[..., PlanningContext],
    monkeypatch: pytest.MonkeyPatch,
    case: str,
    threads: int,
) -> None:
    """maximise over the DC-RTO objective: its compiled loop (returning to Python for C2)
    gives the best, values and history of the loop that calls the objective each
    iteration, and leaves the random stream where that loop leaves it, with the swarms in
    one pass or split over 2 or 3 threads."""
    if case == "crossing":  # C2 hits in every iteration: each pass comes back to Python
        obj, _ = _objective(model, make_scenario, make_context, horizon=3, seed=0)
    else:  # none: every iteration stays in the compiled loop
        obj = _apart(model, make_scenario, make_context)
    finished = _count_finishes(obj, monkeypatch)
    monkeypatch.setattr(obj, "reference", _no_reference)
    runs, calls = [], []
    for fn in (obj, lambda x: obj(x)):  # the objective itself, and a plain callable
        rng = np.random.default_rng(11)
        r = maximise(
            fn, n_uav=obj.n_uav, dim=3, bound=model.max_turn, rng=rng, particles=20, iterations=25
        )
        runs.append((r, rng.random(3)))
        calls.append(list(finished))
        finished.clear()
    (fused, after_fused), (plain, after_plain) = runs
    assert len(calls[1]) == 25  # the plain loop: one pass per iteration
    # the compiled loop came back to Python for the passes with C2 hits, and only for them
    # (split: each part for its own hits, which add up to the whole fleet's)
    if threads == 1:
        assert calls[0] == [h for h in calls[1] if h != 0]
    assert 0 not in calls[0] and sum(calls[0]) == sum(calls[1])
    if case == "crossing":  # the part with UAVs 0 and 1 comes back at every iteration
        assert len(calls[0]) == 25 if threads == 1 else 25 <= len(calls[0]) <= 25 * threads
    else:
        assert calls[0] == []
    assert np.array_equal(fused.best, plain.best)
    assert np.array_equal(fused.value, plain.value)
    assert np.array_equal(fused.history, plain.history)
    assert np.array_equal(after_fused, after_plain)


@needs_kernel
@pytest.mark.parametrize(("n_uav", "dim"), [(8, 2), (6, 3)])
def test_the_swarm_loop_refuses_swarms_of_another_shape(
    model: StepModel,
    make_scenario: Callable[..., Scenario],
    make_context: Callable[..., PlanningContext],
    n_uav: int,
    dim: int,
) -> None:
    """A swarm that is not one per planning UAV over the horizon gets the objective's own
    shape error, not a compiled pass over buffers of another shape."""
    obj, _ = _objective(model, make_scenario, make_context, horizon=3, seed=0)
    with pytest.raises(ValueError, match=r"steps|rows"):
        maximise(
            obj, n_uav=n_uav, dim=dim, bound=model.max_turn, rng=np.random.default_rng(0),
            particles=5, iterations=3,
        )  # fmt: skip


@needs_kernel
def test_parts_that_fall_back_to_the_reference_at_once_keep_their_values(
    model: StepModel,
    make_scenario: Callable[..., Scenario],
    make_context: Callable[..., PlanningContext],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Sixteen UAVs just outside the grid's edge, over a one-step horizon: every
    candidate's footprint meets one window row, so every compiled pass leaves its values to
    the numpy reference, and the parts of a split fleet sum their footprints at the same
    time (the switch interval made short so their threads interleave often)."""
    uavs = [(300.0 + 337.5 * i, -786.0, 0.0) for i in range(16)]
    sc = make_scenario([(x, 1000.0, h) for x, _, h in uavs])
    rng = np.random.default_rng(0)
    n, m = len(uavs), sc.grid.n_cells
    prob, unc = rng.uniform(0.0, 1.0, (n, m)), rng.uniform(0.0, 1.0, (n, m))
    ctx = make_context(sc, np.array(uavs), prob, unc, None, np.zeros((n, n), bool))
    obj = PlanningObjective(DcRto(PlannerConfig(horizon=1), sc, model).problem(ctx, np.arange(n)))
    hits = _count_finishes(obj, monkeypatch)
    switch = sys.getswitchinterval()
    sys.setswitchinterval(1e-5)

    def solve(threads: int) -> tuple[np.ndarray, np.ndarray]:
        parallel.set_threads(threads)
        try:
            r = maximise(
                obj, n_uav=n, dim=1, bound=model.max_turn, rng=np.random.default_rng(11),
                particles=20, iterations=20,
            )  # fmt: skip
        finally:
            parallel.set_threads(None)
        return r.best, r.value

    try:
        best, value = solve(1)
        assert set(hits) == {-1}  # every pass fell back
        for _ in range(15):
            b, v = solve(2)
            assert np.array_equal(b, best) and np.array_equal(v, value)
    finally:
        sys.setswitchinterval(switch)
