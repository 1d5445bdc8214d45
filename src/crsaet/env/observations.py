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
        *,
        kernel: bool = False,
    ) -> F32:
        """``(k, 2, W, W)`` windows of the maps of ``uavs`` around their ``poses``.

        ``kernel``: gather by the compiled :func:`window_kernel` (the same values).
        """
        if kernel:
            g = self.grid
            out = np.empty((uavs.size, 2, self.window, self.window), dtype=np.float32)
            psi = poses[:, 2]
            window_kernel()(
                np.ascontiguousarray(prob),
                np.ascontiguousarray(unc),
                np.ascontiguousarray(uavs, dtype=np.int64),
                np.ascontiguousarray(poses[:, :2]),
                np.cos(psi),
                np.sin(psi),
                self.rotate,
                g.dx,
                g.dy,
                g.nx,
                g.ny,
                out,
            )
            return out
        flat, inside = self.indices(poses)
        keys = flat + (uavs * prob.shape[1])[:, None, None]
        out = np.empty((uavs.size, 2, self.window, self.window), dtype=np.float32)
        out[:, 0] = prob.reshape(-1).take(keys)
        out[:, 1] = unc.reshape(-1).take(keys)
        out *= inside[:, None]
        return out


@functools.cache
def window_kernel() -> Callable[..., Any]:
    """The compiled windows of :meth:`WindowSampler.sample`: ``(prob, unc, uavs, xy, cos psi,
    sin psi, rotate, dx, dy, nx, ny, out)`` fills ``out`` ``(k, 2, W, W)`` with the values of
    the numpy path (the same cell of each sample, by the same operations without
    ``fastmath``; float32 by rounding; zeros outside the area). numba is imported, and the
    kernel loaded or compiled, on first use.
    """
    import numba

    @numba.njit(cache=True, nogil=True)
    def windows(
        prob: Any,
        unc: Any,
        uavs: Any,
        xy: Any,
        cos: Any,
        sin: Any,
        rotate: bool,
        dx: float,
        dy: float,
        nx: int,
        ny: int,
        out: Any,
    ) -> None:  # pragma: no cover - compiled
        w = out.shape[2]
        h = w // 2
        for u in range(uavs.shape[0]):
            x, y = xy[u, 0], xy[u, 1]
            c, s = cos[u], sin[u]
            col0 = np.int64(np.floor(x / dx)) - h
            row0 = np.int64(np.floor(y / dy)) - h
            pu, uu = prob[uavs[u]], unc[uavs[u]]
            for a in range(w):
                for b in range(w):
                    if rotate:
                        # sample (a, b): a cells along the heading, b to its right
                        fwd = (a - h) * dx
                        left = -((b - h) * dy)
                        ix = np.int64(np.floor((x + c * fwd - s * left) / dx))
                        iy = np.int64(np.floor((y + s * fwd + c * left) / dy))
                    else:
                        ix, iy = col0 + b, row0 + a
                    if 0 <= ix < nx and 0 <= iy < ny:
                        m = iy * nx + ix
                        out[u, 0, a, b] = pu[m]
                        out[u, 1, a, b] = uu[m]
                    else:
                        out[u, 0, a, b] = 0.0
                        out[u, 1, a, b] = 0.0

    # the first call loads (or compiles) the machine code: here, not in an env step
    one, ids = np.zeros((1, 1)), np.zeros(1, dtype=np.int64)
    out = np.empty((1, 2, 1, 1), dtype=np.float32)
    windows(one, one, ids, np.zeros((1, 2)), one[0], one[0], True, 1.0, 1.0, 1, 1, out)
    return windows


def neighbour_features(
    know: Knowledge, comm_radius: float, slots: int, *, kernel: bool = False
) -> tuple[F32, NDArray[np.int8]]:
    """Relative poses ``(n, K, 4)`` of each UAV's neighbours (nearest first) and the mask.

    ``kernel``: compute them by the compiled :func:`neighbour_kernel` (the same values,
    with numpy's own loops of ``hypot``, ``cos`` and ``sin``), when numpy's loops are at
    hand.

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
    if kernel and (compiled := neighbour_kernel()) is not None:
        k = min(slots, n)
        used = np.empty((n, k), dtype=np.bool_)
        neighbours, table = compiled
        neighbours(
            np.ascontiguousarray(p, dtype=np.float64),
            np.ascontiguousarray(know.neighbours),
            float(comm_radius),
            used,
            feats,
            table,
        )
        mask[:, :k] = used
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


@functools.cache
def neighbour_kernel() -> tuple[Callable[..., Any], NDArray[np.int64]] | None:
    """:func:`crsaet.env.compiled.neighbours`, the compiled :func:`neighbour_features`, and
    its table of numpy's loops (numba is imported, and the kernel loaded or compiled, on
    first use); None without numpy's loops."""
    from crsaet.env.compiled import LOOPS, neighbours

    kernel = with_loops(neighbours, LOOPS)
    if kernel is not None:  # the first call loads (or compiles) the machine code now
        used = np.empty((2, 1), dtype=np.bool_)
        out = np.zeros((2, 1, 4), dtype=np.float32)
        neighbours(np.zeros((2, 3)), np.eye(2, dtype=np.bool_), 1.0, used, out, kernel[1])
    return kernel
