"""Shortest Dubins paths: reference answers, OMPL agreement, exact sampling invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from crsaet.geometry.angles import wrap
from crsaet.geometry.dubins import (
    TURNS,
    WORDS,
    DubinsPath,
    sample_segments,
    shortest_length,
    shortest_path,
    shortest_paths,
)

RADII = (1.0, 80.0, 250.0)


def angle_diff(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.abs(wrap(np.asarray(a) - np.asarray(b)))


def random_poses(rng: np.random.Generator, n: int, span: float) -> NDArray[np.float64]:
    return np.column_stack([rng.uniform(-span, span, (n, 2)), rng.uniform(-np.pi, np.pi, n)])


def built_goals(
    rng: np.random.Generator, q0: NDArray[np.float64], radius: float, scale: float
) -> NDArray[np.float64]:
    """Goals reached from ``q0`` by a random word with random segments of size ~ scale R."""
    n = q0.shape[0]
    word = rng.integers(0, 6, n)
    seg = rng.uniform(0.0, scale, (n, 3)) * radius
    ccc = word >= 4
    seg[ccc, 1] = rng.uniform(np.pi, 2 * np.pi, ccc.sum()) * radius
    seg[rng.random((n, 3)) < 0.2] = 0.0
    return sample_segments(q0, TURNS[word], seg, radius, seg.sum(axis=1))


# --------------------------------------------------------------------------- references
def test_straight_ahead() -> None:
    path = shortest_path(
        (10.0, -5.0, 0.3), (10.0 + 50 * math.cos(0.3), -5 + 50 * math.sin(0.3), 0.3), 8.0
    )
    assert path.length == pytest.approx(50.0, rel=1e-12)
    assert path.segments[0] == 0.0
    assert path.segments[2] == 0.0


def test_half_circle_left_and_right() -> None:
    r = 80.0
    left = shortest_path((0.0, 0.0, 0.0), (0.0, 2 * r, np.pi), r)
    right = shortest_path((0.0, 0.0, 0.0), (0.0, -2 * r, np.pi), r)
    assert left.length == pytest.approx(np.pi * r, rel=1e-12)
    assert right.length == pytest.approx(np.pi * r, rel=1e-12)
    # half-way round, the UAV is at (R, +-R) heading +-pi/2 (ties of words may vary)
    np.testing.assert_allclose(left.sample(np.pi * r / 2), [r, r, np.pi / 2], atol=1e-12)
    np.testing.assert_allclose(right.sample(np.pi * r / 2), [r, -r, -np.pi / 2], atol=1e-12)


def test_turn_around_on_the_spot_is_seven_thirds_pi_r() -> None:
    # d = 0, heading reversed: the CCC answer 7 pi R / 3 beats the CSC 3 pi R + 2 R.
    path = shortest_path((3.0, 4.0, 1.0), (3.0, 4.0, 1.0 + np.pi), 2.0)
    assert path.word in ("RLR", "LRL")
    assert path.length == pytest.approx(7 * np.pi * 2.0 / 3, rel=1e-12)


def test_same_pose_has_zero_length() -> None:
    q = np.array([[123.4, -56.7, 2.9], [0.0, 0.0, -np.pi], [1e6, 1e6, 0.1]])
    np.testing.assert_array_equal(shortest_length(q, q, 80.0), 0.0)


@pytest.mark.parametrize(
    ("q0", "r", "eps"),
    [
        # OMPL's tolerances call this a straight of 8e-6 m (backwards)
        ((23.6, 900.9, 1.2), 80.0, 1e-7 * 80.0),
        # 1 - dist^2 / 8 rounded to 1 and RLR claimed a single loop, 2 pi R
        ((0.0, 0.0, 0.0), 39.0, 8.109930898521927e-07),
        ((0.0, 0.0, 0.0), 1.0, 1e-12),
    ],
)
def test_goal_just_behind_needs_a_full_loop(
    q0: tuple[float, float, float], r: float, eps: float
) -> None:
    # LSL: a half turn, eps back along the diameter, a half turn (a 60-digit evaluation of
    # every word agrees)
    q1 = np.array(q0) - [eps * math.cos(q0[2]), eps * math.sin(q0[2]), 0.0]
    path = shortest_path(q0, q1, r)
    assert path.length == pytest.approx(2 * np.pi * r + eps, rel=1e-12)
    np.testing.assert_allclose(path.goal[:2], q1[:2], atol=1e-9)


def test_every_word_is_the_shortest_somewhere() -> None:
    rng = np.random.default_rng(3)
    q0 = random_poses(rng, 20_000, 300.0)
    q1 = random_poses(rng, 20_000, 300.0)
    words = set(shortest_paths(q0, q1, 80.0).words.tolist())
    assert words == set(WORDS)


# --------------------------------------------------------------------------- against OMPL
def reference_pairs(radius: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Generic pairs and every degenerate family (about 1400 pairs)."""
    rng = np.random.default_rng(int(radius * 1000))
    r = radius
    q0s, q1s = [], []

    def add(q0: NDArray[np.float64], q1: NDArray[np.float64]) -> None:
        q0s.append(q0)
        q1s.append(q1)

    q0 = random_poses(rng, 600, 6 * r)
    add(q0, random_poses(rng, 600, 6 * r))
    # same pose
    q0 = random_poses(rng, 50, 10 * r)
    add(q0, q0.copy())
    # goal on a turning circle: a single arc (tangent heading) or any heading
    q0 = random_poses(rng, 200, 10 * r)
    k = rng.choice([-1.0, 1.0], 200)
    arc = rng.uniform(0.0, 2 * np.pi, 200) * r
    zeros = np.zeros(200)
    q1 = sample_segments(
        q0, np.column_stack([k, zeros, zeros]), np.column_stack([arc, zeros, zeros]), r, arc
    )
    add(q0[:100], q1[:100])
    q1 = q1[100:].copy()
    q1[:, 2] = rng.uniform(-np.pi, np.pi, 100)
    add(q0[100:], q1)
    # opposite headings: random offsets and the exact U-turn of diameter 2R
    q0 = random_poses(rng, 150, 10 * r)
    q1 = q0 + np.column_stack([rng.uniform(-3 * r, 3 * r, (150, 2)), np.full(150, np.pi)])
    q1[:50, :2] = q0[:50, :2] + 2 * r * np.column_stack([-np.sin(q0[:50, 2]), np.cos(q0[:50, 2])])
    q1[50:100, :2] = q0[50:100, :2] + 2 * r * np.column_stack(
        [np.sin(q0[50:100, 2]), -np.cos(q0[50:100, 2])]
    )
    add(q0, q1)
    # very close poses: straight ahead, straight behind, and short valid Dubins paths
    q0 = random_poses(rng, 300, 10 * r)
    ahead = np.column_stack([np.cos(q0[:, 2]), np.sin(q0[:, 2]), np.zeros(300)])
    tiny = np.geomspace(1e-6, 1e-2, 100)[:, None] * r
    add(q0[:100], q0[:100] + tiny * ahead[:100])
    add(q0[100:200], q0[100:200] - tiny * ahead[100:200] * 100)
    add(q0[200:], built_goals(rng, q0[200:], r, 1e-2))
    # short paths of every word
    q0 = random_poses(rng, 100, 10 * r)
    add(q0, built_goals(rng, q0, r, 1.0))
    return np.concatenate(q0s), np.concatenate(q1s)


@pytest.mark.parametrize("radius", RADII)
def test_shortest_length_matches_ompl(radius: float) -> None:
    ob = pytest.importorskip("ompl.base")
    space = ob.DubinsStateSpace(radius)
    s1, s2 = space.allocState(), space.allocState()

    def ompl_distance(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
        s1.setX(float(a[0]))
        s1.setY(float(a[1]))
        s1.setYaw(float(a[2]))
        s2.setX(float(b[0]))
        s2.setY(float(b[1]))
        s2.setYaw(float(b[2]))
        return float(space.distance(s1, s2))

    q0, q1 = reference_pairs(radius)
    assert q0.shape[0] >= 1000
    ours = shortest_length(q0, q1, radius)
    ref = np.array([ompl_distance(a, b) for a, b in zip(q0, q1, strict=True)])
    assert np.isfinite(ours).all()
    # OMPL takes the straight as sqrt of a law-of-cosines expression, which turns rounding
    # into up to sqrt(2e-16) R ~ 1.5e-8 R at tangency; hence the absolute floor.
    np.testing.assert_allclose(ours, ref, rtol=1e-6, atol=5e-8 * radius)
    # where they differ, our path is the shorter one (and it reaches the goal, tested below)
    assert (ours <= ref * (1 + 1e-12) + 1e-9 * radius).all()


@pytest.mark.parametrize("radius", RADII)
def test_reference_pairs_reach_their_goal(radius: float) -> None:
    q0, q1 = reference_pairs(radius)
    paths = shortest_paths(q0, q1, radius)
    end = paths.sample(paths.lengths)
    np.testing.assert_allclose(end[:, :2], q1[:, :2], atol=1e-9 * max(radius, 1000.0) + 1e-9)
    assert angle_diff(end[:, 2], q1[:, 2]).max() < 1e-9


# --------------------------------------------------------------------------- API
def test_vectorised_agrees_with_single() -> None:
    rng = np.random.default_rng(7)
    q0, q1 = random_poses(rng, 200, 500.0), random_poses(rng, 200, 500.0)
    many = shortest_paths(q0, q1, 60.0)
    for i in range(0, 200, 17):
        one = shortest_path(q0[i], q1[i], 60.0)
        assert one.word == many.words[i]
        assert one.length == pytest.approx(many.lengths[i], rel=1e-15)
        assert many.path(i) == one


def test_broadcast_shapes() -> None:
    rng = np.random.default_rng(8)
    q0 = random_poses(rng, 4, 100.0)
    q1 = random_poses(rng, 12, 100.0).reshape(3, 4, 3)
    lengths = shortest_length(q0, q1, 20.0)
    assert lengths.shape == (3, 4)
    paths = shortest_paths(q0, q1, 20.0)
    assert paths.sample_many(5).shape == (3, 4, 5, 3)
    assert paths.sample(0.0).shape == (3, 4, 3)


def test_sample_shapes_and_clamping() -> None:
    path = shortest_path((0.0, 0.0, 0.0), (100.0, 100.0, 1.0), 30.0)
    assert path.sample(1.0).shape == (3,)
    assert path.sample(np.zeros((2, 5))).shape == (2, 5, 3)
    np.testing.assert_array_equal(path.sample(-5.0), path.sample(0.0))
    np.testing.assert_array_equal(path.sample(1e9), path.sample(path.length))


def test_invalid_input_is_rejected() -> None:
    with pytest.raises(ValueError, match="radius"):
        shortest_length(np.zeros(3), np.ones(3), 0.0)
    with pytest.raises(ValueError, match="last axis"):
        shortest_length(np.zeros(2), np.ones(2), 1.0)
    with pytest.raises(ValueError, match="word"):
        DubinsPath((0.0, 0.0, 0.0), "SSS", 1.0, (1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="non-negative"):
        DubinsPath((0.0, 0.0, 0.0), "LSL", 1.0, (1.0, -1.0, 1.0))


# --------------------------------------------------------------------------- properties
coord = st.floats(-1000.0, 1000.0, allow_nan=False)
heading = st.floats(-math.pi, math.pi, allow_nan=False)
pose = st.tuples(coord, coord, heading)
radius_st = st.floats(1.0, 500.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(q0=pose, q1=pose, radius=radius_st)
# turned 1e-10 rad on the spot: a loop of 2 pi R, once snapped to a path of 1e-9 m
@example(q0=(0.0, 0.0, 0.0), q1=(0.0, 0.0, 1e-10), radius=21.0)
# circles 1e-10 R apart, once merged into one: a path of 1.2e-9 m, 1.2e-9 m off the goal
@example(q0=(-1e-12, 0.0, 1e-10), q1=(0.0, 0.0, 0.0), radius=6.0)
# goal 8e-7 m behind: RLR once claimed a loop of 2 pi R that ends 8e-7 m short
@example(q0=(0.0, 0.0, 0.0), q1=(-8.109930898521927e-07, 0.0, 0.0), radius=39.0)
def test_path_starts_and_ends_on_the_poses(
    q0: tuple[float, float, float], q1: tuple[float, float, float], radius: float
) -> None:
    path = shortest_path(q0, q1, radius)
    start, goal = path.sample(0.0), path.sample(path.length)
    # rounding grows with the distance flown (a full loop of 2 pi R ends ~1e-9 m off)
    tol = 1e-9 * max(1.0, path.length)
    np.testing.assert_allclose(start[:2], q0[:2], atol=1e-9)
    np.testing.assert_allclose(goal[:2], q1[:2], atol=tol)
    assert angle_diff(start[2], q0[2]) < 1e-12
    assert angle_diff(goal[2], q1[2]) < 1e-9
    assert path.length == sum(path.segments)
    # (goals within 1e-10 R of a turning circle of the start count as on it)
    assert path.length >= math.dist(q0[:2], q1[:2]) * (1 - 1e-12) - 1e-10 * radius


@settings(max_examples=200, deadline=None)
@given(q0=pose, q1=pose, radius=radius_st, ds=st.floats(0.5, 50.0))
def test_samples_are_spaced_by_at_most_ds_and_curvature_is_bounded(
    q0: tuple[float, float, float], q1: tuple[float, float, float], radius: float, ds: float
) -> None:
    path = shortest_path(q0, q1, radius)
    samples = path.sample_every(ds)
    chord = np.hypot(*np.diff(samples[:, :2], axis=0).T)
    step = path.length / (samples.shape[0] - 1)
    assert step <= ds
    assert (chord <= step * (1 + 1e-12) + 1e-9).all()
    # heading changes by at most step / R between samples (curvature <= 1 / R)
    assert (angle_diff(samples[1:, 2], samples[:-1, 2]) <= step / radius * (1 + 1e-9) + 1e-12).all()


@settings(max_examples=100, deadline=None)
@given(q0=pose, q1=pose, radius=radius_st)
def test_polyline_length_converges_to_path_length(
    q0: tuple[float, float, float], q1: tuple[float, float, float], radius: float
) -> None:
    path = shortest_path(q0, q1, radius)
    n = 4001
    samples = path.sample_many(n)
    polyline = np.hypot(*np.diff(samples[:, :2], axis=0).T).sum()
    step = path.length / (n - 1)
    # a chord of an arc of length s is shorter by at most s^3 / (24 R^2)
    bound = (n - 1) * step**3 / (24 * radius**2) + 1e-9 * n
    assert path.length - bound <= polyline <= path.length + 1e-9 * n


@settings(max_examples=200, deadline=None)
@given(q0=pose, q1=pose, radius=radius_st, shift=st.tuples(coord, coord), rot=heading)
# goal 8e-7 m behind: 2 pi R + 8e-7 (LSL); arccos(1 - dist^2 / 8) once made RLR 2 pi R
@example(
    q0=(0.0, 0.0, 0.0),
    q1=(-8.109930898521927e-07, 0.0, 0.0),
    radius=39.0,
    shift=(2.0, 0.0),
    rot=1.25,
)
# a U-turn 1.5e-12 m short of 2R: an infeasible LSR was once accepted, 4e-6 R too short
@example(
    q0=(0.0, 0.0, 0.0), q1=(0.0, -2.9999999999985, math.pi), radius=1.5, shift=(0.0, 11.0), rot=0.0
)
# turned -1e-8 rad on the spot; mirrored, the direction between the nearly concentric
# circles is known to ~eps / 1e-8 and LSL (2 pi R + 2e-8 R) beats the true LRL (2 pi R)
@example(q0=(0.0, 0.0, 1.25), q1=(0.0, 0.0, 1.24999999), radius=1.0, shift=(0.0, 0.0), rot=0.0)
def test_length_is_invariant_under_rigid_motion_and_mirroring(
    q0: tuple[float, float, float],
    q1: tuple[float, float, float],
    radius: float,
    shift: tuple[float, float],
    rot: float,
) -> None:
    a, b = np.array(q0), np.array(q1)
    c, s = math.cos(rot), math.sin(rot)

    def move(q: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.array(
            [c * q[0] - s * q[1] + shift[0], s * q[0] + c * q[1] + shift[1], q[2] + rot]
        )

    def mirror(q: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.array([q[0], -q[1], -q[2]])

    # Error model. The motion rounds the poses, and the solver its angles, by about
    # delta = eps (R + |coordinates|) [m]. Away from degeneracy the length moves by about
    # delta (the 1e-9 terms). Where two turning circles are nearly tangent or nearly
    # concentric the length is a square root of a gap or a direction known only to delta,
    # and moves by up to ~sqrt(R delta): R sqrt(eps) = 1.5e-8 R for a pose pair near the
    # origin. And the length is discontinuous (a goal just off a turning circle, just
    # behind the start): there the two answers may differ by anything, but then the
    # shorter path, carried over to the other pose pair, still ends on its goal.
    extent = np.abs(np.concatenate([a[:2], b[:2], shift])).max()
    scale = 1e-9 * (1.0 + extent)
    delta = 4 * np.finfo(float).eps * (radius + extent)
    tol = scale + 2 * math.sqrt(radius * delta)

    def consistent(q: NDArray[np.float64], g: NDArray[np.float64], flip: bool) -> bool:
        """Whether the path from q to g agrees with the base path (from a to b)."""
        other = shortest_path(q, g, radius)
        base = shortest_path(a, b, radius)
        if other.length == pytest.approx(base.length, rel=1e-9, abs=tol):
            return True
        short, start, goal = (other, a, b) if other.length < base.length else (base, q, g)
        word = short.word.translate(str.maketrans("LR", "RL")) if flip else short.word
        end = DubinsPath(tuple(start), word, radius, short.segments).goal
        return bool(
            np.hypot(*(end[:2] - goal[:2])) < scale * max(1.0, short.length)
            and angle_diff(end[2], goal[2]) < 1e-9
        )

    assert consistent(move(a), move(b), flip=False)
    assert consistent(mirror(a), mirror(b), flip=True)
