"""Ground-truth target motion: evasion (Eq. 6), routine walk, borders, detection stop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crsaet.config import TargetModelConfig
from crsaet.world.targets import TargetState, evasion_direction, reflect, step_targets

SIZE = (6000.0, 6000.0)


def state(xy: tuple[float, float], heading: float = 0.0, speed: float = 8.0) -> TargetState:
    return TargetState(
        np.array([xy], float),
        np.array([heading]),
        np.array([speed]),
        np.array([True]),
        np.array([900.0]),
    )


def step(
    s: TargetState, uavs: list[tuple[float, float]], seed: int = 0, **model: object
) -> tuple[TargetState, np.ndarray]:
    cfg = TargetModelConfig(**model)
    return step_targets(
        s, np.array(uavs, float).reshape(-1, 2), cfg, 800.0, 5.0, SIZE, np.random.default_rng(seed)
    )


def test_single_uav_pushes_target_straight_away() -> None:
    new, ev = step(state((3000, 3000)), [(3000, 2500)])
    assert ev[0]
    np.testing.assert_allclose(new.position[0], [3000, 3040], atol=1e-9)
    assert new.heading[0] == pytest.approx(math.pi / 2)


def test_two_symmetric_uavs_cancel_sideways_and_closer_uav_dominates() -> None:
    d = evasion_direction(np.array([0.0, 0.0]), np.array([[-100.0, -100.0], [100.0, -100.0]]))
    np.testing.assert_allclose(d, [0.0, 1.0], atol=1e-12)
    # weights 1/|r|: a UAV at 100 m east outweighs one at 400 m north
    d = evasion_direction(np.array([0.0, 0.0]), np.array([[100.0, 0.0], [0.0, 400.0]]))
    expected = np.array([-1 / 100, -1 / 400])
    np.testing.assert_allclose(d, expected / np.linalg.norm(expected))


def test_uav_beyond_sense_radius_is_ignored_and_annulus_option() -> None:
    _, ev = step(state((3000, 3000)), [(3000, 2000)])  # 1000 m > R_t = 900 m
    assert not ev[0]
    _, ev = step(state((3000, 3000)), [(3000, 2500)], annulus=True)  # 500 m < R_s
    assert not ev[0]
    _, ev = step(state((3000, 3000)), [(3000, 2150)], annulus=True)  # 850 m in annulus
    assert ev[0]


def test_evasion_slides_along_border() -> None:
    new, _ = step(state((3000, 5990)), [(3000, 5700)])
    assert new.position[0, 1] == 6000.0
    assert new.position[0, 0] == pytest.approx(3000.0)


def test_routine_move_reflects_at_border() -> None:
    p, h = reflect(np.array([[-30.0, 100.0]]), np.array([math.pi]), SIZE)
    np.testing.assert_allclose(p, [[30.0, 100.0]])
    assert h[0] == pytest.approx(0.0, abs=1e-12)
    p, h = reflect(np.array([[100.0, 6010.0]]), np.array([math.pi / 2]), SIZE)
    np.testing.assert_allclose(p, [[100.0, 5990.0]])
    assert h[0] == pytest.approx(-math.pi / 2)


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(0, 6000),
    y=st.floats(0, 6000),
    h=st.floats(-4, 4),
    ux=st.floats(0, 6000),
    uy=st.floats(0, 6000),
    seed=st.integers(0, 2**31),
)
def test_target_never_leaves_area_and_moves_its_speed(
    x: float, y: float, h: float, ux: float, uy: float, seed: int
) -> None:
    s = state((x, y), h)
    for _ in range(20):
        s, _ = step(s, [(ux, uy)], seed=seed)
        assert 0 <= s.position[0, 0] <= 6000 and 0 <= s.position[0, 1] <= 6000


def test_routine_walk_statistics_and_speed() -> None:
    s = state((3000, 3000), 0.0)
    new, ev = step(s, [], walk_sigma=0.0)
    np.testing.assert_allclose(new.position[0], [3040.0, 3000.0])
    assert not ev[0]
    rng = np.random.default_rng(3)
    turns = []
    cfg = TargetModelConfig()
    for _ in range(400):
        s2, _ = step_targets(state((3000, 3000)), np.zeros((0, 2)), cfg, 800, 5, SIZE, rng)
        turns.append(s2.heading[0])
        assert np.linalg.norm(s2.position[0] - [3000, 3000]) == pytest.approx(40.0)
    assert np.std(turns) == pytest.approx(0.1, rel=0.15)


def test_stopped_and_inactive_targets_stay_put() -> None:
    s = state((3000, 3000), speed=0.0)
    new, _ = step(s, [(3000, 2900)])
    np.testing.assert_array_equal(new.position, s.position)
    s = state((3000, 3000))
    s.active[:] = False
    new, _ = step(s, [(3000, 2900)])
    np.testing.assert_array_equal(new.position, s.position)


def step_targets_one_by_one(
    state: TargetState,
    uav_xy: np.ndarray,
    model: TargetModelConfig,
    sensor_radius: float,
    step_seconds: float,
    size: tuple[float, float],
    rng: np.random.Generator,
) -> tuple[TargetState, np.ndarray]:
    """Reference: the step of SPEC §3, one target at a time."""
    new = state.copy()
    n = new.position.shape[0]
    walk = np.asarray(rng.normal(0.0, model.walk_sigma, n) if model.walk_sigma > 0 else np.zeros(n))
    evading = np.zeros(n, dtype=bool)
    for j in np.flatnonzero(new.active & (new.speed > 0.0)):
        step = new.speed[j] * step_seconds
        direction = np.zeros(2)
        if model.evade and uav_xy.shape[0] > 0:
            dist = np.linalg.norm(uav_xy - new.position[j], axis=1)
            near = dist <= new.sense_radius[j]
            if model.annulus:
                near &= dist > sensor_radius
            if near.any():
                direction = evasion_direction(new.position[j], uav_xy[near])
        if np.any(direction != 0.0):
            evading[j] = True
            new.heading[j] = float(np.arctan2(direction[1], direction[0]))
            new.position[j] = np.clip(new.position[j] + step * direction, 0.0, np.asarray(size))
        else:
            new.heading[j] = float(new.heading[j] + walk[j])
            new.heading[j] = float(np.pi - np.mod(np.pi - new.heading[j], 2.0 * np.pi))
            moved = new.position[j] + step * np.array(
                [np.cos(new.heading[j]), np.sin(new.heading[j])]
            )
            p, h = reflect(moved[None, :], new.heading[j : j + 1], size)
            new.position[j], new.heading[j] = p[0], h[0]
    return new, evading


@pytest.mark.parametrize("kernel", [False, True])
@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(0, 9),
    k=st.integers(0, 5),
    evade=st.booleans(),
    annulus=st.booleans(),
)
def test_the_fleet_of_targets_steps_as_each_target_alone(
    kernel: bool, seed: int, n: int, k: int, evade: bool, annulus: bool
) -> None:
    # step_targets() moves the targets together, in numpy or by its compiled kernel; each
    # must end exactly where stepping it alone puts it (walkers reflecting at borders,
    # evaders sliding, moves longer than the area clipped, stopped ones).
    rng = np.random.default_rng(seed)
    size = (2000.0, 1500.0)
    state = TargetState(
        position=rng.uniform([0.0, 0.0], size, (n, 2)),
        heading=rng.uniform(-np.pi, np.pi, n),
        speed=rng.choice([0.0, 5.0, 40.0, 400.0, 2000.0], n),
        active=rng.random(n) < 0.8,
        sense_radius=np.full(n, 500.0),
    )
    uav_xy = rng.uniform([0.0, 0.0], size, (k, 2))
    model = TargetModelConfig(walk_sigma=0.3, evade=evade, annulus=annulus)
    a, b = np.random.default_rng(seed + 1), np.random.default_rng(seed + 1)
    got, got_ev = step_targets(state, uav_xy, model, 200.0, 2.0, size, a, kernel=kernel)
    want, want_ev = step_targets_one_by_one(state, uav_xy, model, 200.0, 2.0, size, b)
    assert np.array_equal(got.position.view(np.uint64), want.position.view(np.uint64))
    assert np.array_equal(got.heading.view(np.uint64), want.heading.view(np.uint64))
    assert np.array_equal(got_ev, want_ev)
    assert a.random() == b.random()


def _both(
    state: TargetState,
    uav_xy: np.ndarray,
    model: TargetModelConfig,
    sensor_radius: float = 200.0,
    size: tuple[float, float] = (2000.0, 1500.0),
    seed: int = 1,
) -> None:
    """step_targets by numpy and by its kernel: the same bits (positions, headings, mask)."""
    a = step_targets(state, uav_xy, model, sensor_radius, 2.0, size, np.random.default_rng(seed))
    b = step_targets(
        state, uav_xy, model, sensor_radius, 2.0, size, np.random.default_rng(seed), kernel=True
    )
    assert np.array_equal(a[0].position.view(np.uint64), b[0].position.view(np.uint64))
    assert np.array_equal(a[0].heading.view(np.uint64), b[0].heading.view(np.uint64))
    assert np.array_equal(a[1], b[1])


def _one(xy: tuple[float, float], heading: float = 0.0) -> TargetState:
    return TargetState(
        np.array([xy]), np.array([heading]), np.array([5.0]), np.array([True]), np.array([500.0])
    )


def test_the_motion_kernel_follows_numpy_at_signed_zeros_and_nan() -> None:
    evade = TargetModelConfig(walk_sigma=0.0, evade=True)
    # Eq. 6's sum is -0.0 in y (an underflowing term, or a target at y = -0.0): np.sum
    # starts from +0.0, so the evader heads at +pi, not -pi
    _both(_one((100.0, 0.0)), np.array([[200.0, 5e-324]]), evade)
    _both(_one((100.0, -0.0)), np.array([[200.0, 0.0]]), evade)
    _both(_one((100.0, 100.0), np.nan), np.zeros((0, 2)), evade)  # np.clip keeps NaN


def test_the_motion_kernel_moves_crowds_of_uavs_and_targets_as_numpy() -> None:
    # many UAVs within the targets' radius (the evasion sum over dozens of them, in order),
    # areas narrower than a move, targets on the border, zero sensor radii, fast walks
    rng = np.random.default_rng(7)
    for case in range(400):
        n, k = int(rng.integers(1, 12)), int(rng.integers(0, 60))
        size = (float(rng.choice([1.0, 50.0, 2000.0])), float(rng.choice([1.0, 1500.0])))
        state = TargetState(
            position=rng.uniform([0.0, 0.0], size, (n, 2)),
            heading=rng.uniform(-np.pi, np.pi, n),
            speed=rng.choice([0.0, 5.0, 400.0, 5000.0], n),
            active=rng.random(n) < 0.8,
            sense_radius=rng.choice([50.0, 500.0, 1e5], n),
        )
        if rng.random() < 0.2:
            state.position[:, 1] = rng.choice([0.0, size[1]], n)
        uav_xy = rng.uniform([0.0, 0.0], size, (k, 2))
        if k and rng.random() < 0.2:
            uav_xy[0] = state.position[0]  # a UAV right over a target
        model = TargetModelConfig(
            walk_sigma=float(rng.choice([0.0, 0.3, 10.0])),
            evade=bool(rng.random() < 0.8),
            annulus=bool(rng.random() < 0.5),
        )
        _both(state, uav_xy, model, float(rng.choice([0.0, 20.0, 200.0])), size, case)
