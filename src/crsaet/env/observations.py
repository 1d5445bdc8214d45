"""What one UAV observes in the search environments: beliefs, never the ground truth.

Per UAV i (see docs/env.md for the spaces):

- ``own``: ``(5,)`` its pose and status: x / L_x, y / L_y, cos psi, sin psi, active.
- ``belief``: ``(2, W, W)`` a window of its own maps around it: existence probability p^i
  (channel 0) and uncertainty chi^i (channel 1), W cells a side, centred on its cell; north
  up (row 0 is the southern row, as the grid's rows are y), or heading up when ``rotate``
  (row index along the heading, column index to the right of it). Cells outside the area
  read 0 in both channels (nothing to find, nothing to learn there).
- ``neighbours``: ``(K, 4)`` the UAVs it communicates with (within R_comm), nearest first:
  their position relative to it in its own frame divided by R_comm (forward, left) and
  their relative heading (cos, sin); ``neighbours_mask`` ``(K,)`` marks the used slots.
- ``found``: ``(n_targets,)`` the targets the fleet has confirmed (announced to all).
- ``step``: ``(1,)`` the decision step k.

Everything here is built from :class:`~crsaet.belief.knowledge.Knowledge` (the UAVs' own poses,
the communication graph, the confirmed targets) and the UAVs' maps; the targets' true state
is never read.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.knowledge import Knowledge
from crsaet.geometry.compiled import with_loops
from crsaet.geometry.grid import Grid

F32 = NDArray[np.float32]


def own_features(know: Knowledge, size: tuple[float, float]) -> F32:
    """``(n, 5)`` pose and status of every UAV (positions clipped to [-1, 2] areas)."""
    p = know.poses
    out = np.empty((p.shape[0], 5), dtype=np.float32)
    out[:, 0] = np.minimum(np.maximum(p[:, 0] / size[0], -1.0), 2.0)
    out[:, 1] = np.minimum(np.maximum(p[:, 1] / size[1], -1.0), 2.0)
    out[:, 2] = np.cos(p[:, 2])
    out[:, 3] = np.sin(p[:, 2])
    out[:, 4] = know.active
    return out


class WindowSampler:
    """Gathers W x W windows of per-UAV maps around poses (vectorised over UAVs).

    Args:
        grid: the search grid.
        window: W [cells], odd.
        rotate: heading up (sample in the UAV's frame, nearest cell) instead of north up.
    """

    def __init__(self, grid: Grid, window: int, rotate: bool) -> None:
        self.grid = grid
        self.window = int(window)
        self.rotate = bool(rotate)
        h = self.window // 2
        offs = np.arange(-h, h + 1)
        # north up: integer cell offsets; heading up: metric offsets in the UAV frame
        self._di = offs[None, :]  # columns (x)
        self._dj = offs[:, None]  # rows (y)
        fwd, left = np.meshgrid(offs * grid.dx, offs * grid.dy, indexing="ij")
        self._fwd = fwd[None]  # (1, W, W): rows along the heading
        self._left = -left[None]  # columns to the right of the heading

    def indices(self, poses: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
        """Flat cell indices ``(n, W, W)`` of each window and the inside-the-area mask."""
        g = self.grid
        x, y, psi = poses[:, 0], poses[:, 1], poses[:, 2]
        if self.rotate:
            c, s = np.cos(psi)[:, None, None], np.sin(psi)[:, None, None]
            wx = x[:, None, None] + c * self._fwd - s * self._left
            wy = y[:, None, None] + s * self._fwd + c * self._left
            ix = np.floor(wx / g.dx).astype(np.int64)
            iy = np.floor(wy / g.dy).astype(np.int64)
            inside = (ix >= 0) & (ix < g.nx) & (iy >= 0) & (iy < g.ny)
            flat = np.minimum(np.maximum(iy, 0), g.ny - 1) * g.nx + np.minimum(
                np.maximum(ix, 0), g.nx - 1
            )
            return flat, inside
        # north up: separable rows and columns
        cols = np.floor(x / g.dx).astype(np.int64)[:, None] + self._di  # (n, W)
        rows = np.floor(y / g.dy).astype(np.int64)[:, None] + self._dj[:, 0]  # (n, W)
        col_ok = (cols >= 0) & (cols < g.nx)
        row_ok = (rows >= 0) & (rows < g.ny)
        cols = np.minimum(np.maximum(cols, 0), g.nx - 1)
        rows = np.minimum(np.maximum(rows, 0), g.ny - 1)
        flat = rows[:, :, None] * g.nx + cols[:, None, :]
        inside = row_ok[:, :, None] & col_ok[:, None, :]
        return flat, inside

    def sample(
        self,
        prob: NDArray[np.float64],
        unc: NDArray[np.float64],
        uavs: NDArray[np.int64],
        poses: NDArray[np.float64],
    ) -> F32:
        """``(k, 2, W, W)`` windows of the maps of ``uavs`` around their ``poses`` (the
        numpy path; :func:`fleet_observations` compiles it)."""
        flat, inside = self.indices(poses)
        keys = flat + (uavs * prob.shape[1])[:, None, None]
        out = np.empty((uavs.size, 2, self.window, self.window), dtype=np.float32)
        out[:, 0] = prob.reshape(-1).take(keys)
        out[:, 1] = unc.reshape(-1).take(keys)
        out *= inside[:, None]
        return out


def neighbour_features(
    know: Knowledge, comm_radius: float, slots: int
) -> tuple[F32, NDArray[np.int8]]:
    """Relative poses ``(n, K, 4)`` of each UAV's neighbours (nearest first) and the mask.

    The numpy path (:func:`fleet_observations` compiles it).

    Returns:
        Features (forward / R_comm, left / R_comm, cos dpsi, sin dpsi) in each UAV's frame
        and a ``(n, K)`` int8 mask (1 for a used slot); zeros in unused slots.
    """
    p = know.poses
    n = p.shape[0]
    feats = np.zeros((n, slots, 4), dtype=np.float32)
    mask = np.zeros((n, slots), dtype=np.int8)
    if slots == 0 or n < 2:
        return feats, mask
    d = p[None, :, :2] - p[:, None, :2]  # (i, j, 2): j relative to i, world frame
    dist = np.hypot(d[..., 0], d[..., 1])
    dist = np.where(know.neighbours, dist, np.inf)
    order = np.argsort(dist, axis=1, kind="stable")[:, :slots]
    rows = np.arange(n)[:, None]
    used = np.isfinite(dist[rows, order])
    c, s = np.cos(p[:, 2])[:, None], np.sin(p[:, 2])[:, None]
    dx, dy = d[rows, order, 0], d[rows, order, 1]
    dpsi = p[order, 2] - p[:, None, 2]
    k = order.shape[1]
    slot = feats[:, :k]
    slot[..., 0] = (c * dx + s * dy) / comm_radius
    slot[..., 1] = (-s * dx + c * dy) / comm_radius
    slot[..., 2] = np.cos(dpsi)
    slot[..., 3] = np.sin(dpsi)
    slot[~used] = 0.0  # unused slots read zeros
    mask[:, :k] = used
    return feats, mask


def fleet_observations(
    know: Knowledge,
    prob: NDArray[np.float64],
    unc: NDArray[np.float64],
    sampler: WindowSampler,
    size: tuple[float, float],
    comm_radius: float,
    slots: int,
    *,
    kernel: bool = True,
) -> tuple[F32, F32, F32, NDArray[np.int8]]:
    """Every UAV's ``own`` features, belief window, neighbour features and mask.

    :func:`own_features`, :meth:`WindowSampler.sample` of every UAV's maps (``prob``,
    ``unc`` ``(n, M)``) around its pose and :func:`neighbour_features`; ``kernel``: in one
    call of the compiled :func:`crsaet.env.compiled.observe` (the same values), when
    numpy's loops are at hand.
    """
    compiled = observation_kernel() if kernel else None
    p = know.poses
    n = p.shape[0]
    if compiled is None:
        nb, mask = neighbour_features(know, comm_radius, slots)
        windows = sampler.sample(prob, unc, np.arange(n), p)
        return own_features(know, size), windows, nb, mask
    observe, table = compiled
    g, w = sampler.grid, sampler.window
    own = np.empty((n, 5), dtype=np.float32)
    windows = np.empty((n, 2, w, w), dtype=np.float32)
    k = min(slots, n) if n >= 2 else 0
    used = np.zeros((n, k), dtype=np.bool_)
    feats = np.zeros((n, slots, 4), dtype=np.float32)
    observe(
        np.ascontiguousarray(p, dtype=np.float64),
        np.ascontiguousarray(know.active),
        float(size[0]),
        float(size[1]),
        np.ascontiguousarray(prob),
        np.ascontiguousarray(unc),
        sampler.rotate,
        g.dx,
        g.dy,
        g.nx,
        g.ny,
        np.ascontiguousarray(know.neighbours),
        float(comm_radius),
        own,
        windows,
        used,
        feats,
        table,
    )
    mask = np.zeros((n, slots), dtype=np.int8)
    mask[:, :k] = used
    return own, windows, feats, mask


@functools.cache
def observation_kernel() -> tuple[Callable[..., Any], NDArray[np.int64]] | None:
    """:func:`crsaet.env.compiled.observe`, the compiled :func:`fleet_observations`, and its
    table of numpy's loops (numba is imported, and the kernel loaded or compiled, on first
    use); None without numpy's loops."""
    from crsaet.env.compiled import LOOPS, observe

    kernel = with_loops(observe, LOOPS)
    if kernel is not None:  # the first call loads (or compiles) the machine code now
        p, one = np.zeros((2, 3)), np.zeros((2, 1))
        f32 = np.zeros
        observe(
            p,
            np.ones(2, dtype=np.bool_),
            1.0,
            1.0,
            one,
            one.copy(),
            True,
            1.0,
            1.0,
            1,
            1,
            np.eye(2, dtype=np.bool_),
            1.0,
            f32((2, 5), dtype=np.float32),
            f32((2, 2, 1, 1), dtype=np.float32),
            np.zeros((2, 1), dtype=np.bool_),
            f32((2, 1, 4), dtype=np.float32),
            kernel[1],
        )
    return kernel
