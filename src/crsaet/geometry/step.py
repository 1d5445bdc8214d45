"""UAV step motion (SPEC §2; paper Eq. 38-39, DC-RTO).

For a heading command ``dpsi`` (clamped to ``[-dpsi_max, dpsi_max]``) the goal pose of a step
is ``q_goal = (p + d (cos psi', sin psi'), psi')`` with ``psi' = psi + dpsi``; the UAV flies the
shortest Dubins path of radius ``R_min`` from ``(p, psi)`` towards ``q_goal`` and stops after arc
length ``d`` (SPEC Decision: the path is sampled exactly at ``d``, so every executed trajectory
has curvature <= 1 / R_min by construction).

The goal is fixed in the UAV's own frame, so the outcome of a step, the local displacement
and heading change ``(dx, dy, dheading)``, depends on ``dpsi`` only. :class:`StepModel`
tabulates it once and interpolates it linearly, which makes :meth:`StepModel.advance` a
handful of array operations.

The outcome is not smooth in ``dpsi``: the shortest word changes, and where the word that
turns towards the command becomes infeasible (its inner tangent vanishes, the straight
shrinks like a square root) the shortest path switches to a long loop that starts by turning
the *other* way. For d = 125 m, R_min = 80 m that happens at dpsi = 0.6886 rad (39.45 deg):
the paper's dpsi_max = pi/4 would let a left command make the UAV fly a full-rate right arc.
**SPEC correction:** the step model bounds commands just below that reversal
(``max_turn`` = min(dpsi_max, reversal); ``requested_max_turn`` keeps dpsi_max). The heading
change actually flown then spans +-0.7786 rad, within dpsi_max, and grows monotonically with
the command; the step uses LSR for dpsi > 0, RSL for dpsi < 0 and a straight at 0. The table
is split at every change of word (found by bisection) and each piece is sampled on
Chebyshev-clustered nodes, which resolve the square-root behaviour near the bound.

Example:
    >>> model = StepModel(step_distance=125.0, min_turn_radius=80.0, max_turn=np.pi / 4)
    >>> np.round(model.advance(np.array([0.0, 0.0, 0.0]), 0.0), 9).tolist()
    [125.0, 0.0, 0.0]
    >>> round(model.max_turn, 4), [float(b) for b in model.breakpoints]
    (0.6886, [0.0])
    >>> model.max_table_error() < 1e-3
    True
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crsaet.geometry.compiled import Pieces, table_poses
from crsaet.geometry.dubins import DubinsPaths, sample_segments, shortest_paths
from crsaet.geometry.pose import compose, transform


class _Fleet(Protocol):
    @property
    def min_turn_radius(self) -> float: ...

    @property
    def max_turn(self) -> float: ...


class StepScenario(Protocol):
    """What :meth:`StepModel.from_scenario` reads of a scenario (a
    :class:`crsaet.config.Scenario`: this layer sits below the configuration)."""

    @property
    def step_distance(self) -> float: ...

    @property
    def uav(self) -> _Fleet: ...


__all__ = [
    "StepModel",
    "StepScenario",
    "TableError",
    "compose",
    "local_goal",
    "shared_step_model",
    "transform",
]

_BISECTIONS = 64
_REVERSAL_MARGIN = 1e-6
"""Commands stay this far [rad] below the reversal, where rounding could flip the word."""
_JUMP = 0.25
"""A segment change larger than this fraction of R_min between scan points is a jump [-]."""


def local_goal(dpsi: ArrayLike, step_distance: float) -> NDArray[np.float64]:
    """Goal poses of a step in the UAV frame (start at the origin, heading 0).

    Args:
        dpsi: ``(...)`` heading commands [rad] (not clamped here).
        step_distance: d [m].

    Returns:
        ``(..., 3)`` goal poses ``(d cos dpsi, d sin dpsi, dpsi)`` [m, m, rad].
    """
    a = np.asarray(dpsi, dtype=np.float64)
    return np.stack([step_distance * np.cos(a), step_distance * np.sin(a), a], axis=-1)


def _broadcast(
    poses: ArrayLike, dpsi: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Poses ``(..., 3)`` and commands ``(...)`` broadcast against each other."""
    q = np.asarray(poses, dtype=np.float64)
    a = np.asarray(dpsi, dtype=np.float64)
    if q.shape[-1:] != (3,):
        raise ValueError(f"poses need a last axis of 3 (x, y, heading), got shape {q.shape}")
    if a.shape != q.shape[:-1]:
        lead = np.broadcast_shapes(q.shape[:-1], a.shape)
        q = np.broadcast_to(q, (*lead, 3))
        a = np.broadcast_to(a, lead)
    return q, a


@dataclass(frozen=True)
class TableError:
    """Largest difference between the tabulated and the exact step outcome.

    Attributes:
        position: largest position error [m].
        heading: largest heading error [rad].
        n_checked: number of commands compared.
    """

    position: float
    heading: float
    n_checked: int


class StepModel:
    """The step motion of SPEC §2, tabulated over the heading command.

    Args:
        step_distance: arc length d flown per step [m] (v_u T_s).
        min_turn_radius: R_min [m].
        max_turn: dpsi_max [rad]; commands are clamped to ``[-max_turn, max_turn]``.
        resolution: number of table nodes over ``[-max_turn, max_turn]``; the table holds
            ``(resolution + 1) // 2`` of them on ``[0, max_turn]`` and mirrors the rest.

    Raises:
        ValueError: for a non-positive distance or radius, ``max_turn`` outside (0, pi] or a
            resolution below 64.
    """

    def __init__(
        self,
        step_distance: float,
        min_turn_radius: float,
        max_turn: float,
        resolution: int = 4097,
    ) -> None:
        if not step_distance > 0.0:
            raise ValueError(f"step_distance must be positive, got {step_distance} m")
        if not min_turn_radius > 0.0:
            raise ValueError(f"min_turn_radius must be positive, got {min_turn_radius} m")
        if not 0.0 < max_turn <= math.pi:
            raise ValueError(f"max_turn must be in (0, pi] rad, got {max_turn}")
        if resolution < 64:
            raise ValueError(f"resolution must be at least 64 nodes, got {resolution}")
        self.step_distance = float(step_distance)
        self.min_turn_radius = float(min_turn_radius)
        self.requested_max_turn = float(max_turn)
        self.max_turn = float(max_turn)
        self.resolution = int(resolution)
        lo, hi = self._find_breakpoints()
        reversal = self._first_reversal(lo, hi)
        if reversal is not None:
            # SPEC correction: beyond this command the shortest path loops and the step
            # turns against the command; commands are bounded here instead.
            self.max_turn = reversal - _REVERSAL_MARGIN
            lo, hi = self._find_breakpoints()
        self._break_lo = lo
        self._break_hi = hi
        self._build_table()
        self._path_tables: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        self._uniform_tables: dict[int, NDArray[np.float64]] = {}

    @classmethod
    def from_scenario(cls, scenario: StepScenario, resolution: int = 4097) -> StepModel:
        """The step model of a scenario: d = v_u T_s, R_min and dpsi_max of its fleet."""
        return cls(
            step_distance=scenario.step_distance,
            min_turn_radius=scenario.uav.min_turn_radius,
            max_turn=scenario.uav.max_turn,
            resolution=resolution,
        )

    # ----------------------------------------------------------------- exact reference
    def exact_paths(self, dpsi: ArrayLike) -> DubinsPaths:
        """Shortest Dubins paths of the steps in the UAV frame (commands clamped).

        Args:
            dpsi: ``(...)`` heading commands [rad].
        """
        a = np.clip(np.asarray(dpsi, dtype=np.float64), -self.max_turn, self.max_turn)
        return shortest_paths(np.zeros(3), local_goal(a, self.step_distance), self.min_turn_radius)

    def exact_local(self, dpsi: ArrayLike) -> NDArray[np.float64]:
        """Exact step outcome ``(dx [m], dy [m], dheading [rad])`` in the UAV frame.

        The heading change is the signed turn accumulated along the path (not wrapped).

        Args:
            dpsi: ``(...)`` heading commands [rad], clamped to ``[-max_turn, max_turn]``.

        Returns:
            ``(..., 3)`` local outcomes.
        """
        paths = self.exact_paths(dpsi)
        return sample_segments(
            paths.starts,
            paths.turns,
            paths.segments,
            self.min_turn_radius,
            self.step_distance,
            wrap_heading=False,
        )

    def exact_advance(self, poses: ArrayLike, dpsi: ArrayLike) -> NDArray[np.float64]:
        """Poses after one step, solved exactly in the world frame (no table).

        Args:
            poses: ``(..., 3)`` poses (x [m], y [m], heading [rad]).
            dpsi: heading commands [rad], broadcastable with ``poses.shape[:-1]``.

        Returns:
            ``(broadcast shape, 3)`` poses, heading wrapped to (-pi, pi].
        """
        q, a = _broadcast(poses, dpsi)
        a = np.clip(a, -self.max_turn, self.max_turn)
        psi = q[..., 2] + a
        goal = np.stack(
            [
                q[..., 0] + self.step_distance * np.cos(psi),
                q[..., 1] + self.step_distance * np.sin(psi),
                psi,
            ],
            axis=-1,
        )
        return shortest_paths(q, goal, self.min_turn_radius).sample(self.step_distance)

    def path(self, pose: ArrayLike, dpsi: float, n: int = 16) -> NDArray[np.float64]:
        """Exact samples along one executed step.

        Args:
            pose: ``(3,)`` start pose (x [m], y [m], heading [rad]).
            dpsi: heading command [rad] (clamped).
            n: number of pieces; samples are ``d / n`` apart in arc length.

        Returns:
            ``(n + 1, 3)`` poses from the start to the end of the step, heading wrapped.
        """
        if n < 1:
            raise ValueError(f"need at least one piece, got n={n}")
        q = np.asarray(pose, dtype=np.float64)
        if q.shape != (3,):
            raise ValueError(f"path takes one pose of shape (3,), got {q.shape}")
        a = float(np.clip(dpsi, -self.max_turn, self.max_turn))
        psi = q[2] + a
        goal = np.array(
            [
                q[0] + self.step_distance * math.cos(psi),
                q[1] + self.step_distance * math.sin(psi),
                psi,
            ]
        )
        paths = shortest_paths(q, goal, self.min_turn_radius)
        return paths.sample_many(n + 1, stop=self.step_distance)

    # ----------------------------------------------------------------- fast, tabulated
    def advance(
        self, poses: ArrayLike, dpsi: ArrayLike, *, kernel: bool = False
    ) -> NDArray[np.float64]:
        """Poses after one step (tabulated outcome).

        Args:
            poses: ``(..., 3)`` poses (x [m], y [m], heading [rad]).
            dpsi: heading commands [rad], broadcastable with ``poses.shape[:-1]`` (one
                pose and many commands works); clamped to ``[-max_turn, max_turn]``.
            kernel: look the table up by the compiled kernels of
                :mod:`crsaet.geometry.compiled` (the same values, bit for bit).

        Returns:
            ``(broadcast shape, 3)`` poses, heading wrapped to (-pi, pi].
        """
        q, a = _broadcast(poses, dpsi)
        if kernel:
            out = table_poses(q, a, self._node[:, None, :], self._slope[:, None, :], self._pieces)
            if out is not None:
                return out.reshape(q.shape)
        idx, frac, sign = self._locate(a)
        dx = self._dx[idx] + frac * self._dx_slope[idx]
        dy = (self._dy[idx] + frac * self._dy_slope[idx]) * sign
        dh = (self._dh[idx] + frac * self._dh_slope[idx]) * sign
        c = np.cos(q[..., 2])
        s = np.sin(q[..., 2])
        out = np.empty(q.shape, dtype=np.float64)
        out[..., 0], out[..., 1] = compose(q[..., 0], q[..., 1], c, s, dx, dy)
        out[..., 2] = math.pi - np.mod(math.pi - (q[..., 2] + dh), 2.0 * math.pi)  # wrap
        return out

    def rollout(self, poses: ArrayLike, dpsi_seq: ArrayLike) -> NDArray[np.float64]:
        """Successive poses over a sequence of commands.

        Args:
            poses: ``(..., 3)`` start poses (x [m], y [m], heading [rad]).
            dpsi_seq: ``(..., P)`` commands [rad]; leading axes broadcastable with
                ``poses.shape[:-1]``.

        Returns:
            ``(..., P, 3)`` the pose after each of the P steps.
        """
        q = np.asarray(poses, dtype=np.float64)
        seq = np.asarray(dpsi_seq, dtype=np.float64)
        if seq.ndim == 0:
            raise ValueError("dpsi_seq needs a trailing axis of steps")
        lead = np.broadcast_shapes(q.shape[:-1], seq.shape[:-1])
        q = np.broadcast_to(q, (*lead, 3))
        out = np.empty((*lead, seq.shape[-1], 3), dtype=np.float64)
        for k in range(seq.shape[-1]):
            q = self.advance(q, seq[..., k])
            out[..., k, :] = q
        return out

    def paths(
        self, poses: ArrayLike, dpsi: ArrayLike, n: int = 16, *, kernel: bool = False
    ) -> NDArray[np.float64]:
        """Samples along the executed steps of many UAVs (tabulated).

        Args:
            poses: ``(k, 3)`` start poses (any leading shape works).
            dpsi: ``(k,)`` commands [rad], broadcastable with ``poses.shape[:-1]``.
            n: number of pieces per step; samples are ``d / n`` apart in arc length.
            kernel: look the table up by the compiled kernels of
                :mod:`crsaet.geometry.compiled` (the same values, bit for bit).

        Returns:
            ``(k, n + 1, 3)`` poses, heading wrapped to (-pi, pi].
        """
        if n < 1:
            raise ValueError(f"need at least one piece, got n={n}")
        node, slope = self._path_table(n)
        q, a = _broadcast(poses, dpsi)
        if kernel:
            out = table_poses(q, a, node, slope, self._pieces)
            if out is not None:
                return out.reshape((*a.shape, n + 1, 3))
        idx, frac, sign = self._locate(a)
        local = node[idx] + frac[..., None, None] * slope[idx]
        local[..., 1:] *= sign[..., None, None]
        return transform(q[..., None, :], local)

    def uniform_table(self, nodes: int = 8193) -> NDArray[np.float64]:
        """The tabulated step outcome resampled on equally spaced commands (cached).

        The planners look up hundreds of thousands of commands per decision; on equally
        spaced nodes a look-up is index arithmetic, without the piece search and the arccos
        of :meth:`advance`. The resampling is of this model's own outcome (through
        :meth:`advance`), so it is the same motion, within ~2e-5 m at 8193 nodes (tested).

        Args:
            nodes: number of equally spaced commands over ``[-max_turn, max_turn]`` (2 or more).

        Returns:
            ``(6, nodes)`` rows dx, dy, dheading at the nodes, then their forward differences
            (zero at the last node), read-only.
        """
        cached = self._uniform_tables.get(nodes)
        if cached is not None:
            return cached
        if nodes < 2:
            raise ValueError(f"a uniform table needs at least 2 nodes, got {nodes}")
        grid = np.linspace(-self.max_turn, self.max_turn, nodes)
        local = np.asarray(self.advance(np.zeros((nodes, 3)), grid), dtype=np.float64)
        slope = np.zeros_like(local)
        slope[:-1] = np.diff(local, axis=0)  # per interval (the fraction is in [0, 1))
        table = np.ascontiguousarray(np.vstack([local.T, slope.T]))
        table.setflags(write=False)
        self._uniform_tables[nodes] = table
        return table

    # ----------------------------------------------------------------- table inspection
    @property
    def breakpoints(self) -> NDArray[np.float64]:
        """Commands [rad] where the shortest word changes or the outcome jumps, with 0."""
        mid = 0.5 * (self._break_lo + self._break_hi)
        return np.concatenate([-mid[::-1], [0.0], mid])

    @property
    def discontinuities(self) -> NDArray[np.float64]:
        """The breakpoints [rad] where the step outcome jumps (by more than 1 mm)."""
        left = self.exact_local(self._break_lo)
        right = self.exact_local(self._break_hi)
        jump = np.hypot(left[..., 0] - right[..., 0], left[..., 1] - right[..., 1])
        mid = 0.5 * (self._break_lo + self._break_hi)[jump > 1e-3]
        return np.concatenate([-mid[::-1], mid])

    @property
    def nodes(self) -> NDArray[np.float64]:
        """Table nodes [rad] on ``[0, max_turn]``, non-decreasing (negative commands mirror)."""
        return self._nodes.copy()

    def table_error(self, n_random: int = 20_000, seed: int = 0) -> TableError:
        """Compare the table with the exact step at every interval midpoint and at random.

        Args:
            n_random: additional uniformly drawn commands.
            seed: seed of the generator drawing them.
        """
        rng = np.random.default_rng(seed)
        # Interval midpoints, skipping the gaps across breakpoints and pieces narrower than
        # 1e-9 rad (ties of words within rounding, e.g. around dpsi = pi).
        inner = np.diff(self._nodes) > 0.0
        inner[(self._piece_offset + self._piece_count - 1)[:-1]] = False
        narrow = np.repeat(self._piece_width < 1e-9, self._piece_count)[:-1]
        mids = 0.5 * (self._nodes[:-1] + self._nodes[1:])[inner & ~narrow]
        mids = np.concatenate([mids, -mids])
        # -max_turn is left out: at max_turn = pi it is the same goal as +pi, a tie of words.
        rand = rng.uniform(-self.max_turn, self.max_turn, n_random)
        dpsi = np.concatenate([mids, rand, [0.0, self.max_turn]])
        exact = self.exact_local(dpsi)
        table = self._lookup(dpsi)
        pos = np.hypot(exact[:, 0] - table[:, 0], exact[:, 1] - table[:, 1])
        head = np.abs(exact[:, 2] - table[:, 2])
        return TableError(float(pos.max()), float(head.max()), int(dpsi.size))

    def max_table_error(self) -> float:
        """Largest position error [m] of the table against the exact step."""
        return self.table_error().position

    # ----------------------------------------------------------------- construction
    def _first_reversal(self, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> float | None:
        """The largest command [rad] below the first jump where the step turns against the
        command (the shortest path becomes a loop), or None when there is none."""
        for a, b in zip(lo, hi, strict=True):
            left, right = self.exact_local(a), self.exact_local(b)
            jump = math.hypot(left[0] - right[0], left[1] - right[1]) > 1e-3
            if jump and float(right[2]) < 0.0 < float(left[2]):
                return float(a)
        return None

    def _scan_signature(self, paths: DubinsPaths) -> NDArray[np.float64]:
        return paths.segments / self.min_turn_radius

    def _find_breakpoints(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Brackets ``(lo, hi)`` [rad] of every change of word or jump on ``(0, max_turn]``.

        ``lo`` and ``hi`` are adjacent after bisection: ``lo`` belongs to the piece on the
        left, ``hi`` to the piece on the right. Zero is a breakpoint by construction (the
        straight flight, where the words of opposite turns meet), so it is not scanned:
        there the candidate words tie to rounding.
        """
        scan = np.linspace(0.0, self.max_turn, max(4 * self.resolution, 16_385))[1:]
        paths = self.exact_paths(scan)
        word = paths.word_index
        sig = self._scan_signature(paths)
        change = (word[1:] != word[:-1]) | (np.abs(np.diff(sig, axis=0)).max(axis=1) > _JUMP)
        (where,) = np.nonzero(change)
        lo = scan[where].copy()
        hi = scan[where + 1].copy()
        if lo.size == 0:
            return lo, hi
        w_lo, w_hi = word[where], word[where + 1]
        s_lo, s_hi = sig[where], sig[where + 1]
        for _ in range(_BISECTIONS):
            mid = 0.5 * (lo + hi)
            done = (mid <= lo) | (mid >= hi)
            if done.all():
                break
            p_mid = self.exact_paths(mid)
            s_mid = self._scan_signature(p_mid)
            closer_left = np.abs(s_mid - s_lo).max(axis=1) < np.abs(s_mid - s_hi).max(axis=1)
            same_word_pair = w_lo == w_hi
            left = np.where(same_word_pair, closer_left, p_mid.word_index == w_lo)
            left &= p_mid.word_index == w_lo
            lo = np.where(left & ~done, mid, lo)
            hi = np.where(~left & ~done, mid, hi)
        return lo, hi

    def _build_table(self) -> None:
        """Chebyshev-clustered nodes on every piece of ``[0, max_turn]``, and their outcomes.

        Negative commands use the mirror image (the Dubins problem is symmetric about the
        UAV's axis), so the table is exactly symmetric and exactly straight at zero.
        """
        starts = np.concatenate([[0.0], self._break_hi])
        stops = np.concatenate([self._break_lo, [self.max_turn]])
        widths = stops - starts
        n_pieces = widths.size
        budget = (self.resolution + 1) // 2 - 2 * n_pieces
        counts = 2 + np.floor(budget * widths / widths.sum()).astype(np.intp)
        counts[np.argmax(widths)] += (self.resolution + 1) // 2 - counts.sum()
        nodes = []
        for a, b, m in zip(starts, stops, counts, strict=True):
            v = np.linspace(0.0, 1.0, m)
            x = a + (b - a) * 0.5 * (1.0 - np.cos(np.pi * v))
            x[0], x[-1] = a, b
            nodes.append(x)
        self._piece_start = starts
        self._piece_width = widths
        self._piece_inv_width = np.divide(
            1.0, widths, out=np.zeros_like(widths), where=widths > 0.0
        )
        self._piece_count = counts
        self._piece_offset = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)
        self._piece_last = (counts - 1).astype(np.intp)
        self._pieces = Pieces(
            self.max_turn,
            self._break_hi,
            starts,
            self._piece_inv_width,
            self._piece_last,
            self._piece_offset,
        )
        self._nodes = np.concatenate(nodes)
        values = self.exact_local(self._nodes)
        self._node, self._slope = self._with_slopes(values)
        # per-component copies, contiguous, for the hot path of advance()
        self._dx, self._dy, self._dh = (np.ascontiguousarray(self._node[:, k]) for k in range(3))
        self._dx_slope, self._dy_slope, self._dh_slope = (
            np.ascontiguousarray(self._slope[:, k]) for k in range(3)
        )

    def _with_slopes(
        self, values: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Node values and forward differences (zero on the last node of a piece)."""
        slope = np.zeros_like(values)
        slope[:-1] = values[1:] - values[:-1]
        last = self._piece_offset + self._piece_count - 1
        slope[last] = 0.0
        return values, slope

    def _locate(
        self, dpsi: NDArray[np.float64]
    ) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]:
        """Table interval, fraction within it and mirror sign (+-1) of every command."""
        sign = np.where(dpsi < 0.0, -1.0, 1.0)
        a = np.minimum(np.abs(dpsi), self.max_turn)
        if self._break_hi.size:
            piece = np.searchsorted(self._break_hi, a, side="right")
            rel = (a - self._piece_start[piece]) * self._piece_inv_width[piece]
            m1 = self._piece_last[piece]
            offset = self._piece_offset[piece]
        else:
            rel = a * self._piece_inv_width[0]
            m1 = self._piece_last[0]
            offset = self._piece_offset[0]
        # Chebyshev node index: a = start + width (1 - cos(pi u / m1)) / 2
        u = np.arccos(np.minimum(np.maximum(1.0 - 2.0 * rel, -1.0), 1.0)) * (m1 / math.pi)
        i = np.minimum(u.astype(np.intp), m1 - 1)
        return offset + i, u - i, sign

    def _lookup(self, dpsi: NDArray[np.float64]) -> NDArray[np.float64]:
        """Tabulated local outcomes ``(..., 3)`` of commands ``(...)``."""
        idx, frac, sign = self._locate(dpsi)
        local = self._node[idx] + frac[..., None] * self._slope[idx]
        local[..., 1] *= sign
        local[..., 2] *= sign
        return local

    def path_lookup(self, n: int) -> tuple[Pieces, NDArray[np.float64], NDArray[np.float64]]:
        """What :func:`crsaet.geometry.lookup.poses` takes for :meth:`paths` of ``n`` pieces:
        the table pieces, the path table's nodes and slopes."""
        return (self._pieces, *self._path_table(n))

    def _path_table(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Local samples ``(resolution, n + 1, 3)`` along the step at every node (cached)."""
        cached = self._path_tables.get(n)
        if cached is not None:
            return cached
        paths = self.exact_paths(self._nodes)
        s = np.linspace(0.0, self.step_distance, n + 1)
        local = sample_segments(
            paths.starts[:, None, :],
            paths.turns[:, None, :],
            paths.segments[:, None, :],
            self.min_turn_radius,
            s,
            wrap_heading=False,
        )
        table = self._with_slopes(local)
        self._path_tables[n] = table
        return table


@functools.lru_cache(maxsize=16)
def shared_step_model(
    step_distance: float, min_turn_radius: float, max_turn: float, resolution: int = 4097
) -> StepModel:
    """One :class:`StepModel` per parameter set, built once per process.

    The table is immutable once built (its lazily filled path tables are deterministic), so
    every mission, planner and environment of the same fleet can share it; building it
    costs tens of milliseconds.
    """
    return StepModel(step_distance, min_turn_radius, max_turn, resolution)
