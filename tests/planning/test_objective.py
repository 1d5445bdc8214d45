"""Eq. 18 terms (SPEC §7): hand-computed cases, the union footprint, the fast window kernel
against the slow reference, and the whole-horizon motion against the step model."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crsaet.config import PlannerConfig, Scenario
from crsaet.geometry.grid import Grid
from crsaet.planning.coverage import (
    CoverageWindow,
    footprint_union_reference,
    information_gain,
    target_gain,
)
from crsaet.planning.dmpc import DcRto
from crsaet.planning.motion import Loiter, PlanningMotion
from crsaet.planning.objective import (
    PlanningObjective,
    assignment_progress,
    border_cost,
    collision_cost,
    information_weights,
    target_weights,
    turn_cost,
    zone_cost,
)
from crsaet.planning.problem import PlanningContext
from crsaet.world.uav import StepModel

SMALL = Grid(size=(100.0, 100.0), cells=(10, 10))  # 10 m cells
IDX = np.zeros(1, dtype=np.intp)


def col(*values: float) -> np.ndarray:
    """A ``(P, 1)`` column of one candidate's values."""
    return np.array(values, dtype=np.float64)[:, None]


# --------------------------------------------------------------------------- J_T, J_F
def test_one_disc_covers_the_nine_nearest_cells() -> None:
    # R_s = 15 m around the centre of cell (5, 5): offsets with 10^2 (i^2 + j^2) <= 225,
    # i.e. the 3 x 3 block.
    w = CoverageWindow.on_maps(SMALL, np.ones((1, 100)), np.array([[55.0, 55.0]]), 20.0, 15.0)
    assert w.union_sum(col(55.0), col(55.0), IDX)[0] == 9.0
    assert footprint_union_reference(SMALL, np.ones(100), [[55.0, 55.0]], 15.0) == 9.0


def test_union_counts_a_cell_once() -> None:
    w = CoverageWindow.on_maps(SMALL, np.ones((1, 100)), np.array([[55.0, 55.0]]), 20.0, 15.0)
    # The same disc twice is the disc once.
    assert w.union_sum(col(55.0, 55.0), col(55.0, 55.0), IDX)[0] == 9.0
    # Two discs one cell apart: columns 4..6 and 5..7 over rows 4..6 -> 4 x 3 cells.
    assert w.union_sum(col(55.0, 65.0), col(55.0, 55.0), IDX)[0] == 12.0
    # Far apart, nothing is shared: 9 + 9 (inside the window's reach of 20 m + 15 m).
    w2 = CoverageWindow.on_maps(SMALL, np.ones((1, 100)), np.array([[50.0, 50.0]]), 35.0, 15.0)
    assert w2.union_sum(col(25.0, 75.0), col(55.0, 55.0), IDX)[0] == 18.0


def test_confirmed_cells_earn_nothing() -> None:
    p = np.full(100, 0.5)
    p[SMALL.index(5, 5)] = 0.95  # confirmed (>= delta_p = 0.9)
    p[SMALL.index(4, 4)] = 0.9  # exactly at the threshold: confirmed too
    chi = np.full(100, 0.5)
    center = np.array([[55.0, 55.0]])
    jt = target_gain(
        CoverageWindow.on_maps(SMALL, target_weights(p, 0.9)[None], center, 20.0, 15.0),
        col(55.0),
        col(55.0),
        IDX,
    )
    jf = information_gain(
        CoverageWindow.on_maps(SMALL, information_weights(p, chi)[None], center, 20.0, 15.0),
        col(55.0),
        col(55.0),
        IDX,
    )
    assert jt[0] == pytest.approx(7 * 0.5)
    # J_F has no confirmation mask: chi p of all nine cells.
    assert jf[0] == pytest.approx(7 * 0.25 + 0.5 * 0.95 + 0.5 * 0.9)


@settings(max_examples=60, deadline=None)
@given(
    nx=st.integers(3, 70),
    ny=st.integers(3, 70),
    dx=st.floats(20.0, 90.0),
    dy=st.floats(20.0, 90.0),
    radius=st.floats(30.0, 900.0),
    reach=st.floats(0.0, 600.0),
    p=st.integers(1, 4),
    seed=st.integers(0, 2**31),
)
def test_window_equals_reference(
    nx: int, ny: int, dx: float, dy: float, radius: float, reach: float, p: int, seed: int
) -> None:
    grid = Grid(size=(nx * dx, ny * dy), cells=(nx, ny))
    rng = np.random.default_rng(seed)
    n_uav, k = 3, 5
    weights = rng.random((n_uav, grid.n_cells))
    # UAVs anywhere, even a little outside the area; positions anywhere within reach.
    centers = rng.uniform(-200.0, 1.0, (n_uav, 2)) + rng.random((n_uav, 2)) * grid.size
    uav = np.repeat(np.arange(n_uav), k)
    ang = rng.uniform(0.0, 2 * np.pi, (p, n_uav * k))
    rad = reach * np.sqrt(rng.random((p, n_uav * k)))
    x = centers[uav, 0] + rad * np.cos(ang)
    y = centers[uav, 1] + rad * np.sin(ang)
    window = CoverageWindow.on_maps(grid, weights, centers, reach, radius)
    fast = window.union_sum(x, y, uav)
    slow = [
        footprint_union_reference(
            grid, weights[uav[c]], np.column_stack([x[:, c], y[:, c]]), radius
        )
        for c in range(uav.size)
    ]
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-9)


def test_window_wider_than_one_mask_word_equals_reference() -> None:
    # 10 m cells and a 300 m footprint: the window is 82 columns, two 62-bit words.
    grid = Grid(size=(2000.0, 600.0), cells=(200, 60))
    rng = np.random.default_rng(3)
    weights = rng.random((2, grid.n_cells))
    centers = np.array([[1000.0, 300.0], [40.0, 580.0]])
    window = CoverageWindow.on_maps(grid, weights, centers, 100.0, 300.0)
    assert window.width > 62
    uav = np.repeat(np.arange(2), 30)
    x = centers[uav, 0] + rng.uniform(-70, 70, (3, 60))
    y = centers[uav, 1] + rng.uniform(-70, 70, (3, 60))
    slow = [
        footprint_union_reference(grid, weights[uav[c]], np.column_stack([x[:, c], y[:, c]]), 300.0)
        for c in range(60)
    ]
    np.testing.assert_allclose(window.union_sum(x, y, uav), slow, rtol=1e-12)


# --------------------------------------------------------------------------- C1, C2, C3
def test_turn_cost_sums_absolute_heading_changes() -> None:
    assert turn_cost(np.array([[0.1, -0.2, 0.3], [0.0, 0.0, 0.0]])).tolist() == pytest.approx(
        [0.6, 0.0]
    )


def _c2(nx: float, ny: float, heading: float, to: tuple[float, float], pairs: bool = True) -> float:
    """C2 of one step from (0, 0) with the given heading to ``to``, one neighbour at
    (nx, ny) (D_safe = 100 m, k_f = 1, omega_f = 0.1, phi_max = 3 pi / 4)."""
    x, y, psi = col(0.0, to[0]), col(0.0, to[1]), col(heading, heading)
    out = collision_cost(
        x, y, psi, col(nx, nx), col(ny, ny), np.array([[pairs]]), 100.0, 1.0, 0.1, 0.75 * math.pi
    )
    return float(out[0])


def test_collision_cost_hand_cases() -> None:
    force = math.exp(-0.1 * 50.0 / 100.0)  # |F| of one neighbour at 50 m
    # Neighbour 50 m ahead, the step flies straight at it: theta = pi, (e^|F| - 1) * 1.
    assert _c2(50.0, 0.0, 0.0, (125.0, 0.0)) == pytest.approx(math.expm1(force))
    # Neighbour 50 m to the left (inside the sector), step east: theta = pi/2, half of it.
    assert _c2(0.0, 50.0, 0.0, (125.0, 0.0)) == pytest.approx(0.5 * math.expm1(force))
    # A step along the force (away from the neighbour) costs nothing.
    assert _c2(50.0, 0.0, math.pi / 2, (-125.0, 0.0)) == pytest.approx(0.0)
    # Neighbour behind (outside |phi| <= 3 pi / 4), beyond D_safe, or not a neighbour.
    assert _c2(-50.0, 0.0, 0.0, (125.0, 0.0)) == 0.0
    assert _c2(150.0, 0.0, 0.0, (125.0, 0.0)) == 0.0
    assert _c2(50.0, 0.0, 0.0, (125.0, 0.0), pairs=False) == 0.0


def test_collision_cost_is_zero_without_neighbours() -> None:
    out = collision_cost(
        col(0.0, 125.0),
        col(0.0, 0.0),
        col(0.0, 0.0),
        np.zeros((2, 0)),
        np.zeros((2, 0)),
        np.zeros((1, 0), dtype=bool),
        100.0,
        1.0,
        0.1,
        2.0,
    )
    assert out.tolist() == [0.0]


def test_zone_cost_hand_cases() -> None:
    centers = np.array([[0.0, 100.0], [5000.0, 0.0]])
    r_all = np.array([450.0, 450.0])
    # The segment passes 100 m from the first centre: 450 - 100; the second is far.
    assert zone_cost(col(-200.0, 200.0), col(0.0, 0.0), centers, r_all)[0] == pytest.approx(350)
    # The foot of the perpendicular is clamped to the segment's start: d_f = 200 m.
    c0 = np.array([[0.0, 0.0]])
    assert zone_cost(col(200.0, 400.0), col(0.0, 0.0), c0, r_all[:1])[0] == pytest.approx(250.0)
    # Summed over segments: two segments 100 m and 300 m from the centre.
    two = zone_cost(
        col(-50.0, 50.0, 50.0), col(100.0, 100.0, 300.0), np.array([[0.0, 0.0]]), r_all[:1]
    )
    assert two[0] == pytest.approx((450 - 100) + (450 - math.hypot(50, 100)))
    assert zone_cost(col(0.0, 1.0), col(0.0, 0.0), np.zeros((0, 2)), np.zeros(0))[0] == 0.0


def test_border_cost_hand_cases() -> None:
    size = (6000.0, 6000.0)
    assert border_cost(col(10.0, -30.0), col(10.0, 40.0), col(0.0, 0.0), size, None)[0] == 30.0
    assert border_cost(col(10.0, -30.0), col(10.0, -40.0), col(0.0, 0.0), size, None)[0] == 50.0
    assert border_cost(col(10.0, 20.0), col(10.0, 40.0), col(0.0, 0.0), size, None)[0] == 0.0
    # Terminal loiter circles 100 m to either side, radius 100 m, the UAV at x = 50 m.
    loiter = Loiter(
        commands=np.array([0.5, -0.5]),
        centers=np.array([[0.0, 100.0], [0.0, -100.0]]),
        radius=100.0,
    )
    b = border_cost(
        col(50.0, 50.0), col(3000.0, 3000.0), col(math.pi / 2, math.pi / 2), size, loiter
    )
    # Heading north, the left circle's centre is at x = -50 (excess 150), the right one's at
    # x = 150 (inside): the UAV can still loiter inside, no cost.
    assert b[0] == pytest.approx(0.0)
    b = border_cost(col(50.0, 50.0), col(3000.0, 3000.0), col(0.0, 0.0), size, loiter)
    # Heading east, both centres at x = 50: each circle leaves the area by 50 m.
    assert b[0] == pytest.approx(50.0)


def test_assignment_progress_in_steps() -> None:
    ja = assignment_progress(
        col(0.0, 0.0, 0.0), col(0.0, 125.0, 250.0), np.array([0.0]), np.array([1000.0]), 125.0
    )
    assert ja[0] == pytest.approx(2.0)
    away = assignment_progress(
        col(0.0, 0.0), col(0.0, -125.0), np.array([0.0]), np.array([1000.0]), 125.0
    )
    assert away[0] == pytest.approx(-1.0)
    none = assignment_progress(
        col(0.0, 0.0), col(0.0, 125.0), np.array([np.nan]), np.array([np.nan]), 125.0
    )
    assert none[0] == 0.0


# --------------------------------------------------------------------------- motion
def test_planning_motion_agrees_with_the_step_model(model: StepModel) -> None:
    motion = PlanningMotion(model)
    rng = np.random.default_rng(0)
    poses = np.column_stack([rng.uniform(0, 6000, (4, 2)), rng.uniform(-np.pi, np.pi, 4)])
    dpsi = rng.uniform(-1.2 * model.max_turn, 1.2 * model.max_turn, (4, 50, 3))
    dpsi[0, :4] = [[model.max_turn] * 3, [-model.max_turn] * 3, [0.0] * 3, [1.0, -1.0, 0.0]]
    fast = motion.rollout(poses, dpsi)
    exact = model.rollout(np.broadcast_to(poses[:, None, :], (4, 50, 3)), dpsi)
    np.testing.assert_allclose(fast[..., :2], exact[..., :2], atol=1e-3)
    dh = np.angle(np.exp(1j * (fast[..., 2] - exact[..., 2])))
    np.testing.assert_allclose(dh, 0.0, atol=1e-6)


def test_loiter_circle_holds(model: StepModel) -> None:
    loiter = Loiter.from_model(model)
    for k, cmd in enumerate(loiter.commands):
        pose = np.array([1000.0, 2000.0, 0.7])
        cx, cy = loiter.world_centers(pose[0], pose[1], pose[2])
        for _ in range(30):
            path = model.paths(pose[None], np.array([cmd]), 16)[0]
            d = np.hypot(path[:, 0] - cx[k], path[:, 1] - cy[k])
            assert d.max() <= loiter.radius + 1e-6
            pose = path[-1]


def assert_coverage_terms_match_reference(
    terms: Any, states: np.ndarray, grid: Grid, prob: np.ndarray, unc: np.ndarray, uavs: Any
) -> None:
    """J_T and J_F of every (row, candidate) horizon equal the slow union reference on the
    maps of the UAV the row plans for (``uavs[row]``), R_s = 800 m, delta_p = 0.9."""
    for r, i in enumerate(uavs):
        for k in range(states.shape[1]):
            pts = states[r, k, :, :2]
            jt = footprint_union_reference(grid, target_weights(prob[i], 0.9), pts, 800.0)
            jf = footprint_union_reference(grid, information_weights(prob[i], unc[i]), pts, 800.0)
            assert terms.target[r, k] == pytest.approx(jt, abs=1e-6)
            assert terms.information[r, k] == pytest.approx(jf, abs=1e-6)


# --------------------------------------------------------------------------- the total
def test_objective_is_the_weighted_sum_of_the_reference_terms(
    model: StepModel,
    make_scenario: Callable[..., Scenario],
    make_context: Callable[..., PlanningContext],
) -> None:
    sc = make_scenario(
        [(300.0, 300.0, 0.0), (400.0, 330.0, 2.0), (3000.0, 3000.0, 1.0)],
        zones=[(700.0, 300.0, 200.0)],
    )
    rng = np.random.default_rng(5)
    poses = np.array([[300.0, 300.0, 0.0], [400.0, 330.0, 2.0], [3000.0, 3000.0, 1.0]])
    prob = rng.uniform(0.0, 1.0, (3, sc.grid.n_cells))
    unc = rng.uniform(0.0, 1.0, (3, sc.grid.n_cells))
    goals = np.array([[2000.0, 300.0], [np.nan, np.nan], [3000.0, 5000.0]])
    nbrs = np.array([[0, 1, 0], [1, 0, 0], [0, 0, 0]], dtype=bool)
    ctx = make_context(sc, poses, prob, unc, goals, nbrs)
    planner = DcRto(PlannerConfig(), sc, model)
    planner.last[:] = rng.uniform(-0.5, 0.5, planner.last.shape)
    obj = PlanningObjective(planner.problem(ctx, np.arange(3)))
    dpsi = rng.uniform(-model.max_turn, model.max_turn, (3, 8, 3))
    terms = obj.terms(dpsi)
    np.testing.assert_allclose(obj(dpsi), terms.total, rtol=1e-10)
    cfg = PlannerConfig()
    states = model.rollout(np.broadcast_to(poses[:, None, :], (3, 8, 3)), dpsi)
    assert_coverage_terms_match_reference(terms, states, sc.grid, prob, unc, range(3))
    expected = (
        cfg.weights.w1 * terms.target
        + cfg.weights.w2 * terms.information
        - cfg.weights.w3 * terms.turn
        - cfg.weights.w4 * terms.collision
        - cfg.weights.w5 * terms.zone
        - cfg.weights.w_border * terms.border
        + cfg.weights.w_assign * terms.assignment
    )
    np.testing.assert_allclose(terms.total, expected, rtol=1e-12)
    np.testing.assert_allclose(terms.turn, np.abs(dpsi).sum(-1))
    start = np.broadcast_to(poses[:, None, None, :2], (3, 8, 1, 2))
    path = np.concatenate([start, states[..., :2]], axis=2).reshape(24, 4, 2)
    ja = assignment_progress(
        path[:, :, 0].T,
        path[:, :, 1].T,
        np.repeat(goals[:, 0], 8),
        np.repeat(goals[:, 1], 8),
        125.0,
    )
    np.testing.assert_allclose(terms.assignment.reshape(-1), ja, atol=1e-6)
    assert (terms.assignment[1] == 0.0).all()  # no goal
    assert (terms.zone[2] == 0.0).all() and (terms.border[2] == 0.0).all()
    assert terms.zone[0].max() > 0.0  # flying at a zone 400 m ahead


def test_objective_of_some_uavs_reads_their_own_maps_on_their_windows(
    model: StepModel,
    make_scenario: Callable[..., Scenario],
    make_context: Callable[..., PlanningContext],
) -> None:
    """UAVs 2 and 0 plan, in that order: each one's J_T and J_F come from its own map row,
    cut to its reachable window, and equal the full-map reference sums."""
    sc = make_scenario([(300.0, 300.0, 0.0), (400.0, 330.0, 2.0), (3000.0, 3000.0, 1.0)])
    rng = np.random.default_rng(11)
    poses = np.array([[300.0, 300.0, 0.0], [400.0, 330.0, 2.0], [3000.0, 3000.0, 1.0]])
    prob = rng.uniform(0.0, 1.0, (3, sc.grid.n_cells))
    unc = rng.uniform(0.0, 1.0, (3, sc.grid.n_cells))
    goals = np.full((3, 2), np.nan)
    ctx = make_context(sc, poses, prob, unc, goals, np.zeros((3, 3), dtype=bool))
    planner = DcRto(PlannerConfig(), sc, model)
    uavs = np.array([2, 0])
    obj = PlanningObjective(planner.problem(ctx, uavs))
    assert obj.window.width < sc.grid.nx and obj.window.height < sc.grid.ny
    dpsi = rng.uniform(-model.max_turn, model.max_turn, (2, 6, 3))
    terms = obj.terms(dpsi)
    states = model.rollout(np.broadcast_to(poses[uavs, None, :], (2, 6, 3)), dpsi)
    assert_coverage_terms_match_reference(terms, states, sc.grid, prob, unc, uavs)
    # The same objective on the two UAVs' maps alone, copied out in planning order.
    alone = make_context(
        sc, poses[uavs], prob[uavs], unc[uavs], goals[uavs], np.zeros((2, 2), bool)
    )
    ref = DcRto(PlannerConfig(), make_scenario([tuple(p) for p in poses[uavs]]), model)
    assert np.array_equal(PlanningObjective(ref.problem(alone, np.arange(2)))(dpsi), obj(dpsi))
