"""Particle swarm optimisation batched over UAVs and particles (SPEC §7, paper §3.4).

Every UAV runs its own swarm (the problems are independent: DMPC plans each UAV on its own
maps), but all swarms advance in lock-step as one array ``(n_uav, n_particles, P)``, so one
objective call evaluates the whole fleet's particles.

The update is the standard inertia-weight PSO::

    v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x),   |v| <= v_max
    x <- clamp(x + v, lower, upper)

Bounds are enforced by clamping (never by penalty); a coordinate that hits a bound loses its
velocity (an absorbing wall), so particles can settle on a bound, where optimal turns often
are. Seeds (the paper's redesigned initialisation) replace the first particles of a swarm.

The update and the choice of the best particles run compiled
(:mod:`crsaet.planning.swarm`), with the floating-point operations of the whole-array numpy
form in its order (``v = w v``, ``v += (c1 r1) (pbest - x)``, ...; the tests hold them to
it bit for bit); the random numbers come from ``rng``. An objective that offers a compiled
pass (``swarm_pass`` and ``finish``, as the DC-RTO objective does) is evaluated inside one
compiled loop over the iterations, which returns to Python only for an evaluation that
needs numpy.

Example:
    >>> import numpy as np
    >>> target = np.array([0.3, -0.2])
    >>> f = lambda x: -((x - target) ** 2).sum(axis=-1)
    >>> r = maximise(f, n_uav=1, dim=2, bound=1.0, rng=np.random.default_rng(0),
    ...              particles=20, iterations=60)
    >>> bool(np.allclose(r.best[0], target, atol=1e-3))
    True
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crsaet.config import PsoConfig

F64 = NDArray[np.float64]

Objective = Callable[[F64], F64]
"""``f(X (n_uav, n_particles, dim)) -> (n_uav, n_particles)`` values to maximise."""


@dataclass(frozen=True)
class PsoResult:
    """Outcome of :func:`maximise`.

    Attributes:
        best: ``(n_uav, dim)`` the best position found per swarm.
        value: ``(n_uav,)`` its objective value.
        iterations: swarm evaluations performed (the initial swarm counts as the first).
        evaluations: objective values computed, over all swarms
            (``n_uav * particles * iterations``).
        history: ``(iterations, n_uav)`` best value after each iteration (non-decreasing).
    """

    best: F64
    value: F64
    iterations: int
    evaluations: int
    history: F64


_DEFAULTS = PsoConfig()
"""The PSO defaults live in :class:`~crsaet.config.PsoConfig` only."""


def maximise(
    objective: Objective,
    *,
    n_uav: int,
    dim: int,
    bound: float,
    rng: np.random.Generator,
    particles: int = _DEFAULTS.particles,
    iterations: int = _DEFAULTS.iterations,
    inertia: float = _DEFAULTS.inertia,
    cognitive: float = _DEFAULTS.cognitive,
    social: float = _DEFAULTS.social,
    velocity_clamp: float = _DEFAULTS.velocity_clamp,
    seeds: F64 | None = None,
) -> PsoResult:
    """Maximise ``objective`` over the box ``[-bound, bound]^dim``, one swarm per UAV.

    Args:
        objective: batched objective, see :data:`Objective`; NaN counts as -inf.
        n_uav: number of independent swarms.
        dim: decision variables per swarm (the horizon P).
        bound: half-width of the box [rad].
        rng: the only source of randomness.
        particles: particles per swarm (M_pop).
        iterations: swarm evaluations including the initial one (N_pso).
        inertia, cognitive, social: w, c1, c2.
        velocity_clamp: v_max as a fraction of the box width ``2 bound``.
        seeds: optional ``(n_uav, S, dim)`` initial particles (S <= particles); rows
            containing NaN are drawn uniformly instead. Seeds are clamped to the box.

    Returns:
        A :class:`PsoResult`.
    """
    if particles < 1 or iterations < 1:
        raise ValueError(f"need particles >= 1 and iterations >= 1, got {particles}, {iterations}")
    shape = (n_uav, particles, dim)
    vmax = velocity_clamp * 2.0 * bound
    x = rng.uniform(-bound, bound, shape)
    v = rng.uniform(-vmax, vmax, shape)
    if seeds is not None:
        s = np.asarray(seeds, dtype=np.float64)
        if s.ndim != 3 or s.shape[0] != n_uav or s.shape[2] != dim or s.shape[1] > particles:
            raise ValueError(
                f"seeds must be (n_uav, S <= particles, dim) = ({n_uav}, "
                f"<= {particles}, {dim}), got {s.shape}"
            )
        use = ~np.isnan(s).any(axis=2)
        head = x[:, : s.shape[1]]
        head[use] = np.clip(s[use], -bound, bound)
    move, select, iterate = _compiled()
    coefs = (float(inertia), float(cognitive), float(social), float(vmax), float(bound))
    pbest = x.copy()
    pval = np.full(shape[:2], -np.inf)
    gbest = np.empty((n_uav, dim))
    gval = np.empty(n_uav)
    history = np.empty((iterations, n_uav))
    fused = getattr(objective, "swarm_pass", None)
    compiled = fused(n_uav, particles, dim) if fused is not None else None
    if compiled is None:
        select(_values(objective, x), x, pbest, pval, gbest, gval)
        history[0] = gval
        for it in range(1, iterations):
            r = rng.random((2, *shape))
            move(x, v, r, pbest, gbest, *coefs)
            select(_values(objective, x), x, pbest, pval, gbest, gval)
            history[it] = gval
    else:
        # The iterations in one compiled loop (crsaet.planning.swarm.iterate), back here
        # only for an evaluation that needs numpy. The random numbers of every iteration
        # are drawn at once: the same numbers as one draw per iteration.
        args, out, states = compiled
        r = rng.random((iterations - 1, 2, *shape))
        it = 0
        while True:
            it, hits = iterate(
                it, x, v, r, pbest, pval, gbest, gval, history, coefs, args, out, states
            )
            if hits == 0:
                break
            finish = objective.finish  # type: ignore[attr-defined]
            select(_checked(finish(x, None, hits, out, states), x), x, pbest, pval, gbest, gval)
            history[it] = gval
            it += 1
    return PsoResult(
        best=gbest.copy(),
        value=gval.copy(),
        iterations=iterations,
        evaluations=n_uav * particles * iterations,
        history=history,
    )


def _values(objective: Objective, x: F64) -> F64:
    """The objective's values ``(n_uav, particles)`` (NaN is taken as -inf by the selection)."""
    return _checked(objective(x), x)


def _checked(values: F64, x: F64) -> F64:
    """``values`` as a contiguous ``(n_uav, particles)`` float array, or ValueError."""
    f = np.ascontiguousarray(values, dtype=np.float64)
    if f.shape != x.shape[:2]:
        raise ValueError(f"objective returned shape {f.shape}, expected {x.shape[:2]}")
    return f


@functools.cache
def _compiled() -> tuple[Callable[..., None], Callable[..., None], Callable[..., tuple[int, int]]]:
    """The compiled update, selection and loop (:mod:`crsaet.planning.swarm`, loaded once)."""
    from crsaet.planning import swarm

    return swarm.swarm_move, swarm.swarm_select, swarm.iterate
