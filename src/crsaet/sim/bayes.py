"""The compiled Bayes update of fusion (imported on first use: imports numba).

:func:`bayes` is :meth:`BeliefMaps.apply_sums <crsaet.belief.maps.BeliefMaps.apply_sums>`
(the end of :meth:`BeliefMaps.fuse <crsaet.belief.maps.BeliefMaps.fuse>`): the same
floating-point operations in the same order, without ``fastmath``, with numpy's own
``log``, ``log1p`` and ``tanh`` loops (:mod:`crsaet.geometry.ufunc_loops`), so the maps are
the reference's bit for bit (tests/sim/test_kernels.py). The caller checks the keys
(``crsaet.sim.kernels.fuse``): the kernel does not check bounds. numba's cache checks this
file only: after an edit of :func:`crsaet.geometry.ufunc_loops.call1`, clear the cache.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from crsaet.geometry.ufunc_loops import call1

LOOPS = ("log", "log1p", "tanh")
"""The rows of the table :func:`bayes` takes (:func:`crsaet.geometry.ufunc_loops.loops`)."""
LOG, LOG1P, TANH = 0, 1, 2


@numba.njit(cache=True, nogil=True)
def bayes(
    prob: Any,
    unc: Any,
    idx: Any,
    delta: Any,
    rows: Any,
    eta: float,
    p_min: float,
    p_max: float,
    table: Any,
) -> None:  # pragma: no cover - compiled
    """The Bayes update of the sorted flat (UAV, cell) keys ``idx`` of the C-contiguous
    ``prob`` by their summed log-likelihood ratios ``delta``, clamped to ``[p_min, p_max]``
    (``P_MIN``, ``P_MAX`` of :mod:`crsaet.belief.maps`, given, so that no constant of
    another file is cached here), and the decay of ``unc`` in the rows ``rows``, with the
    loops ``table`` of :data:`LOOPS`.
    """
    n = idx.shape[0]
    flat_p = prob.reshape(-1)
    flat_u = unc.reshape(-1)
    p = np.empty(n)
    q = np.empty(n)
    for t in range(n):
        v = min(max(flat_p[idx[t]], p_min), p_max)
        p[t] = v
        q[t] = -v
    lp = np.empty(n)
    call1(table[LOG, 0], table[LOG, 1], p, lp)  # logit(p) = log(p) - log1p(-p)
    call1(table[LOG1P, 0], table[LOG1P, 1], q, p)
    for t in range(n):
        q[t] = 0.5 * ((lp[t] - p[t]) + delta[t])  # sigmoid's tanh argument
    call1(table[TANH, 0], table[TANH, 1], q, lp)
    seen = np.empty(n)
    for t in range(n):
        flat_p[idx[t]] = min(max(0.5 * (1.0 + lp[t]), p_min), p_max)
        seen[t] = flat_u[idx[t]] * eta
    keep = 1.0 - eta
    for i in rows:
        for c in range(unc.shape[1]):
            unc[i, c] *= keep
    for t in range(n):
        flat_u[idx[t]] = seen[t]
