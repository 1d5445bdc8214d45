"""The separation round's compiled decisions on single commands (imported on first use).

Importing this module imports numba and loads :func:`primed_round` from numba's on-disk
cache (or compiles it, on a first run on the machine). It takes the comparisons of
:meth:`crsaet.planning.separation.SeparationRound.decide` on one candidate without a
fallback, on the margins of :func:`crsaet.planning.compiled.plan_margins` and the zone
clearances numpy computed, so its decisions and commitments are the numpy form's. numba's
cache checks this file only: after an edit of ``plan_margins``, clear the cache
(docs/architecture.md, "Compiled kernels and numba's cache").
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from crsaet.planning.compiled import plan_margins


@numba.njit(cache=True, nogil=True)
def primed_round(
    start: int,
    uavs: Any,
    skip: Any,
    zone_clear: Any,
    zone_circle: Any,
    near: Any,
    notify: Any,
    delivered: Any,
    all_delivered: bool,
    direction: Any,
    loiter_commands: Any,
    commands: Any,
    path: Any,
    centres: Any,
    step: Any,
    centre: Any,
    step_offset: float,
    circle2: float,
    distance: float,
) -> int:  # pragma: no cover - compiled
    """Decide rows ``start, ...`` of ``uavs`` (not ``skip``) on their primed commands.

    Per row ``r`` (UAV ``i``), as ``SeparationRound._decide_one``: circle ``d`` passes when
    the step's zone clearance ``zone_clear[r]``, the circle's ``zone_circle[d, r]`` and the
    plan margin against the UAVs ``near[i]`` (``plan_margins`` of the primed ``path[r]``
    and ``centres[:, r]`` against the committed ``step`` and ``centre``) are all >= 0;
    where a neighbour within notify range would miss the plan (``delivered``), only the
    held circle passes, and only if the command is its loiter command (``np.isclose``,
    ``atol=1e-12``). The passing circle with the larger margin (``min`` of the two, ties:
    left) is committed into ``step``, ``centre`` and ``direction``.

    Returns:
        The first row where no circle passes (nothing committed), or ``uavs.size``.
    """
    u = uavs.shape[0]
    n = near.shape[0]
    others = np.empty(n, dtype=np.intp)
    inf = np.inf
    for r in range(start, u):
        if skip[r]:
            continue
        i = uavs[r]
        k = 0
        for j in range(n):
            if near[i, j]:
                others[k] = j
                k += 1
        s0, s1 = inf, inf
        if k > 0:
            sep, _ = plan_margins(
                path[r : r + 1], centres[:, r : r + 1], step, centre, others[:k],
                step_offset, circle2, distance,
            )  # fmt: skip
            s0, s1 = sep[0, 0], sep[1, 0]
        clear, z0, z1 = zone_clear[r], zone_circle[0, r], zone_circle[1, r]
        ok0 = clear >= 0.0 and z0 >= 0.0 and s0 >= 0.0
        ok1 = clear >= 0.0 and z1 >= 0.0 and s1 >= 0.0
        if not all_delivered:
            reached = True
            for j in range(n):
                if notify[i, j] and not delivered[i, j]:
                    reached = False
            if not reached:
                held = direction[i]
                fb = loiter_commands[held]
                x = commands[r]
                close = abs(x - fb) <= 1e-12 + 1e-05 * abs(fb) or x == fb
                ok0 = ok0 and close and held == 0
                ok1 = ok1 and close and held == 1
        if not (ok0 or ok1):
            return r
        score0 = z0 if z0 < s0 else s0  # Python's min(s0, z0)
        score1 = z1 if z1 < s1 else s1
        d = 1 if ok1 and (not ok0 or score1 > score0) else 0
        step[i] = path[r]
        centre[i] = centres[d, r]
        direction[i] = d
    return u
