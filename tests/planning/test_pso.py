"""Batched particle swarm (SPEC §7): known optima, clamping, seeds, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from crsaet.planning.pso import maximise

BOUND = np.pi / 4


def shifted_quadratic(targets: np.ndarray):
    """f_i(x) = -|x - t_i|^2 for swarm i: the maximum is at t_i clamped to the box."""

    def f(x: np.ndarray) -> np.ndarray:
        return -((x - targets[:, None, :]) ** 2).sum(axis=-1)

    return f


def test_reaches_the_optimum_of_a_shifted_quadratic_in_every_swarm() -> None:
    rng = np.random.default_rng(0)
    targets = rng.uniform(-0.6, 0.6, (5, 3))
    r = maximise(shifted_quadratic(targets), n_uav=5, dim=3, bound=BOUND, rng=rng)
    np.testing.assert_allclose(r.best, targets, atol=2e-3)
    assert r.value.max() <= 0.0 and r.value.min() > -1e-5


def test_an_optimum_outside_the_box_is_found_on_its_bound() -> None:
    # Bounds are enforced by clamping: the best point is the target clamped to the box.
    targets = np.array([[1.5, -0.2, -3.0], [0.3, 2.0, 0.0]])
    r = maximise(
        shifted_quadratic(targets), n_uav=2, dim=3, bound=BOUND, rng=np.random.default_rng(1)
    )
    np.testing.assert_allclose(r.best, np.clip(targets, -BOUND, BOUND), atol=1e-3)
    assert np.all(np.abs(r.best) <= BOUND)


def test_every_evaluated_particle_is_inside_the_box() -> None:
    seen = []

    def f(x: np.ndarray) -> np.ndarray:
        seen.append(x.copy())
        return x.sum(axis=-1)  # pushes every particle against the upper bound

    r = maximise(
        f, n_uav=3, dim=2, bound=BOUND, rng=np.random.default_rng(2), particles=10, iterations=30
    )
    assert all(np.abs(s).max() <= BOUND for s in seen)
    np.testing.assert_allclose(r.best, BOUND)


def test_result_counts_and_history() -> None:
    targets = np.zeros((4, 3))
    r = maximise(
        shifted_quadratic(targets),
        n_uav=4,
        dim=3,
        bound=BOUND,
        rng=np.random.default_rng(3),
        particles=20,
        iterations=50,
    )
    assert r.iterations == 50
    assert r.evaluations == 4 * 20 * 50
    assert r.history.shape == (50, 4)
    assert np.all(np.diff(r.history, axis=0) >= 0.0)
    np.testing.assert_array_equal(r.history[-1], r.value)


def test_same_generator_state_same_result() -> None:
    f = shifted_quadratic(np.array([[0.1, 0.2, -0.3]]))
    a = maximise(f, n_uav=1, dim=3, bound=BOUND, rng=np.random.default_rng(7), iterations=10)
    b = maximise(f, n_uav=1, dim=3, bound=BOUND, rng=np.random.default_rng(7), iterations=10)
    c = maximise(f, n_uav=1, dim=3, bound=BOUND, rng=np.random.default_rng(8), iterations=10)
    np.testing.assert_array_equal(a.best, b.best)
    np.testing.assert_array_equal(a.history, b.history)
    assert not np.array_equal(a.history, c.history)


def test_seeds_enter_the_initial_swarm() -> None:
    target = np.array([[0.31, -0.17, 0.05]])
    seeds = np.stack([target, np.full((1, 3), np.nan)], axis=1)  # second seed: uniform
    r = maximise(
        shifted_quadratic(target),
        n_uav=1,
        dim=3,
        bound=BOUND,
        rng=np.random.default_rng(4),
        iterations=1,
        seeds=seeds,
    )
    assert r.history[0, 0] == 0.0  # the seed is the optimum, found by the initial swarm
    np.testing.assert_array_equal(r.best, target)


def test_nan_values_never_win() -> None:
    def f(x: np.ndarray) -> np.ndarray:
        v = -(x**2).sum(axis=-1)
        return np.where(x[..., 0] > 0.0, np.nan, v)

    r = maximise(f, n_uav=2, dim=2, bound=BOUND, rng=np.random.default_rng(5))
    assert np.all(r.best[:, 0] <= 0.0) and np.all(np.isfinite(r.value))


def test_bad_seed_shape_is_rejected() -> None:
    with pytest.raises(ValueError, match="seeds"):
        maximise(
            shifted_quadratic(np.zeros((1, 3))),
            n_uav=1,
            dim=3,
            bound=BOUND,
            rng=np.random.default_rng(0),
            particles=2,
            seeds=np.zeros((1, 3, 3)),
        )
