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
needs numpy. The swarms of the UAVs are independent, so that loop runs on parts of the fleet
on the threads of :mod:`crsaet.parallel` (from :data:`SWARM_WORK`), with the same values.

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
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet import parallel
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

SWARM_WORK = 2 * _DEFAULTS.particles * _DEFAULTS.iterations
"""Swarms x particles x iterations from which the swarms are split over the threads (two
swarms of the default size: about 1 ms each, against tens of microseconds for a hand-off)."""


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
    parts = _swarm_passes(objective, n_uav, particles, iterations, dim)
    if parts:
        # The iterations in one compiled loop (crsaet.planning.swarm.iterate), back here
        # only for an evaluation that needs numpy. The random numbers of every iteration
        # are drawn at once: the same numbers as one draw per iteration.
        r = rng.random((iterations - 1, 2, *shape))
        finish = objective.finish  # type: ignore[attr-defined]

        def swarms(a: int, b: int) -> None:
            """The swarms of UAVs ``a:b``, on their slices of the arrays."""
            rows, (args, out, states) = parts[(a, b)]
            xs, pb, pv, gb, gv, hist = (
                x[a:b],
                pbest[a:b],
                pval[a:b],
                gbest[a:b],
                gval[a:b],
                history[:, a:b],
            )
            it = 0
            while True:
                it, hits = iterate(
                    it, xs, v[a:b], r[:, :, a:b], pb, pv, gb, gv, hist, coefs, args, out, states
                )
                if hits == 0:
                    break
                select(_checked(finish(xs, rows, hits, out, states), xs), xs, pb, pv, gb, gv)
                hist[it] = gv
                it += 1

        parallel.run(swarms, list(parts))
    else:
        select(_values(objective, x), x, pbest, pval, gbest, gval)
        history[0] = gval
        for it in range(1, iterations):
            r = rng.random((2, *shape))
            move(x, v, r, pbest, gbest, *coefs)
            select(_values(objective, x), x, pbest, pval, gbest, gval)
            history[it] = gval
    return PsoResult(
        best=gbest.copy(),
        value=gval.copy(),
        iterations=iterations,
        evaluations=n_uav * particles * iterations,
        history=history,
    )


def _swarm_passes(
    objective: Objective, n_uav: int, particles: int, iterations: int, dim: int
) -> dict[tuple[int, int], tuple[NDArray[np.intp] | None, tuple[Any, F64, F64]]]:
    """The objective's compiled passes (``swarm_pass``) by range of UAVs, {} without one.

    The UAVs' swarms are independent, and a candidate's value does not depend on the other
    candidates of its pass, so the swarms are split over the threads (:mod:`crsaet.parallel`,
    from :data:`SWARM_WORK`) with the same values; a part whose pass the objective would
    not compile keeps the fleet in one pass.
    """
    fused = getattr(objective, "swarm_pass", None)
    if fused is None:
        return {}
    ranges = parallel.spans(n_uav, particles * iterations, SWARM_WORK)
    if len(ranges) > 1:
        split = {(a, b): np.arange(a, b) for a, b in ranges}
        parts = {
            r: (rows, fused(rows.size, particles, dim, rows=rows)) for r, rows in split.items()
        }
        if all(p is not None for _, p in parts.values()):
            return parts  # type: ignore[return-value]
    whole = fused(n_uav, particles, dim)
    return {} if whole is None else {(0, n_uav): (None, whole)}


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
