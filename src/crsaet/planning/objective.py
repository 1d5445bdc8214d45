"""The DC-RTO objective, Eq. 18 of the paper, for batches of candidate horizons (SPEC §7).

For UAV i and a candidate heading-change sequence ``dpsi_0 .. dpsi_{P-1}`` the predicted
positions ``p_1 .. p_P`` (step motion of SPEC §2) define the objective to maximise::

    J = w1 J_T + w2 J_F - w3 C1 - w4 C2 - w5 C3 - w_border B + w_A J_A

- :func:`target_gain` J_T (Eq. 10): sum over the *union* of the horizon footprints of
  ``(1 - xi_m) p_m``, ``xi_m = [p_m >= delta_p]`` (confirmed cells earn nothing).
- :func:`information_gain` J_F (Eq. 11): sum over the same union of ``chi_m p_m``.
- :func:`turn_cost` C1 (Eq. 12): ``sum_q |dpsi_q|``.
- :func:`collision_cost` C2 (Eq. 13-14, SPEC Decision): repulsion from neighbours'
  predicted trajectories, zero unless a neighbour is within D_safe inside the sector
  ``|phi_ij| <= phi_max`` ahead.
- :func:`zone_cost` C3 (Eq. 15-16): ``sum over zones and horizon segments of
  (R_all - d_f)`` where ``d_f < R_all``.
- :func:`border_cost` B (beyond the paper): metres outside the area at the horizon
  positions, plus how far the terminal loiter circle would leave it.
- :func:`assignment_progress` J_A (SPEC §6 Decision): progress towards the assigned goal
  over the horizon, in steps of d; zero without a goal.

Every term is a separate function batched over ``(n_uav, n_particles)`` candidates. The
planners use :class:`PlanningObjective`, built from the step's
:class:`~crsaet.planning.problem.PlanningProblem`, which prepares what depends only on the
step (the local windows of the maps, the neighbours' predictions) once and then evaluates
whole swarms. Two devices make it fast:

- **Local windows and row intervals.** A horizon's reach is ``P d + R_s`` (1175 m, ~41
  cells), so each UAV's prior and uncertainty maps are cut once per step to a ``41 x 41``
  window (:class:`~crsaet.planning.coverage.ReachWindow`), the weights are computed there
  (they are elementwise, so equal to the full-map values) and summed with row prefix
  sums. In every window row a footprint disc covers one interval of columns; the
  union of a horizon's discs is computed per row as bit masks (one 64-bit word per row),
  and a row whose union is one interval (almost all rows) is summed with two prefix-sum
  look-ups. Rows with a gap fall back to an exact bitwise sum. Because J_T and J_F sum over
  the same union, ``w1 J_T + w2 J_F`` is one union sum of the combined weights
  ``w1 (1 - xi) p + w2 chi p``.
- **Whole-horizon motion.** :class:`~crsaet.planning.motion.PlanningMotion` looks up all P
  step outcomes of a swarm at once in the step model's own table and composes them with
  cumulative sums.

The motion lives in :mod:`crsaet.planning.motion`, the union kernel and its reference in
:mod:`crsaet.planning.coverage`; this module holds the map weights and the terms.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crsaet.planning import kernel as K
from crsaet.planning.coverage import CoverageWindow, ReachWindow, information_gain, target_gain
from crsaet.planning.motion import Loiter
from crsaet.planning.problem import ObjectiveTerms, PlanningProblem

F64 = NDArray[np.float64]


# --------------------------------------------------------------------------- maps
def target_weights(prob: F64, threshold: float) -> F64:
    """Per-cell summand of J_T: ``(1 - xi_m) p_m`` (confirmed cells earn nothing)."""
    return np.where(prob >= threshold, 0.0, prob)


def information_weights(prob: F64, unc: F64) -> F64:
    """Per-cell summand of J_F: ``chi_m p_m``."""
    return np.asarray(unc * prob)


# --------------------------------------------------------------------------- costs
def turn_cost(dpsi: F64) -> F64:
    """C1 (Eq. 12): ``sum_q |dpsi_q|`` [rad] over the last axis (the horizon)."""
    return np.asarray(np.abs(dpsi).sum(axis=-1))


def collision_cost(
    x: F64,
    y: F64,
    psi: F64,
    others_x: F64,
    others_y: F64,
    pairs: NDArray[np.bool_],
    safe_distance: float,
    gain: float,
    decay: float,
    sector: float,
) -> F64:
    """C2 (Eq. 13-14, SPEC Decision): repulsion from neighbours' predicted trajectories.

    At every horizon step q = 0..P-1, neighbour j repels UAV i with
    ``F_ij = k_f exp(-omega_f D_ij / D_safe) (p_i - p_j) / D_ij`` when ``D_ij <= D_safe``
    and j lies inside the sector ``|phi_ij| <= phi_max`` around i's heading (neighbours
    behind are the trailing UAV's business). With ``F_q = sum_j F_ij`` and ``theta_q`` the
    angle between F_q and i's displacement over step q+1::

        C2 = sum_q (exp(|F_q|) - 1) (1 - cos theta_q) / 2

    zero without a neighbour in the sector, zero when the step moves with the force, up to
    ``exp(|F|) - 1`` when it moves straight against it.

    Args:
        x, y, psi: ``(P + 1, N)`` candidate states (row 0 the current pose) [m, m, rad].
        others_x, others_y: ``(P + 1, J)`` the other UAVs' predicted positions [m].
        pairs: ``(N, J)`` True where candidate n's UAV must consider UAV j.
        safe_distance: D_safe [m].
        gain: k_f.
        decay: omega_f, per D_safe.
        sector: phi_max [rad].

    Returns:
        ``(N,)`` costs.
    """
    if others_x.shape[1] == 0 or not pairs.any():
        return np.zeros(x.shape[1])
    p, n = x.shape[0] - 1, x.shape[1]
    rx = x[:p, :, None] - others_x[:p, None, :]  # (P, N, J) from j to i
    ry = y[:p, :, None] - others_y[:p, None, :]
    d2 = rx * rx + ry * ry
    close = (d2 <= safe_distance * safe_distance) & (d2 > 0.0) & pairs[None]
    hit = np.flatnonzero(close)
    if hit.size == 0:
        return np.zeros(n)  # the common case: nobody that close
    # Only the few (step, candidate, neighbour) triples within D_safe are worked on.
    q, c, _ = np.unravel_index(hit, close.shape)
    rx_h, ry_h = rx.reshape(-1)[hit], ry.reshape(-1)[hit]
    dist = np.sqrt(d2.reshape(-1)[hit])
    heading = psi[q, c]
    # j in the sector: angle between i's heading and the direction i -> j (= -r)
    ahead = -(rx_h * np.cos(heading) + ry_h * np.sin(heading)) >= math.cos(sector) * dist
    w = np.where(ahead, gain * np.exp(-decay * dist / safe_distance) / dist, 0.0)
    cell = q * n + c
    fx = np.bincount(cell, rx_h * w, minlength=p * n).reshape(p, n)  # (P, N)
    fy = np.bincount(cell, ry_h * w, minlength=p * n).reshape(p, n)
    fmag = np.hypot(fx, fy)
    ux = x[1:] - x[:-1]
    uy = y[1:] - y[:-1]
    denom = fmag * np.hypot(ux, uy)
    cos = np.divide(ux * fx + uy * fy, denom, out=np.ones_like(denom), where=denom > 0.0)
    return np.asarray((np.expm1(fmag) * (1.0 - cos) * 0.5).sum(axis=0))


def segment_distances(x: F64, y: F64, centers: F64) -> F64:
    """Distance [m] from each zone centre to each horizon segment (Eq. 15).

    Args:
        x, y: ``(P + 1, N)`` horizon positions, row 0 the current position.
        centers: ``(Z, 2)`` zone centres O_f.

    Returns:
        ``(Z, P, N)`` distances ``|O_f - (p_q + t (p_{q+1} - p_q))|``, ``t`` clamped to
        [0, 1] (the foot of the perpendicular).
    """
    ax, ay = x[:-1], y[:-1]
    ux, uy = x[1:] - ax, y[1:] - ay
    seg2 = ux * ux + uy * uy
    inv = np.divide(1.0, seg2, out=np.zeros_like(seg2), where=seg2 > 0.0)
    ox = centers[:, 0, None, None] - ax
    oy = centers[:, 1, None, None] - ay
    t = (ox * ux + oy * uy) * inv
    np.maximum(t, 0.0, out=t)
    np.minimum(t, 1.0, out=t)
    ox -= t * ux
    oy -= t * uy
    ox *= ox
    oy *= oy
    ox += oy
    return np.sqrt(ox, out=ox)


def zone_cost(x: F64, y: F64, centers: F64, cost_radius: F64) -> F64:
    """C3 (Eq. 15-16): ``sum over zones f and horizon segments of (R_all - d_f)^+`` [m].

    Args:
        x, y: ``(P + 1, N)`` horizon positions, row 0 the current position.
        centers: ``(Z, 2)`` zone centres; cost_radius: ``(Z,)`` R_all = R_w + R_m [m].

    Returns:
        ``(N,)`` costs.
    """
    if centers.shape[0] == 0:
        return np.zeros(x.shape[1])
    d = segment_distances(x, y, centers)  # (Z, P, N)
    np.subtract(cost_radius[:, None, None], d, out=d)
    np.maximum(d, 0.0, out=d)
    return np.asarray(d.reshape(-1, x.shape[1]).sum(axis=0))


def outside_distance(x: F64, y: F64, size: tuple[float, float]) -> F64:
    """Distance [m] from points to the area ``[0, L_x] x [0, L_y]`` (0 inside)."""
    ex = np.maximum(np.maximum(-x, x - size[0]), 0.0)
    ey = np.maximum(np.maximum(-y, y - size[1]), 0.0)
    return np.asarray(np.hypot(ex, ey))


def border_cost(x: F64, y: F64, psi: F64, size: tuple[float, float], loiter: Loiter | None) -> F64:
    """Soft border cost B [m] (beyond the paper; SPEC §7 asks UAVs to stay in the area).

    ``B = sum_{q=1..P} dist(p_q, area) + min over the two loiter circles at p_P of how far
    the circle reaches outside the area``. The second term is a terminal condition: a UAV
    whose horizon ends heading at the border, too close to turn back, is charged before
    it is committed, which lets even a one-step horizon (greedy) stay inside.

    Args:
        x, y, psi: ``(P + 1, N)`` horizon states, row 0 the current pose.
        size: (L_x, L_y) [m].
        loiter: the fleet's loiter circles (None: no terminal term).

    Returns:
        ``(N,)`` costs.
    """
    px, py = x[1:], y[1:]
    if px.min() < 0.0 or py.min() < 0.0 or px.max() > size[0] or py.max() > size[1]:
        cost = outside_distance(px, py, size).sum(axis=0)
    else:
        cost = np.zeros(x.shape[1])  # the usual case: every horizon position inside
    if loiter is not None:
        cx, cy = loiter.world_centers(x[-1], y[-1], psi[-1])  # (2, N)
        # How far a circle of radius r around (cx, cy) leaves [0, L_x] x [0, L_y]:
        # max(|cx - L_x / 2| - (L_x / 2 - r), |cy - L_y / 2| - (L_y / 2 - r), 0).
        hx, hy = 0.5 * size[0], 0.5 * size[1]
        cx -= hx
        cy -= hy
        np.abs(cx, out=cx)
        np.abs(cy, out=cy)
        cx -= hx - loiter.radius
        cy -= hy - loiter.radius
        np.maximum(cx, cy, out=cx)
        np.maximum(cx, 0.0, out=cx)
        cost += cx.min(axis=0)
    return np.asarray(cost)


def assignment_progress(
    x: F64,
    y: F64,
    goal_x: F64,
    goal_y: F64,
    step_distance: float,
    start: F64 | None = None,
) -> F64:
    """J_A (SPEC §6 Decision): progress towards the assigned goal over the horizon.

    ``J_A = (|p_0 - g| - |p_P - g|) / d``, in steps of d (at most P); zero where the goal
    is NaN (no assignment).

    Args:
        x, y: ``(P + 1, N)`` horizon positions, row 0 the current position.
        goal_x, goal_y: ``(N,)`` the goal of each candidate's UAV [m] (NaN: none).
        step_distance: d [m].
        start: ``(N,)`` ``|p_0 - g|`` when the caller already has it (it is fixed per
            candidate over a step, so the planners compute it once per batch).
    """
    has = ~np.isnan(goal_x)
    gx = np.where(has, goal_x, 0.0)
    gy = np.where(has, goal_y, 0.0)
    if start is None:
        start = np.hypot(x[0] - gx, y[0] - gy)
    end = np.hypot(x[-1] - gx, y[-1] - gy)
    return (start - end) * np.where(has, 1.0 / step_distance, 0.0)


# --------------------------------------------------------------------------- total
@dataclass(frozen=True)
class _Batch:
    """Per-batch constants: each candidate's UAV, start pose, goal, which candidates can
    have non-zero C2, C3 and border costs, and the compiled kernel's ``consts`` and ``ipar``
    (:mod:`crsaet.planning.kernel`)."""

    cand: NDArray[np.intp]
    poses: F64
    goal_x: F64
    goal_y: F64
    start_distance: F64
    near_uav: NDArray[np.intp]
    pairs: NDArray[np.bool_]
    near_zone: NDArray[np.intp]
    near_border: NDArray[np.intp]
    consts: F64
    ipar: NDArray[np.int64]


class PlanningObjective:
    """Eq. 18 of a :class:`~crsaet.planning.problem.PlanningProblem`, prepared once,
    evaluated on whole swarms.

    Candidate rows belong to the problem's planning UAVs (``problem.uavs``, in order); only
    their rows of the maps are read, on their reachable windows, and no map is kept."""

    def __init__(self, problem: PlanningProblem) -> None:
        pb = problem
        self.uavs, self.n_fleet = pb.uavs, pb.n_fleet
        self.motion = pb.motion
        self.grid = pb.grid
        self.size = size = pb.size
        self.weights = w = pb.weights
        self.poses = np.asarray(pb.poses, dtype=np.float64)
        self.n_uav = self.poses.shape[0]
        self.horizon = int(pb.horizon)
        self.confirm_threshold = pb.confirm_threshold
        self.sensor_radius = radius = pb.sensor_radius
        self.reach = self.horizon * pb.motion.step_distance
        # The weights are elementwise in the maps, so they are computed on each UAV's
        # reachable window only: the same values as on the full maps, at the cost of a
        # window instead of the map.
        self.window = ReachWindow.around(pb.grid, self.poses[:, :2], self.reach, radius)
        prob_w = self.window.cut(pb.prob, pb.uavs)
        tw = target_weights(prob_w, pb.confirm_threshold)
        iw = information_weights(prob_w, self.window.cut(pb.unc, pb.uavs))
        self.coverage = CoverageWindow(self.window, w.w1 * tw + w.w2 * iw, radius)
        self.goals = np.asarray(pb.goals, dtype=np.float64)
        self.safe_distance = safe_distance = pb.safe_distance
        self.repulsion = (pb.repulsion.gain, pb.repulsion.decay, pb.repulsion.sector)
        self.zone_centers = zone_centers = pb.zone_centers
        self.zone_cost_radius = pb.zone_cost_radius
        self.loiter = loiter = pb.loiter
        self._tw = tw
        self._iw = iw
        # Which UAVs' candidates can have a non-zero cost at all: the others are skipped.
        xy = self.poses[:, :2]
        step = pb.motion.step_distance
        others = np.asarray(pb.others, dtype=np.float64)
        lead = np.arange(self.horizon)[:, None, None] * step  # reach at step q [m]
        gap = np.hypot(
            xy[None, :, None, 0] - others[: self.horizon, None, :, 0],
            xy[None, :, None, 1] - others[: self.horizon, None, :, 1],
        )
        pairs = np.asarray(pb.pairs, dtype=bool) & (gap - lead <= safe_distance).any(axis=0)
        keep = pairs.any(axis=0)
        self.others_x = np.ascontiguousarray(others[..., 0][:, keep])
        self.others_y = np.ascontiguousarray(others[..., 1][:, keep])
        self.pairs = pairs[:, keep]
        self._near_uav: NDArray[np.bool_] = np.asarray(self.pairs.any(axis=1))
        if zone_centers.shape[0]:
            dz = np.hypot(xy[:, None, 0] - zone_centers[:, 0], xy[:, None, 1] - zone_centers[:, 1])
            self._near_zone = (dz - pb.zone_cost_radius).min(axis=1) <= self.reach
        else:
            self._near_zone = np.zeros(self.n_uav, dtype=bool)
        extent = self.reach
        if loiter is not None:
            extent += float(np.max(np.hypot(*loiter.centers.T))) + loiter.radius
        edge = np.minimum(
            np.minimum(xy[:, 0], size[0] - xy[:, 0]), np.minimum(xy[:, 1], size[1] - xy[:, 1])
        )
        self._near_border = edge <= extent
        self._batches: dict[tuple[bytes, int], _Batch] = {}
        self._kernel = K.StepConstants.of(pb, self.coverage, self.others_x, self.others_y)

    # ------------------------------------------------------------------ evaluation
    def _batch(self, rows: NDArray[np.intp] | None, k: int) -> _Batch:
        """Constants of a batch of ``k`` candidates per UAV of ``rows`` (cached)."""
        uav = np.arange(self.n_uav) if rows is None else np.asarray(rows, dtype=np.intp)
        key = (uav.tobytes(), k)
        batch = self._batches.get(key)
        if batch is None:
            cand = np.repeat(uav, k)
            near = np.flatnonzero(self._near_uav[cand])
            near_zone = np.flatnonzero(self._near_zone[cand])
            near_border = np.flatnonzero(self._near_border[cand])
            off_x, off_y, first = self.coverage.layout(cand)
            ipar = self._kernel.ipar.copy()
            ipar[[K.I_NEAR_UAV, K.I_NEAR_ZONE, K.I_NEAR_BORDER]] = (
                near.size > 0,
                near_zone.size > 0,
                near_border.size > 0,
            )
            consts = np.empty((K.N_CONSTS, cand.size))
            batch = _Batch(
                cand=cand,
                poses=np.ascontiguousarray(self.poses[cand]),
                goal_x=self.goals[cand, 0],
                goal_y=self.goals[cand, 1],
                start_distance=np.hypot(
                    self.poses[cand, 0] - np.nan_to_num(self.goals[cand, 0]),
                    self.poses[cand, 1] - np.nan_to_num(self.goals[cand, 1]),
                ),
                near_uav=near,
                pairs=np.ascontiguousarray(self.pairs[cand[near]]),
                near_zone=near_zone,
                near_border=near_border,
                consts=consts,
                ipar=ipar,
            )
            consts[[K.POSE_X, K.POSE_Y, K.POSE_PSI]] = batch.poses.T
            consts[K.COS0] = np.cos(batch.poses[:, 2])
            consts[K.SIN0] = np.sin(batch.poses[:, 2])
            consts[[K.OFF_X, K.OFF_Y, K.FIRST]] = off_x, off_y, first
            consts[[K.GOAL_X, K.GOAL_Y, K.START]] = (
                batch.goal_x,
                batch.goal_y,
                batch.start_distance,
            )
            if len(self._batches) > 8:
                self._batches.clear()
            self._batches[key] = batch
        return batch

    def _checked_batch(self, dpsi: F64, rows: NDArray[np.intp] | None) -> _Batch:
        n, k, p = dpsi.shape
        if p != self.horizon:
            raise ValueError(
                f"candidates have {p} steps, the objective's horizon is {self.horizon}"
            )
        batch = self._batch(rows, k)
        if batch.cand.size != n * k:
            raise ValueError(f"{n} candidate rows for {batch.cand.size // k} UAVs")
        return batch

    def _states(
        self, dpsi: F64, rows: NDArray[np.intp] | None
    ) -> tuple[F64, F64, F64, F64, _Batch]:
        n, k, p = dpsi.shape
        batch = self._checked_batch(dpsi, rows)
        flat = np.ascontiguousarray(dpsi.reshape(n * k, p).T)  # (P, N)
        x, y, psi = self.motion.rollout_steps(batch.poses, flat)
        return flat, x, y, psi, batch

    def _collision(self, x: F64, y: F64, psi: F64, batch: _Batch) -> F64:
        """C2 of every candidate (zero but for the few UAVs with a neighbour within reach)."""
        c2 = np.zeros(batch.cand.size)
        if batch.near_uav.size:
            i = batch.near_uav
            c2[i] = collision_cost(
                x[:, i],
                y[:, i],
                psi[:, i],
                self.others_x,
                self.others_y,
                batch.pairs,
                self.safe_distance,
                *self.repulsion,
            )
        return c2

    def _parts(
        self, flat: F64, x: F64, y: F64, psi: F64, batch: _Batch
    ) -> tuple[F64, F64, F64, F64, F64]:
        n = batch.cand.size

        def on(idx: NDArray[np.intp], fn: Callable[[F64, F64, F64], F64]) -> F64:
            """``fn(x, y, psi)`` if any candidate may have a non-zero cost, else zeros.

            The cost is computed for the whole batch: it is exactly zero for the other
            candidates, and slicing the batch would cost more than it saves.
            """
            return fn(x, y, psi) if idx.size else np.zeros(n)

        c1 = turn_cost(flat.T)
        c2 = self._collision(x, y, psi, batch)
        c3 = on(
            batch.near_zone,
            lambda xs, ys, ps: zone_cost(xs, ys, self.zone_centers, self.zone_cost_radius),
        )
        bord = on(
            batch.near_border, lambda xs, ys, ps: border_cost(xs, ys, ps, self.size, self.loiter)
        )
        ja = assignment_progress(
            x, y, batch.goal_x, batch.goal_y, self.motion.step_distance, batch.start_distance
        )
        return c1, c2, c3, bord, ja

    def _combine(
        self, total: F64, c1: F64, c2: F64, c3: F64, bord: F64, ja: F64, batch: _Batch
    ) -> F64:
        """Eq. 18 from the union sums ``total`` (updated in place) and the other terms."""
        w = self.weights
        total -= w.w3 * c1
        if batch.near_uav.size:
            total -= w.w4 * c2
        if batch.near_zone.size:
            total -= w.w5 * c3
        if batch.near_border.size:
            total -= w.w_border * bord
        total += w.w_assign * ja
        return total

    def __call__(self, dpsi: F64, rows: NDArray[np.intp] | None = None) -> F64:
        """Objective values ``(n, K)`` of candidates ``dpsi`` ``(n, K, P)``.

        Computed by the compiled kernel (:mod:`crsaet.planning.kernel`), which gives the
        values of :meth:`reference` bit for bit; batches of one candidate, NaN commands and
        machines whose BLAS rounds neither way the kernel knows go to the reference.

        Args:
            dpsi: heading-change sequences [rad] (clamped to +-dpsi_max by the motion).
            rows: which planning UAVs the n candidate rows belong to (default: all, in
                order).
        """
        n, k, p = dpsi.shape
        batch = self._checked_batch(dpsi, rows)
        evaluate = K.objective_kernel()
        if evaluate is None or n * k < 2:
            return self.reference(dpsi, rows)
        flat = np.ascontiguousarray(dpsi.reshape(n * k, p), dtype=np.float64)
        out = np.empty((K.N_OUT, n * k))
        states = np.empty((3, p + 1, n * k))
        hits = evaluate(flat, *self._pass_args(batch), out, states)
        return self.finish(dpsi, rows, hits, out, states)

    def _pass_args(self, batch: _Batch) -> tuple[NDArray[np.generic], ...]:
        """The compiled pass's arguments between the commands and the outputs."""
        kc, cov = self._kernel, self.coverage
        head = (batch.consts, kc.table, kc.fpar, batch.ipar, cov.prefix, cov.padded, kc.others)
        return (*head, batch.pairs, batch.near_uav, kc.zones, kc.loiter)

    def swarm_pass(
        self, n_uav: int, k: int, dim: int, rows: NDArray[np.intp] | None = None
    ) -> tuple[tuple[NDArray[np.generic], ...], F64, F64] | None:
        """For swarms ``(n_uav, k, dim)``: the compiled pass's arguments and its ``out`` and
        ``states`` buffers; None where the reference evaluates them, or where the shape is
        not one swarm of ``k`` for each planning UAV of ``rows`` (default: all; a value does
        not depend on the other swarms) over the horizon (the per-call path then raises).
        :meth:`finish` turns a pass into values (:func:`crsaet.planning.swarm.iterate`)."""
        size = self.n_uav if rows is None else len(rows)
        n = size * k
        if K.objective_kernel() is None or n < 2 or (n_uav, dim) != (size, self.horizon):
            return None
        return (
            self._pass_args(self._batch(rows, k)),
            np.empty((K.N_OUT, n)),
            np.empty((3, self.horizon + 1, n)),
        )

    def finish(
        self, dpsi: F64, rows: NDArray[np.intp] | None, hits: int, out: F64, states: F64
    ) -> F64:
        """The values ``(n, K)`` of the compiled pass over ``dpsi`` that returned ``hits``:
        with C2 added (``hits`` > 0), or the reference's (``hits`` < 0)."""
        n, k, _ = dpsi.shape
        if hits < 0:
            return self.reference(dpsi, rows)
        if hits > 0:  # a neighbour within D_safe: C2, with numpy's exp and expm1
            batch = self._checked_batch(dpsi, rows)
            K.add_repulsion(
                states,
                batch.near_uav,
                batch.pairs,
                self._kernel,
                batch.ipar,
                hits,
                (self.safe_distance, *self.repulsion),
                out,
            )
        return out[K.TOTAL].reshape(n, k)

    def reference(self, dpsi: F64, rows: NDArray[np.intp] | None = None) -> F64:
        """:meth:`__call__` in numpy alone: the reference the kernel is held to."""
        n, k, _ = dpsi.shape
        flat, x, y, psi, batch = self._states(dpsi, rows)
        total = self.coverage.union_sum(x[1:], y[1:], batch.cand)
        c1, c2, c3, bord, ja = self._parts(flat, x, y, psi, batch)
        return np.asarray(self._combine(total, c1, c2, c3, bord, ja, batch).reshape(n, k))

    def terms(self, dpsi: F64, rows: NDArray[np.intp] | None = None) -> ObjectiveTerms:
        """Every term separately (diagnostics and tests; slower than :meth:`__call__`)."""
        n, k, _ = dpsi.shape
        flat, x, y, psi, batch = self._states(dpsi, rows)
        cand = batch.cand
        radius = self.sensor_radius
        jt = target_gain(CoverageWindow(self.window, self._tw, radius), x[1:], y[1:], cand)
        jf = information_gain(CoverageWindow(self.window, self._iw, radius), x[1:], y[1:], cand)
        c1, c2, c3, bord, ja = self._parts(flat, x, y, psi, batch)
        w = self.weights
        total = (
            w.w1 * jt
            + w.w2 * jf
            - w.w3 * c1
            - w.w4 * c2
            - w.w5 * c3
            - w.w_border * bord
            + w.w_assign * ja
        )

        def r(v: F64) -> F64:
            return np.asarray(v).reshape(n, k)

        return ObjectiveTerms(r(jt), r(jf), r(c1), r(c2), r(c3), r(bord), r(ja), r(total))

    def chosen(self, horizons: F64) -> ObjectiveTerms:
        """Every term of each planning UAV's chosen horizon ``(u, P)``, ``(n_fleet,)`` each.

        Rows of the UAVs that did not plan are NaN (the form of
        :attr:`~crsaet.planning.problem.PlanningResult.terms`).
        """
        t = self.terms(np.asarray(horizons, dtype=np.float64)[:, None, :])
        rows, n = self.uavs, self.n_fleet

        def scatter(v: F64) -> F64:
            out = np.full(n, np.nan)
            out[rows] = v[:, 0]
            return out

        return ObjectiveTerms(
            *(scatter(getattr(t, f.name)) for f in dataclasses.fields(ObjectiveTerms))
        )
