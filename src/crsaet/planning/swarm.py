"""The particle swarm's compiled functions (imported on first use only).

The velocity and position update and the best selection of :func:`crsaet.planning.pso.maximise`,
and :func:`iterate`, which runs its iterations with the DC-RTO objective pass
(:func:`crsaet.planning.compiled.evaluate`) in one compiled loop: no Python between the
iterations, until the pass needs numpy (a candidate within ``D_safe`` of a neighbour, whose
C2 takes numpy's exponentials, or NaN commands) and returns to the caller. Each does numpy's
floating-point operations in numpy's order, so the results are the same bits.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from crsaet.planning.compiled import evaluate as _evaluate
from crsaet.planning.compiled import maximum, minimum
from crsaet.planning.kernel import TOTAL

evaluate: Any = _evaluate  # called with its arguments unpacked from a tuple


@numba.njit(cache=True, nogil=True)
def swarm_move(
    x: Any,
    v: Any,
    r: Any,
    pbest: Any,
    gbest: Any,
    inertia: float,
    cognitive: float,
    social: float,
    vmax: float,
    bound: float,
) -> None:  # pragma: no cover - compiled
    """One velocity and position update of :func:`crsaet.planning.pso.maximise`, in place."""
    n_uav, n_p, dim = x.shape
    for u in range(n_uav):
        for i in range(n_p):
            for d in range(dim):
                xi = x[u, i, d]
                vi = v[u, i, d] * inertia
                vi = vi + (cognitive * r[0, u, i, d]) * (pbest[u, i, d] - xi)
                vi = vi + (social * r[1, u, i, d]) * (gbest[u, d] - xi)
                vi = minimum(maximum(vi, -vmax), vmax)
                xi = xi + vi
                vi = vi * (1.0 if abs(xi) < bound else 0.0)  # absorbed by a bound
                x[u, i, d] = minimum(maximum(xi, -bound), bound)
                v[u, i, d] = vi


@numba.njit(cache=True, nogil=True)
def swarm_select(
    f: Any, x: Any, pbest: Any, pval: Any, gbest: Any, gval: Any
) -> None:  # pragma: no cover - compiled
    """Personal and swarm bests after an evaluation ``f`` (NaN counts as -inf), in place."""
    n_uav, n_p, dim = x.shape
    for u in range(n_uav):
        for i in range(n_p):
            fi = f[u, i]
            if fi != fi:
                fi = -np.inf
            if fi > pval[u, i]:
                for d in range(dim):
                    pbest[u, i, d] = x[u, i, d]
            pval[u, i] = maximum(pval[u, i], fi)
        g = 0  # np.argmax: the first of the largest
        for i in range(1, n_p):
            if pval[u, i] > pval[u, g]:
                g = i
        for d in range(dim):
            gbest[u, d] = pbest[u, g, d]
        gval[u] = pval[u, g]


@numba.njit(cache=True, nogil=True)
def iterate(
    it: int,
    x: Any,
    v: Any,
    r: Any,
    pbest: Any,
    pval: Any,
    gbest: Any,
    gval: Any,
    history: Any,
    coefs: Any,
    args: Any,
    out: Any,
    states: Any,
) -> tuple[int, int]:  # pragma: no cover - compiled
    """Iterations ``it, it + 1, ...`` of the swarm, each a move (after the first), the
    objective pass :func:`~crsaet.planning.compiled.evaluate` on ``x`` (with the pass's
    other arguments ``args``) into ``out``/``states``, and the selection.

    Returns ``(it, hits)``: ``hits`` 0 when every iteration is done (``it`` their number);
    otherwise iteration ``it`` is moved and its pass returned ``hits`` (> 0: C2 to add,
    < 0: left to the reference), its selection left to the caller, who resumes at ``it + 1``.
    """
    n_uav, n_p, dim = x.shape
    flat = x.reshape(n_uav * n_p, dim)
    iterations = history.shape[0]
    while it < iterations:
        if it > 0:
            swarm_move(x, v, r[it - 1], pbest, gbest, *coefs)
        hits = evaluate(flat, *args, out, states)
        if hits != 0:
            return it, hits
        swarm_select(out[TOTAL].reshape(n_uav, n_p), x, pbest, pval, gbest, gval)
        history[it] = gval
        it += 1
    return it, 0
