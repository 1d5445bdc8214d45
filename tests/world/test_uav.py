"""UAV step motion (SPEC §2): exact kinematics of the Dubins step and accuracy of its table."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.optimize import brentq

from crsaet.config import scenario_from_dict
from crsaet.geometry.angles import wrap
from crsaet.world.uav import StepModel, compose

D, R_MIN, MAX_TURN = 125.0, 80.0, math.pi / 4


@pytest.fixture(scope="module")
def model() -> StepModel:
    return StepModel(step_distance=D, min_turn_radius=R_MIN, max_turn=MAX_TURN)


def random_poses(rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    return np.column_stack([rng.uniform(0, 6000, (n, 2)), rng.uniform(-np.pi, np.pi, n)])


def mirror(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Reflection about the x axis: (x, y, psi) -> (x, -y, -psi)."""
    return q * np.array([1.0, -1.0, -1.0])


def reversal_command() -> float:
    """Smallest dpsi > 0 for which LSR is infeasible: the start's left circle and the goal's
    right circle are 2 R apart (inner tangent of length zero)."""

    def gap(a: float) -> float:
        gx = D * math.cos(a) + R_MIN * math.sin(a)
        gy = D * math.sin(a) - R_MIN * math.cos(a)
        return math.hypot(gx, gy - R_MIN) - 2 * R_MIN

    return brentq(gap, 0.1, MAX_TURN, xtol=1e-15)


# --------------------------------------------------------------------------- the step's words
def test_commands_are_bounded_below_the_reversal(model: StepModel) -> None:
    # Past a_star the shortest Dubins path to the paper's goal pose is a long loop that
    # starts by turning the other way: the step would turn right for a left command. The
    # step model bounds commands just below a_star instead (SPEC correction, docs/model.md).
    a_star = reversal_command()
    assert model.requested_max_turn == MAX_TURN
    assert model.max_turn == pytest.approx(a_star, abs=2e-6) and model.max_turn < a_star
    assert model.discontinuities.size == 0
    np.testing.assert_allclose(model.breakpoints, [0.0])
    dpsi = np.linspace(-model.max_turn, model.max_turn, 20_001)
    words = model.exact_paths(dpsi).words
    assert set(words[dpsi > 1e-6]) == {"LSR"}
    assert set(words[dpsi < -1e-6]) == {"RSL"}


def test_beyond_the_reversal_the_raw_dubins_step_turns_the_other_way() -> None:
    # The unbounded exact step shows why: the first arc of the RSL loop is longer than d.
    a_star = reversal_command()
    raw = StepModel(D, R_MIN, a_star + 1e-3)
    assert raw.max_turn < a_star  # bounded as well
    from crsaet.geometry.dubins import shortest_paths
    from crsaet.world.uav import local_goal

    beyond = np.linspace(a_star + 1e-6, MAX_TURN, 50)
    paths = shortest_paths(np.zeros(3), local_goal(beyond, D), R_MIN)
    assert set(paths.words) == {"RSL"}
    assert (paths.segments[:, 0] > D).all()


def test_heading_change_is_monotone_in_the_command_and_within_dpsi_max(model: StepModel) -> None:
    dpsi = np.linspace(-MAX_TURN, MAX_TURN, 4001)
    dh = model.advance(np.zeros((dpsi.size, 3)), dpsi)[:, 2]
    assert np.all(np.diff(dh) >= -1e-12)
    assert np.all(np.sign(dh[np.abs(dpsi) > 1e-9]) == np.sign(dpsi[np.abs(dpsi) > 1e-9]))
    assert np.abs(dh).max() <= MAX_TURN
    assert np.abs(dh).max() == pytest.approx(0.7786, abs=1e-3)


# --------------------------------------------------------------------------- kinematics
@pytest.mark.parametrize("dpsi", [-MAX_TURN, -0.7, -0.5, -0.1, -1e-4, 0.0, 1e-4, 0.3, 0.6885, 0.7])
def test_executed_step_has_arc_length_d_and_bounded_curvature(
    model: StepModel, dpsi: float
) -> None:
    pose = np.array([1500.0, 2500.0, 2.0])
    n = 4000
    samples = model.path(pose, dpsi, n=n)
    assert samples.shape == (n + 1, 3)
    np.testing.assert_allclose(samples[0], pose, atol=1e-12)
    np.testing.assert_allclose(samples[-1], model.exact_advance(pose, dpsi), atol=1e-9)
    ds = D / n
    chords = np.hypot(*np.diff(samples[:, :2], axis=0).T)
    # constant speed: every sample is ds of arc further; a chord is shorter than its arc by at
    # most ds^3 / (24 R^2), so the polyline length brackets d tightly
    assert (chords <= ds + 1e-9).all()
    assert chords.sum() == pytest.approx(D, abs=n * ds**3 / (24 * R_MIN**2) + 1e-9)
    # discrete curvature: heading turns by at most ds / R_min between samples, and the
    # Menger curvature of every triple of samples is at most 1 / R_min
    dh = np.abs(wrap(np.diff(samples[:, 2])))
    assert dh.max() <= ds / R_MIN * (1 + 1e-9)
    p0, p1, p2 = samples[:-2, :2], samples[1:-1, :2], samples[2:, :2]
    u, v = p1 - p0, p2 - p0
    cross = np.abs(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])
    sides = (
        np.linalg.norm(p1 - p0, axis=1)
        * np.linalg.norm(p2 - p1, axis=1)
        * np.linalg.norm(p2 - p0, axis=1)
    )
    assert (2 * cross / sides).max() <= (1 + 1e-6) / R_MIN


def test_heading_change_per_step(model: StepModel) -> None:
    a_star = reversal_command()
    dpsi = np.linspace(-MAX_TURN, MAX_TURN, 40_001)
    dh = model.exact_local(dpsi)[:, 2]
    # never more than the curvature bound allows
    assert np.abs(dh).max() <= D / R_MIN + 1e-12
    # up to the discontinuity the UAV turns the commanded way, by at most dpsi_max
    inside = np.abs(dpsi) <= a_star
    assert np.abs(dh[inside]).max() <= MAX_TURN + 1e-12
    assert (np.sign(dh[inside]) == np.sign(dpsi[inside])).all()
    # and the tabulated step agrees
    tab = model.advance(np.zeros((dpsi.size, 3)), dpsi)[:, 2]
    assert np.abs(tab[inside]).max() <= MAX_TURN + 1e-9


def test_zero_command_flies_straight(model: StepModel) -> None:
    rng = np.random.default_rng(0)
    q = random_poses(rng, 420)
    out = model.advance(q, 0.0)
    expected = q + D * np.column_stack([np.cos(q[:, 2]), np.sin(q[:, 2]), np.zeros(420)])
    np.testing.assert_allclose(out[:, :2], expected[:, :2], atol=1e-9)
    np.testing.assert_allclose(wrap(out[:, 2] - q[:, 2]), 0.0, atol=1e-15)
    line = model.path(q[0], 0.0, n=8)
    np.testing.assert_allclose(
        line[:, :2],
        q[0, :2] + np.outer(np.linspace(0, D, 9), [math.cos(q[0, 2]), math.sin(q[0, 2])]),
    )


def test_small_turn_matches_first_order_geometry(model: StepModel) -> None:
    # For a small command the goal is nearly reached: the step ends close to q_goal.
    dpsi = 0.01
    local = model.exact_local(dpsi)
    goal = [D * math.cos(dpsi), D * math.sin(dpsi), dpsi]
    np.testing.assert_allclose(local, goal, atol=1e-3)


@settings(max_examples=200, deadline=None)
@given(
    x=st.floats(-1e4, 1e4),
    y=st.floats(-1e4, 1e4),
    psi=st.floats(-math.pi, math.pi),
    dpsi=st.floats(-1.0, 1.0),
)
def test_mirror_symmetry(model: StepModel, x: float, y: float, psi: float, dpsi: float) -> None:
    q = np.array([x, y, psi])
    a = model.advance(q, dpsi)
    b = model.advance(mirror(q), -dpsi)
    np.testing.assert_allclose(mirror(b)[:2], a[:2], atol=1e-9)
    assert abs(wrap(-b[2] - a[2])) < 1e-12


# --------------------------------------------------------------------------- table accuracy
def test_table_matches_exact_step(model: StepModel) -> None:
    err = model.table_error()
    assert err.position < 1e-3
    assert err.heading < 1e-5
    assert model.max_table_error() == err.position
    rng = np.random.default_rng(1)
    q = random_poses(rng, 5000)
    dpsi = rng.uniform(-MAX_TURN, MAX_TURN, 5000)
    table, exact = model.advance(q, dpsi), model.exact_advance(q, dpsi)
    assert np.hypot(*(table - exact)[:, :2].T).max() < 1e-3
    assert np.abs(wrap(table[:, 2] - exact[:, 2])).max() < 1e-5


def test_table_is_right_on_both_sides_of_the_discontinuity(model: StepModel) -> None:
    a_star = reversal_command()
    for side in (-1.0, 1.0):
        dpsi = side * (a_star + np.array([-1e-3, -1e-6, -1e-9, 1e-9, 1e-6, 1e-3]))
        table = model.advance(np.zeros((6, 3)), dpsi)
        np.testing.assert_allclose(table, model.exact_local(dpsi), atol=1e-3)


def test_table_converges_with_resolution() -> None:
    coarse = StepModel(D, R_MIN, MAX_TURN, resolution=257).table_error().position
    fine = StepModel(D, R_MIN, MAX_TURN, resolution=4097).table_error().position
    assert fine < coarse / 50  # linear interpolation: error ~ h^2


@pytest.mark.parametrize(("d", "r", "max_turn"), [(50.0, 80.0, 1.0), (300.0, 40.0, 2.0)])
def test_other_geometries_are_tabulated_correctly(d: float, r: float, max_turn: float) -> None:
    other = StepModel(d, r, max_turn)
    assert other.max_table_error() < 1e-3


def test_paths_table_matches_exact_path(model: StepModel) -> None:
    rng = np.random.default_rng(2)
    q = random_poses(rng, 200)
    dpsi = rng.uniform(-1.2 * MAX_TURN, 1.2 * MAX_TURN, 200)  # includes clamped commands
    many = model.paths(q, dpsi, n=16)
    assert many.shape == (200, 17, 3)
    for i in range(0, 200, 7):
        exact = model.path(q[i], float(dpsi[i]), n=16)
        np.testing.assert_allclose(many[i, :, :2], exact[:, :2], atol=1e-3)
        assert np.abs(wrap(many[i, :, 2] - exact[:, 2])).max() < 1e-5
    np.testing.assert_allclose(many[:, -1], model.advance(q, dpsi), atol=1e-9)
    np.testing.assert_allclose(many[:, 0], q, atol=1e-9)


# --------------------------------------------------------------------------- API
def test_commands_are_clamped(model: StepModel) -> None:
    q = np.array([[0.0, 0.0, 0.3], [10.0, 5.0, -2.0]])
    np.testing.assert_array_equal(
        model.advance(q, [5.0, -5.0]), model.advance(q, [MAX_TURN, -MAX_TURN])
    )
    np.testing.assert_allclose(model.path(q[0], 5.0), model.path(q[0], MAX_TURN))


def test_rollout_is_repeated_advance(model: StepModel) -> None:
    rng = np.random.default_rng(3)
    q = random_poses(rng, 20).reshape(4, 5, 3)
    seq = rng.uniform(-MAX_TURN, MAX_TURN, (4, 5, 3))
    out = model.rollout(q, seq)
    assert out.shape == (4, 5, 3, 3)
    step = q
    for k in range(3):
        step = model.advance(step, seq[..., k])
        np.testing.assert_array_equal(out[..., k, :], step)
    # one pose, many candidate plans: the leading axes broadcast
    plans = model.rollout(q[0, 0], seq[0])
    assert plans.shape == (5, 3, 3)
    np.testing.assert_array_equal(
        plans[:, 0], model.advance(np.broadcast_to(q[0, 0], (5, 3)), seq[0, :, 0])
    )


def test_advance_broadcasts_and_wraps(model: StepModel) -> None:
    q = np.array([0.0, 0.0, 3.1])
    out = model.advance(q, np.linspace(-MAX_TURN, MAX_TURN, 7))
    assert out.shape == (7, 3)
    assert (np.abs(out[:, 2]) <= np.pi).all()
    assert model.advance(q, 0.5).shape == (3,)


def test_invalid_parameters_are_rejected() -> None:
    with pytest.raises(ValueError, match="step_distance"):
        StepModel(0.0, 80.0, 0.5)
    with pytest.raises(ValueError, match="min_turn_radius"):
        StepModel(125.0, -1.0, 0.5)
    with pytest.raises(ValueError, match="max_turn"):
        StepModel(125.0, 80.0, 4.0)
    with pytest.raises(ValueError, match="resolution"):
        StepModel(125.0, 80.0, 0.5, resolution=10)


def test_from_scenario_uses_the_fleet_parameters() -> None:
    scenario = scenario_from_dict(
        {
            "uav": {"speed": 20.0, "min_turn_radius": 60.0, "max_turn": 0.5},
            "uavs": [{"position": [100.0, 100.0]}],
            "targets": [{"position": [3000.0, 1500.0]}],
        }
    )
    built = StepModel.from_scenario(scenario, resolution=513)
    assert (built.step_distance, built.min_turn_radius, built.max_turn) == (100.0, 60.0, 0.5)
    assert built.resolution == 513


# --------------------------------------------------------------------------- shared pieces
def test_uniform_table_is_the_step_models_own_outcome(model: StepModel) -> None:
    table = model.uniform_table(2049)
    assert table.shape == (6, 2049)
    assert model.uniform_table(2049) is table  # built once per model
    assert not table.flags.writeable
    nodes = np.linspace(-model.max_turn, model.max_turn, 2049)
    at_nodes = model.advance(np.zeros((2049, 3)), nodes)
    np.testing.assert_array_equal(table[:3].T, at_nodes)
    np.testing.assert_array_equal(table[3:, :-1], np.diff(table[:3], axis=1))
    assert not table[3:, -1].any()
    # between nodes the linear interpolation stays close to the step model (h^2 error)
    mid = 0.5 * (nodes[:-1] + nodes[1:])
    interp = table[:3, :-1] + 0.5 * table[3:, :-1]
    step = model.advance(np.zeros((mid.size, 3)), mid)
    assert np.hypot(*(interp.T - step)[:, :2].T).max() < 5e-4
    with pytest.raises(ValueError, match="at least 2 nodes"):
        model.uniform_table(1)


@settings(max_examples=200, deadline=None)
@given(
    x=st.floats(-1e4, 1e4),
    y=st.floats(-1e4, 1e4),
    psi=st.floats(-10.0, 10.0),
    dx=st.floats(-500.0, 500.0),
    dy=st.floats(-500.0, 500.0),
)
def test_compose_is_the_rigid_motion_of_the_pose(
    model: StepModel, x: float, y: float, psi: float, dx: float, dy: float
) -> None:
    c, s = math.cos(psi), math.sin(psi)
    nx, ny = compose(x, y, c, s, dx, dy)
    rotation = np.array([[c, -s], [s, c]])
    np.testing.assert_allclose([nx, ny], np.array([x, y]) + rotation @ [dx, dy], atol=1e-9)
    assert math.hypot(nx - x, ny - y) == pytest.approx(math.hypot(dx, dy), abs=1e-9)
    # the step model composes through it: advance = compose of the tabulated local outcome
    local = model.advance(np.zeros(3), 0.3)
    moved = model.advance(np.array([x, y, psi]), 0.3)
    assert (moved[0], moved[1]) == compose(x, y, np.cos(psi), np.sin(psi), local[0], local[1])
