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


def _numpy_maximise(objective, n_uav, dim, bound, rng, particles, iterations, seeds):
    """The swarm in whole-array numpy (inertia 0.72, c1 = c2 = 1.49, v_max 0.25 of the box):
    the reference the compiled update and selection are held to, bit for bit."""
    shape = (n_uav, particles, dim)
    vmax = 0.25 * 2.0 * bound
    x = rng.uniform(-bound, bound, shape)
    v = rng.uniform(-vmax, vmax, shape)
    use = ~np.isnan(seeds).any(axis=2)
    head = x[:, : seeds.shape[1]]
    head[use] = np.clip(seeds[use], -bound, bound)

    def values(x: np.ndarray) -> np.ndarray:
        f = np.asarray(objective(x), dtype=np.float64)
        return np.where(np.isnan(f), -np.inf, f)

    f = values(x)
    pbest, pval = x.copy(), f.copy()
    arange = np.arange(n_uav)
    g = np.argmax(pval, axis=1)
    gbest, history = pbest[arange, g], [pval[arange, g]]
    for _ in range(1, iterations):
        r = rng.random((2, *shape))
        v *= 0.72
        v += 1.49 * r[0] * (pbest - x)
        v += 1.49 * r[1] * (gbest[:, None, :] - x)
        np.maximum(v, -vmax, out=v)
        np.minimum(v, vmax, out=v)
        x += v
        v *= np.abs(x) < bound
        np.maximum(x, -bound, out=x)
        np.minimum(x, bound, out=x)
        f = values(x)
        np.copyto(pbest, x, where=(f > pval)[..., None])
        np.maximum(pval, f, out=pval)
        g = np.argmax(pval, axis=1)
        gbest = pbest[arange, g]
        history.append(pval[arange, g])
    return gbest, np.array(history)


@pytest.mark.parametrize("dim", [1, 3, 5])
def test_the_compiled_swarm_equals_the_numpy_swarm_bit_for_bit(dim: int) -> None:
    """Ties, NaN values, plateaus at -inf, seeds on and beyond the bounds: the same bits."""
    targets = np.random.default_rng(dim).uniform(-1.0, 1.0, (4, dim))
    quad = shifted_quadratic(targets)

    def objective(x: np.ndarray) -> np.ndarray:
        f = np.round(quad(x), 2)  # ties between particles
        f[0, ::3] = np.nan  # NaN counts as -inf
        f[3] = -np.inf  # a swarm with nothing better than -inf
        return f

    seeds = np.full((4, 3, dim), np.nan)
    seeds[:, 0] = BOUND
    seeds[:, 1] = -2.0 * BOUND
    seeds[1, 2] = 0.1
    ref_best, ref_history = _numpy_maximise(
        objective, 4, dim, BOUND, np.random.default_rng(7), 12, 30, seeds
    )
    r = maximise(
        objective,
        n_uav=4,
        dim=dim,
        bound=BOUND,
        rng=np.random.default_rng(7),
        particles=12,
        iterations=30,
        seeds=seeds,
    )
    assert np.array_equal(r.best, ref_best)
    assert np.array_equal(r.history, ref_history)
    assert np.array_equal(r.value, ref_history[-1])
