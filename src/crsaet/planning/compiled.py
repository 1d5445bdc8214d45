"""The planners' compiled functions (imported on first use only).

Importing this module imports numba and loads the functions from numba's on-disk cache (or
compiles them, on a first run on the machine): the DC-RTO objective pass of
:mod:`crsaet.planning.kernel` (where the layouts of the arrays it reads and the rules it follows
to round like numpy are documented), and the pieces of C2 around numpy's exponentials. Each
does numpy's floating-point operations in numpy's order, so the results are the same bits.
The particle swarm's compiled loop is :mod:`crsaet.planning.swarm`.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from crsaet.planning.kernel import (
    BORDER,
    C1,
    C3,
    COS0,
    F_HALF_X,
    F_HALF_Y,
    F_INNER_X,
    F_INNER_Y,
    F_INV_DX,
    F_INV_DY,
    F_INV_STEP,
    F_NEG_ASPECT2,
    F_RHO2,
    F_RHO_Y,
    F_SAFE2,
    F_SCALE,
    F_SHIFT,
    F_SIZE_X,
    F_SIZE_Y,
    F_TOP_NODE,
    F_TWO_ASPECT2,
    F_W3,
    F_W4,
    F_W5,
    F_WA,
    F_WB,
    FIRST,
    GOAL_X,
    GOAL_Y,
    I_FUSED,
    I_HEIGHT,
    I_LAST_NODE,
    I_LOITER,
    I_NEAR_BORDER,
    I_NEAR_UAV,
    I_NEAR_ZONE,
    I_WIDTH,
    I_WORDS,
    JA,
    OFF_X,
    OFF_Y,
    POSE_PSI,
    POSE_X,
    POSE_Y,
    SIN0,
    START,
    TOTAL,
    UNION,
    WORD,
)


@intrinsic
def _fma(typingctx: Any, a: Any, b: Any, c: Any) -> Any:  # pragma: no cover - compiled
    """``a * b + c`` with one rounding (LLVM's ``llvm.fma.f64``)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.fma(*args)

    return sig, codegen


fma: Any = _fma


@numba.njit(cache=True, nogil=True)
def chord_square(k: float, c0: float, c1: float, c2: float, fused: bool) -> float:
    # [1, k, k^2] . [c0, c1, c2] as the BLAS rounds it (pragma: compiled)
    if fused:
        return fma(k * k, c2, fma(k, c1, c0))
    return (c0 + k * c1) + (k * k) * c2


@numba.njit(cache=True, nogil=True)
def chords(coef: Any, rows: int, fused: bool, out: Any) -> None:  # pragma: no cover
    p, _, n = coef.shape
    for q in range(p):
        for k in range(rows):
            for j in range(n):
                out[q, k, j] = chord_square(
                    float(k), coef[q, 0, j], coef[q, 1, j], coef[q, 2, j], fused
                )


@numba.njit(cache=True, nogil=True)
def pairwise(v: Any, n: int) -> float:  # pragma: no cover - compiled
    # numpy's pairwise sum of n <= 128 contiguous values (loops_utils.h.src)
    if n < 8:
        res = -0.0
        for i in range(n):
            res += v[i]
        return res
    r0, r1, r2, r3 = v[0], v[1], v[2], v[3]
    r4, r5, r6, r7 = v[4], v[5], v[6], v[7]
    i = 8
    while i < n - (n % 8):
        r0 += v[i]
        r1 += v[i + 1]
        r2 += v[i + 2]
        r3 += v[i + 3]
        r4 += v[i + 4]
        r5 += v[i + 5]
        r6 += v[i + 6]
        r7 += v[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += v[i]
        i += 1
    return res


@numba.njit(cache=True, nogil=True)
def clip_index(v: float, wc: int) -> int:  # pragma: no cover - compiled
    # np.minimum(np.fmax(v, 0.0), wc).astype(np.int64)
    if not v > 0.0:
        return 0
    if v >= wc:
        return wc
    return int(v)


@numba.njit(cache=True, nogil=True)
def maximum(a: float, b: float) -> float:  # pragma: no cover - compiled
    # np.maximum: NaN if either is NaN
    return a if (a >= b or a != a) else b


@numba.njit(cache=True, nogil=True)
def minimum(a: float, b: float) -> float:  # pragma: no cover - compiled
    # np.minimum: NaN if either is NaN
    return a if (a <= b or a != a) else b


@numba.njit(cache=True, nogil=True)
def evaluate(
    dpsi: Any,
    consts: Any,
    table: Any,
    fpar: Any,
    ipar: Any,
    prefix: Any,
    padded: Any,
    others: Any,
    pairs: Any,
    near: Any,
    zones: Any,
    loiter: Any,
    out: Any,
    states: Any,
) -> int:  # pragma: no cover - compiled
    n, p = dpsi.shape
    wc = ipar[I_WIDTH]
    height = ipar[I_HEIGHT]
    last = height - 1
    fused = ipar[I_FUSED] != 0
    nan = np.nan
    xs = np.empty((p, n))
    ys = np.empty((p, n))
    top = np.empty(n)
    span = -1.0e300
    # ---- motion (PlanningMotion.local, rollout_steps), C1, window coordinates
    for j in range(n):
        x = consts[POSE_X, j]
        y = consts[POSE_Y, j]
        psi = consts[POSE_PSI, j]
        c = consts[COS0, j]
        sn = consts[SIN0, j]
        states[0, 0, j] = x
        states[1, 0, j] = y
        states[2, 0, j] = psi
        c1 = 0.0
        lo_y = 0.0
        hi_y = 0.0
        for q in range(p):
            d = dpsi[j, q]
            if d != d:
                return -1  # NaN commands: left to the reference
            c1 += abs(d)
            s = d * fpar[F_SCALE]
            s += fpar[F_SHIFT]
            if s < 0.0:
                s = 0.0
            if s > fpar[F_TOP_NODE]:
                s = fpar[F_TOP_NODE]
            i = int(s)
            if i > ipar[I_LAST_NODE]:
                i = ipar[I_LAST_NODE]
            s -= i
            dx = table[3, i] * s + table[0, i]
            dy = table[4, i] * s + table[1, i]
            dh = table[5, i] * s + table[2, i]
            if q > 0:  # the start heading's are the batch's
                c = np.cos(psi)
                sn = np.sin(psi)
            x, y = x + c * dx - sn * dy, y + sn * dx + c * dy
            psi = psi + dh
            states[0, q + 1, j] = x
            states[1, q + 1, j] = y
            states[2, q + 1, j] = psi
            u = x * fpar[F_INV_DX] - consts[OFF_X, j]
            v = y * fpar[F_INV_DY] - consts[OFF_Y, j]
            xs[q, j] = u
            ys[q, j] = v
            if u != u or v != v:
                return -1  # NaN positions: left to the reference
            if q == 0 or v < lo_y:
                lo_y = v
            if q == 0 or v > hi_y:
                hi_y = v
        out[C1, j] = c1
        t = np.ceil(lo_y - fpar[F_RHO_Y])
        if t < 0.0:
            t = 0.0
        if t > last:
            t = last
        b = np.floor(hi_y + fpar[F_RHO_Y])
        if b > last:
            b = last
        top[j] = t
        if j == 0 or b - t > span:
            span = b - t
    rows = max(1, int(span) + 1)
    if rows < 2 or n < 2:
        return -1  # shapes on which numpy rounds otherwise: left to the reference
    # ---- J_T + J_F: union-of-footprints sums (CoverageWindow.union_sum)
    c2 = fpar[F_NEG_ASPECT2]
    a_max = np.empty(rows)
    b_max = np.empty(rows)
    a_min = np.empty(rows)
    b_min = np.empty(rows)
    hh = np.empty(rows)
    h0 = np.empty((p, rows))
    h1 = np.empty((p, rows))
    prod = np.empty(wc)
    words = ipar[I_WORDS]
    one = np.int64(1)
    unions = np.zeros(words, dtype=np.int64)
    for j in range(n):
        a_max[:] = nan
        b_max[:] = nan
        a_min[:] = nan
        b_min[:] = nan
        for q in range(p):
            yq = ys[q, j] - top[j]
            c0 = (yq * yq) * c2 + fpar[F_RHO2]
            c1 = yq * fpar[F_TWO_ASPECT2]
            s0 = wc - xs[q, j]
            s1 = xs[q, j] + 1.0
            # the squared half-chords, then their ends (NaN where the disc misses
            # the row); branch-free loops over the rows, which vectorise
            if fused:
                for k in range(rows):
                    kf = float(k)
                    hh[k] = fma(kf * kf, c2, fma(kf, c1, c0))
            else:
                for k in range(rows):
                    kf = float(k)
                    hh[k] = (c0 + kf * c1) + (kf * kf) * c2
            for k in range(rows):
                h = np.sqrt(hh[k])
                e0 = h + s0
                e1 = h + s1
                h0[q, k] = e0
                h1[q, k] = e1
                # np.fmax / np.fmin over the discs: NaN only where every one is NaN
                m = a_max[k]
                a_max[k] = e0 if (e0 > m or m != m) else m
                m = b_max[k]
                b_max[k] = e1 if (e1 > m or m != m) else m
                m = a_min[k]
                a_min[k] = e0 if (e0 < m or m != m) else m
                m = b_min[k]
                b_min[k] = e1 if (e1 < m or m != m) else m
        first = int(consts[FIRST, j]) + int(top[j])
        total = 0.0
        for k in range(rows):
            lo = wc - clip_index(a_max[k], wc)
            hi = clip_index(b_max[k], wc)
            sure = (wc - clip_index(a_min[k], wc)) < clip_index(b_min[k], wc) or hi <= lo
            if hi < lo:
                hi = lo
            row = first + k
            base = row * (wc + 1)
            val = prefix[base + hi] - prefix[base + lo]
            if not sure:
                gap = False
                for w in range(words):
                    u = np.int64(0)
                    for q in range(p):
                        a = wc - clip_index(h0[q, k], wc)
                        bq = clip_index(h1[q, k], wc)
                        if bq < a:
                            bq = a
                        if words > 1:
                            a = min(max(a - w * WORD, 0), WORD)
                            bq = min(max(bq - w * WORD, 0), WORD)
                        u |= (one << bq) - (one << a)
                    low, high = lo, hi
                    if words > 1:
                        low = min(max(lo - w * WORD, 0), WORD)
                        high = min(max(hi - w * WORD, 0), WORD)
                    if u != (one << high) - (one << low):
                        gap = True
                    unions[w] = u
                if gap:
                    val = 0.0
                    for w in range(words):
                        col0 = w * WORD
                        m = min(wc, col0 + WORD) - col0
                        u = unions[w]
                        for cc in range(m):
                            prod[cc] = float((u >> cc) & 1) * padded[row, col0 + cc]
                        val += 0.0 + pairwise(prod, m)
            total += val
        out[UNION, j] = total
    # ---- C2: is any candidate within D_safe of a neighbour (in its sector or not)?
    hits = 0
    if ipar[I_NEAR_UAV] != 0:
        nj = others.shape[2]
        for ci in range(near.shape[0]):
            j = near[ci]
            for q in range(p):
                for o in range(nj):
                    if pairs[ci, o]:
                        rx = states[0, q, j] - others[0, q, o]
                        ry = states[1, q, j] - others[1, q, o]
                        d2 = rx * rx + ry * ry
                        if d2 <= fpar[F_SAFE2] and d2 > 0.0:
                            hits += 1
    # ---- C3 (zone_cost / segment_distances), B (border_cost), J_A, the total
    nz = zones.shape[0]
    for j in range(n):
        c3 = 0.0
        if ipar[I_NEAR_ZONE] != 0:
            for f in range(nz):
                for q in range(p):
                    ax = states[0, q, j]
                    ay = states[1, q, j]
                    ux = states[0, q + 1, j] - ax
                    uy = states[1, q + 1, j] - ay
                    seg2 = ux * ux + uy * uy
                    inv = 1.0 / seg2 if seg2 > 0.0 else 0.0
                    ox = zones[f, 0] - ax
                    oy = zones[f, 1] - ay
                    t = (ox * ux + oy * uy) * inv
                    if t < 0.0:
                        t = 0.0
                    if t > 1.0:
                        t = 1.0
                    ox -= t * ux
                    oy -= t * uy
                    d = zones[f, 2] - np.sqrt(ox * ox + oy * oy)
                    if d < 0.0:
                        d = 0.0
                    c3 += d
        out[C3, j] = c3
        bord = 0.0
        if ipar[I_NEAR_BORDER] != 0:
            for q in range(1, p + 1):
                x = states[0, q, j]
                y = states[1, q, j]
                ex = maximum(maximum(-x, x - fpar[F_SIZE_X]), 0.0)
                ey = maximum(maximum(-y, y - fpar[F_SIZE_Y]), 0.0)
                bord += np.hypot(ex, ey)
            if ipar[I_LOITER] != 0:
                x = states[0, p, j]
                y = states[1, p, j]
                psi = states[2, p, j]
                c = np.cos(psi)
                sn = np.sin(psi)
                reach = 0.0
                for i in range(2):
                    cx = x + c * loiter[i, 0] - sn * loiter[i, 1]
                    cy = y + sn * loiter[i, 0] + c * loiter[i, 1]
                    cx = abs(cx - fpar[F_HALF_X]) - fpar[F_INNER_X]
                    cy = abs(cy - fpar[F_HALF_Y]) - fpar[F_INNER_Y]
                    r = maximum(maximum(cx, cy), 0.0)
                    reach = r if i == 0 else minimum(reach, r)
                bord += reach
        out[BORDER, j] = bord
        gx = consts[GOAL_X, j]
        gy = consts[GOAL_Y, j]
        has = gx == gx
        if not has:
            gx = 0.0
            gy = 0.0
        end = np.hypot(states[0, p, j] - gx, states[1, p, j] - gy)
        ja = (consts[START, j] - end) * (fpar[F_INV_STEP] if has else 0.0)
        out[JA, j] = ja
        total = out[UNION, j]
        total -= fpar[F_W3] * out[C1, j]
        if ipar[I_NEAR_UAV] != 0:
            total -= fpar[F_W4] * 0.0
        if ipar[I_NEAR_ZONE] != 0:
            total -= fpar[F_W5] * c3
        if ipar[I_NEAR_BORDER] != 0:
            total -= fpar[F_WB] * bord
        total += fpar[F_WA] * ja
        out[TOTAL, j] = total
    return hits


# --------------------------------------------------------------------------- C2 pieces
@numba.njit(cache=True, nogil=True)
def repulsion_hits(
    states: Any, others: Any, pairs: Any, near: Any, safe2: float, count: int
) -> Any:  # pragma: no cover - compiled
    """The (step, near candidate, neighbour) triples within D_safe, in C order, as
    ``collision_cost`` finds them: their cells ``q m + c``, ``r = p_i - p_j`` and ``|r|``."""
    p = states.shape[1] - 1
    m = near.shape[0]
    nj = others.shape[2]
    cell = np.empty(count, dtype=np.int64)
    rx = np.empty(count)
    ry = np.empty(count)
    dist = np.empty(count)
    h = 0
    for q in range(p):
        for ci in range(m):
            j = near[ci]
            for o in range(nj):
                if pairs[ci, o]:
                    dx = states[0, q, j] - others[0, q, o]
                    dy = states[1, q, j] - others[1, q, o]
                    d2 = dx * dx + dy * dy
                    if d2 <= safe2 and d2 > 0.0:
                        cell[h] = q * m + ci
                        rx[h] = dx
                        ry[h] = dy
                        dist[h] = np.sqrt(d2)
                        h += 1
    return cell, rx, ry, dist


@numba.njit(cache=True, nogil=True)
def repulsion_forces(
    states: Any,
    near: Any,
    cell: Any,
    rx: Any,
    ry: Any,
    dist: Any,
    decayed: Any,
    gain: float,
    cos_sector: float,
) -> Any:  # pragma: no cover - compiled
    """``F_q`` ``(P, m)`` of the near candidates from the hits and ``exp(-omega D / D_safe)``
    (numpy's, passed in): the sector test, the weights and ``np.bincount``'s sums."""
    p = states.shape[1] - 1
    m = near.shape[0]
    fx = np.zeros((p, m))
    fy = np.zeros((p, m))
    for h in range(cell.shape[0]):
        q = cell[h] // m
        psi = states[2, q, near[cell[h] % m]]
        ahead = -(rx[h] * np.cos(psi) + ry[h] * np.sin(psi)) >= cos_sector * dist[h]
        w = gain * decayed[h] / dist[h] if ahead else 0.0
        fx[q, cell[h] % m] += rx[h] * w
        fy[q, cell[h] % m] += ry[h] * w
    return fx, fy


@numba.njit(cache=True, nogil=True)
def repulsion_total(
    states: Any,
    near: Any,
    fx: Any,
    fy: Any,
    fmag: Any,
    grown: Any,
    fpar: Any,
    ipar: Any,
    out: Any,
) -> None:  # pragma: no cover - compiled
    """C2 of the near candidates from ``|F_q|`` and ``expm1(|F_q|)`` (numpy's, passed in),
    then every candidate's total with C2 (``PlanningObjective._combine``'s order)."""
    p = states.shape[1] - 1
    m = near.shape[0]
    n = out.shape[1]
    c2 = np.zeros(n)
    terms = np.empty(p)
    for ci in range(m):
        j = near[ci]
        for q in range(p):
            ux = states[0, q + 1, j] - states[0, q, j]
            uy = states[1, q + 1, j] - states[1, q, j]
            denom = fmag[q, ci] * np.hypot(ux, uy)
            cos = (ux * fx[q, ci] + uy * fy[q, ci]) / denom if denom > 0.0 else 1.0
            terms[q] = grown[q, ci] * (1.0 - cos) * 0.5
        if m == 1:  # numpy sums one column pairwise
            c2[j] = 0.0 + pairwise(terms, p)
        else:
            s = 0.0
            for q in range(p):
                s += terms[q]
            c2[j] = s
    for j in range(n):
        total = out[UNION, j]
        total -= fpar[F_W3] * out[C1, j]
        total -= fpar[F_W4] * c2[j]
        if ipar[I_NEAR_ZONE] != 0:
            total -= fpar[F_W5] * out[C3, j]
        if ipar[I_NEAR_BORDER] != 0:
            total -= fpar[F_WB] * out[BORDER, j]
        total += fpar[F_WA] * out[JA, j]
        out[TOTAL, j] = total


@numba.njit(cache=True, nogil=True)
def plan_margins(
    path: Any,
    centres: Any,
    step: Any,
    centre: Any,
    others: Any,
    step_offset: float,
    circle2: float,
    distance: float,
) -> tuple[Any, Any]:  # pragma: no cover - compiled
    """The plan margins of :meth:`crsaet.planning.separation.SeparationRound.margins`:
    ``(path, centres, step, centre, others, step_offset, circle2, distance) -> (sep (2, m),
    steps (m,))``.

    The numpy form's operations in its order, without ``fastmath``: per candidate ``c``,
    the smallest :func:`~crsaet.planning.separation.segment_origin_distance` between its
    step and each other UAV's committed step (relative positions at equal samples), minus
    ``step_offset``; per circle ``d``, the smallest distance between its loiter centre and
    the others' centres, minus ``circle2``, minus ``distance``; then the smaller of the two
    (a NaN wins every minimum, as in numpy).
    """
    m, samples = path.shape[0], path.shape[1]
    steps = np.empty(m)
    sep = np.empty((2, m))
    for c in range(m):
        best = np.inf
        for j in others:
            a0 = path[c, 0, 0] - step[j, 0, 0]
            a1 = path[c, 0, 1] - step[j, 0, 1]
            for q in range(1, samples):
                b0 = path[c, q, 0] - step[j, q, 0]
                b1 = path[c, q, 1] - step[j, q, 1]
                u0 = b0 - a0
                u1 = b1 - a1
                uu = u0 * u0 + u1 * u1
                t = -(a0 * u0 + a1 * u1) / (uu if uu > 0.0 else 1.0)
                t = min(max(t, 0.0), 1.0)
                p0 = a0 + t * u0
                p1 = a1 + t * u1
                dist = np.sqrt(p0 * p0 + p1 * p1)
                if dist < best or dist != dist:  # a NaN wins, as in numpy's min
                    best = dist
                a0, a1 = b0, b1
        steps[c] = best - step_offset
        for d in range(2):
            gap = np.inf
            for j in others:
                r0 = centres[d, c, 0] - centre[j, 0]
                r1 = centres[d, c, 1] - centre[j, 1]
                g = np.sqrt(r0 * r0 + r1 * r1)
                if g < gap or g != g:
                    gap = g
            v = gap - circle2 - distance
            sep[d, c] = steps[c] if steps[c] < v or steps[c] != steps[c] else v
    return sep, steps
