"""The separation round's compiled opening and decisions (imported on first use).

Importing this module imports numba and loads its kernels from numba's on-disk cache (or
compiles them, on a first run on the machine):

- :func:`round_links`: the round's conflict and notify graphs
  (:class:`~crsaet.planning.separation.SeparationRound`'s ``near`` and ``notify``);
- :func:`guard_paths`: the committed plans' steps and loiter centres;
- :func:`zone_near`, :func:`step_clearance`, :func:`circle_clearance`: the zone guard's
  checks (:class:`~crsaet.planning.safety.ZoneGuard`), with numpy's own ``hypot``, ``cos``
  and ``sin`` loops (:mod:`crsaet.geometry.ufunc_loops`);
- :func:`unhindered`: the UAVs :meth:`SeparationRound.commit_unhindered
  <crsaet.planning.separation.SeparationRound.commit_unhindered>` commits;
- :func:`primed_round`: the comparisons of
  :meth:`crsaet.planning.separation.SeparationRound.decide` on one candidate without a
  fallback, on the margins of :func:`crsaet.planning.compiled.plan_margins` and the zone
  clearances numpy computed.

The same operations as the numpy forms in their order, without ``fastmath``, so the graphs,
decisions and commitments are the numpy forms' (tests/planning/test_compiled_round.py,
tests/planning/test_separation.py). numba's cache checks this file only: after an edit of
``plan_margins``, :mod:`crsaet.geometry.lookup` or :func:`crsaet.geometry.ufunc_loops.call1`
/ ``call2``, clear the cache
(docs/architecture.md, "Compiled kernels and numba's cache").
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from crsaet.geometry.lookup import poses
from crsaet.geometry.ufunc_loops import call1, call2
from crsaet.planning.compiled import plan_margins

LOOPS = ("hypot", "cos", "sin")
"""The rows of the table :func:`zone_near`, :func:`circle_clearance` and
:func:`guard_paths` take (:func:`crsaet.geometry.ufunc_loops.loops`)."""
HYPOT, COS, SIN = 0, 1, 2


@numba.njit(cache=True, nogil=True)
def guard_paths(
    a: Any,
    max_turn: float,
    break_hi: Any,
    start: Any,
    inv_width: Any,
    last: Any,
    offset: Any,
    q: Any,
    node: Any,
    slope: Any,
    loiter_centers: Any,
    out: Any,
    centres: Any,
    step_table: Any,
    table: Any,
) -> bool:  # pragma: no cover - compiled
    """:meth:`SeparationGuard.paths <crsaet.planning.separation.SeparationGuard.paths>`:
    ``out`` ``(k, S + 1, 3)`` the steps of the commands ``a`` from the poses ``q`` (the step
    model's look-up, :func:`crsaet.geometry.lookup.poses` with its loops ``step_table``) and
    ``centres`` ``(2, k, 2)`` the loiter centres ``loiter_centers`` ``(2, 2)`` composed with
    the end poses (``x + c lx - s ly``, ``y + s lx + c ly``; numpy's ``cos`` and ``sin`` of
    the strided end headings, from ``table``). False at a NaN command (nothing complete)."""
    if not poses(a, max_turn, break_hi, start, inv_width, last, offset, q, node, slope, out,
                 step_table):  # fmt: skip
        return False
    k, last_sample = out.shape[0], out.shape[1] - 1
    c, s = np.empty(k), np.empty(k)
    call1(table[COS, 0], table[COS, 1], out[:, last_sample, 2], c)
    call1(table[SIN, 0], table[SIN, 1], out[:, last_sample, 2], s)
    for d in range(2):
        lx, ly = loiter_centers[d, 0], loiter_centers[d, 1]
        for t in range(k):
            x, y = out[t, last_sample, 0], out[t, last_sample, 1]
            centres[d, t, 0] = x + c[t] * lx - s[t] * ly
            centres[d, t, 1] = y + s[t] * lx + c[t] * ly
    return True


@numba.njit(cache=True, nogil=True)
def round_links(
    poses: Any,
    active: Any,
    neighbours: Any,
    conflict_range: float,
    notify_range: float,
    near: Any,
    notify: Any,
) -> None:  # pragma: no cover - compiled
    """Fill ``near`` and ``notify`` ``(n, n)``: linked active pairs (``neighbours``, not
    the diagonal) whose distance ``sqrt(dx^2 + dy^2)`` (``np.linalg.norm``'s computation)
    is within ``conflict_range`` and ``notify_range``."""
    n = poses.shape[0]
    for i in range(n):
        for j in range(n):
            if i == j or not (neighbours[i, j] and active[i] and active[j]):
                near[i, j] = False
                notify[i, j] = False
                continue
            dx = poses[i, 0] - poses[j, 0]
            dy = poses[i, 1] - poses[j, 1]
            d = np.sqrt(dx * dx + dy * dy)
            near[i, j] = d <= conflict_range
            notify[i, j] = d <= notify_range


@numba.njit(cache=True, nogil=True)
def zone_near(
    poses: Any, centers: Any, radius: Any, horizon: float, out: Any, table: Any
) -> None:  # pragma: no cover - compiled
    """``out[i]``: the smallest ``hypot`` distance of pose ``i`` to a zone centre minus
    the zone's radius is within ``horizon`` (NaN propagates, as ``np.min``: then False);
    at least one zone, with the loops ``table`` of :data:`LOOPS`."""
    k, f = poses.shape[0], centers.shape[0]
    dx, dy, d = np.empty(k * f), np.empty(k * f), np.empty(k * f)
    for i in range(k):
        for z in range(f):
            dx[i * f + z] = poses[i, 0] - centers[z, 0]
            dy[i * f + z] = poses[i, 1] - centers[z, 1]
    call2(table[HYPOT, 0], table[HYPOT, 1], dx, dy, d)
    for i in range(k):
        m = d[i * f] - radius[0]
        for z in range(1, f):
            v = d[i * f + z] - radius[z]
            if v < m or np.isnan(v):
                m = v
        out[i] = m <= horizon


@numba.njit(cache=True, nogil=True)
def step_clearance(
    path: Any, centers: Any, radius: Any, sagitta: float, out: Any
) -> None:  # pragma: no cover - compiled
    """``out[r]``: :meth:`ZoneGuard.step_clearance
    <crsaet.planning.safety.ZoneGuard.step_clearance>` of the sampled step ``path[r]``
    ``(S + 1, >= 2)``: the smallest distance from a zone centre to a chord
    (:func:`crsaet.planning.objective.segment_distances`' operations: the foot of the
    perpendicular, ``t`` clamped to [0, 1]) minus the zone's radius, then ``sagitta``; NaN
    propagates, as ``np.min``. At least one zone."""
    k, pieces, f = path.shape[0], path.shape[1] - 1, centers.shape[0]
    for r in range(k):
        low = np.inf
        for z in range(f):
            for q in range(pieces):
                ax, ay = path[r, q, 0], path[r, q, 1]
                ux, uy = path[r, q + 1, 0] - ax, path[r, q + 1, 1] - ay
                seg2 = ux * ux + uy * uy
                inv = 1.0 / seg2 if seg2 > 0.0 else 0.0
                ox, oy = centers[z, 0] - ax, centers[z, 1] - ay
                t = (ox * ux + oy * uy) * inv
                if t < 0.0:  # np.maximum, np.minimum: NaN stays
                    t = 0.0
                if t > 1.0:
                    t = 1.0
                ox -= t * ux
                oy -= t * uy
                d = np.sqrt(ox * ox + oy * oy) - radius[z]
                if d < low or np.isnan(d):
                    low = d
        out[r] = low - sagitta


@numba.njit(cache=True, nogil=True)
def circle_clearance(
    poses: Any,
    loiter_centers: Any,
    loiter_radius: float,
    centers: Any,
    radius: Any,
    slack: float,
    out: Any,
    table: Any,
) -> None:  # pragma: no cover - compiled
    """``out`` ``(2, k)``: :func:`crsaet.geometry.loiter.circle_zone_clearance` of the
    poses ``(k, 3)`` (their loiter centres with numpy's ``cos`` and ``sin`` of the headings
    as given, strided or not; the ``hypot`` distance to every zone centre minus its radius
    and ``loiter_radius``, the smallest, minus ``slack``), with the loops ``table`` of
    :data:`LOOPS`. At least one zone."""
    k, f = poses.shape[0], centers.shape[0]
    c, s = np.empty(k), np.empty(k)
    call1(table[COS, 0], table[COS, 1], poses[:, 2], c)
    call1(table[SIN, 0], table[SIN, 1], poses[:, 2], s)
    n = 2 * k * f
    dx, dy, d = np.empty(n), np.empty(n), np.empty(n)
    for e in range(2):
        lx, ly = loiter_centers[e, 0], loiter_centers[e, 1]
        for t in range(k):
            x, y = poses[t, 0], poses[t, 1]
            cx = x + c[t] * lx - s[t] * ly
            cy = y + s[t] * lx + c[t] * ly
            for z in range(f):
                dx[(e * k + t) * f + z] = cx - centers[z, 0]
                dy[(e * k + t) * f + z] = cy - centers[z, 1]
    call2(table[HYPOT, 0], table[HYPOT, 1], dx, dy, d)
    for e in range(2):
        for t in range(k):
            low = np.inf
            for z in range(f):
                v = d[(e * k + t) * f + z] - radius[z] - loiter_radius
                if v < low or np.isnan(v):
                    low = v
            out[e, t] = low - slack


@numba.njit(cache=True, nogil=True)
def unhindered(
    uavs: Any,
    zone_near: Any,
    near: Any,
    notify: Any,
    delivered: Any,
    all_delivered: bool,
    direction: Any,
    free: Any,
) -> None:  # pragma: no cover - compiled
    """Fill ``free`` ``(u,)``: UAV ``uavs[r]`` has no zone near, no UAV in conflict range
    either way round (``near``'s row and column) and, unless ``all_delivered``, no UAV
    within notify range that would miss its plan; set ``direction`` 0 for each."""
    n = near.shape[0]
    for r in range(uavs.shape[0]):
        i = uavs[r]
        ok = not zone_near[i]
        for j in range(n):
            if not ok:
                break
            if (
                near[i, j]
                or near[j, i]
                or (not all_delivered and notify[i, j] and not delivered[i, j])
            ):
                ok = False
        free[r] = ok
        if ok:
            direction[i] = 0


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
