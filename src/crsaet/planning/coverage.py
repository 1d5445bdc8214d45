"""Footprint coverage over a horizon (SPEC §7, Eq. 10-11): the union kernel and its reference.

A horizon's reach is ``P d + R_s`` (1175 m, ~41 cells), so each UAV's weight map is cut once
per step to a ``41 x 41`` window with row prefix sums (:class:`CoverageWindow`). In every
window row a footprint disc covers one interval of columns; the union of a horizon's discs
is computed per row as bit masks (one 64-bit word per row), and a row whose union is one
interval (almost all rows) is summed with two prefix-sum look-ups. Rows with a gap fall back
to an exact bitwise sum. :func:`footprint_union_reference` is the slow, obviously correct
definition the tests hold the window to.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crsaet.geometry.grid import Grid

F64 = NDArray[np.float64]

_WORD = 62
"""Columns per bit-mask word (``1 << 62`` still fits a signed 64-bit integer)."""


def footprint_union_reference(
    grid: Grid, weights: F64, positions: ArrayLike, radius: float
) -> float:
    """Sum of ``weights`` over the union of the discs around ``positions`` (slow, exact).

    A cell belongs to the union when its centre lies within ``radius`` of at least one
    position; it is counted once however many discs contain it.

    Args:
        grid: the search grid.
        weights: ``(M,)`` per-cell weights.
        positions: ``(P, 2)`` predicted positions [m].
        radius: R_s [m].
    """
    pts = np.atleast_2d(np.asarray(positions, dtype=np.float64))
    c = grid.centers
    inside = np.zeros(grid.n_cells, dtype=bool)
    for x, y in pts:
        inside |= (c[:, 0] - x) ** 2 + (c[:, 1] - y) ** 2 <= radius * radius
    return float(weights[inside].sum())


@dataclass(frozen=True)
class ReachWindow:
    """Each planning UAV's reachable window of the grid: the cells a horizon can observe.

    The window of a UAV at ``c`` holds every cell whose centre lies within
    ``reach + radius`` of ``c`` (``floor(2 (reach + radius) / dx) + 2`` columns and as many
    rows, clipped to the grid). Everything the coverage terms read is elementwise on the
    maps, so computing it on :meth:`cut` windows gives the values of the full maps.

    Attributes:
        grid: the search grid.
        width, height: window size [cells].
        col0, row0: ``(n,)`` first column and row of each UAV's window.
    """

    grid: Grid
    width: int
    height: int
    col0: NDArray[np.int64]
    row0: NDArray[np.int64]

    @classmethod
    def around(cls, grid: Grid, centers: F64, reach: float, radius: float) -> ReachWindow:
        """The windows of UAVs at ``centers`` ``(n, 2)`` [m] whose horizon positions lie
        within ``reach`` [m] of them, with footprints of ``radius`` [m]."""
        span = reach + radius
        wc = min(grid.nx, math.floor(2.0 * span / grid.dx) + 2)
        hr = min(grid.ny, math.floor(2.0 * span / grid.dy) + 2)
        c0 = np.ceil((centers[:, 0] - span) / grid.dx - 0.5).astype(np.int64)
        r0 = np.ceil((centers[:, 1] - span) / grid.dy - 0.5).astype(np.int64)
        return cls(grid, wc, hr, np.clip(c0, 0, grid.nx - wc), np.clip(r0, 0, grid.ny - hr))

    def cut(self, maps: F64, rows: NDArray[np.intp] | None = None) -> F64:
        """The windows ``(n, height, width)`` of per-UAV maps.

        Args:
            maps: ``(N, M)`` maps, one row per UAV (only the rows read are touched).
            rows: ``(n,)`` the row of ``maps`` of each window's UAV (default ``0 .. n-1``).
        """
        g = self.grid
        n = self.col0.size
        idx = np.arange(n) if rows is None else np.asarray(rows, dtype=np.intp)
        full = np.asarray(maps).reshape(-1, g.ny, g.nx)
        r = self.row0[:, None] + np.arange(self.height)
        c = self.col0[:, None] + np.arange(self.width)
        return np.ascontiguousarray(full[idx[:, None, None], r[:, :, None], c[:, None, :]])


class CoverageWindow:
    """Union-of-footprints sums on per-UAV local windows (the fast J_T / J_F kernel).

    Args:
        window: the UAVs' reachable windows.
        weights: ``(n, height, width)`` each UAV's weights on its window
            (:meth:`ReachWindow.cut` of one weight map per UAV).
        radius: footprint radius R_s [m].

    Every position later passed to :meth:`union_sum` must lie within the ``reach`` the
    window was built for (:meth:`ReachWindow.around`) of its UAV's centre (true by
    construction for horizons of ``P`` steps and ``reach >= P d``); the window then
    contains every cell of every footprint.
    """

    def __init__(self, window: ReachWindow, weights: F64, radius: float) -> None:
        grid = window.grid
        n = window.col0.size
        self.grid = grid
        self.radius = float(radius)
        self.width = wc = window.width
        self.height = hr = window.height
        self.col0 = window.col0
        self.row0 = window.row0
        win = np.asarray(weights, dtype=np.float64).reshape(n, hr, wc)
        self.window = win  # (n, H, W)
        # Row prefix sums, with `hr` empty rows after each window where the scan rows of a
        # candidate that needs fewer rows than the batch's longest scan may end.
        pre = np.zeros((n, 2 * hr, wc + 1))
        np.cumsum(win, axis=2, out=pre[:, :hr, 1:])
        self._prefix = pre.reshape(-1)
        self._padded = np.zeros((n, 2 * hr, wc))
        self._padded[:, :hr] = win
        self._words = -(-wc // _WORD)
        self._rho_y = self.radius / grid.dy  # disc radius in rows
        self._rho2 = (self.radius / grid.dx) ** 2
        self._aspect2 = (grid.dy / grid.dx) ** 2
        k = np.arange(hr, dtype=np.float64)
        self._powers = np.column_stack([np.ones(hr), k, k * k])
        self._scan = np.arange(hr, dtype=np.int64)[:, None]
        self._cache: dict[bytes, tuple[F64, F64, NDArray[np.int64]]] = {}
        self._shifts = np.arange(_WORD, dtype=np.int64)
        self._buffers: dict[tuple[int, int, int], dict[str, F64]] = {}

    @classmethod
    def on_maps(
        cls, grid: Grid, weights: F64, centers: F64, reach: float, radius: float
    ) -> CoverageWindow:
        """The kernel on full weight maps ``(n, M)`` of UAVs at ``centers`` ``(n, 2)`` [m]."""
        window = ReachWindow.around(grid, centers, reach, radius)
        return cls(window, window.cut(weights), radius)

    def _workspace(self, p: int, n: int) -> dict[str, F64]:
        # one workspace per thread: the swarms of a fleet's parts may be summed at once
        key = (p, n, threading.get_ident())
        ws = self._buffers.get(key)
        if ws is None:
            size = self.height * p * n
            ws = {
                "h": np.empty(size),
                "e": np.empty(2 * size),
                "red": np.empty(4 * self.height * n),
                "shift": np.empty(2 * p * n),
                "coef": np.empty((p, 3, n)),
            }
            self._buffers[key] = ws
        return ws

    @property
    def prefix(self) -> F64:
        """The row prefix sums, flat: window row ``r`` (``uav * 2 height + row``) starts at
        ``r * (width + 1)``; rows past a window's height are zero."""
        return self._prefix

    @property
    def padded(self) -> F64:
        """``(n * 2 height, width)`` the weights, each window followed by ``height`` zero rows."""
        return self._padded.reshape(-1, self.width)

    @property
    def scan_constants(self) -> tuple[float, float, float, int]:
        """``(rho_y, rho^2, s^2, words)``: the disc radius in rows, its square in columns,
        the squared row-to-column aspect and the bit-mask words per row."""
        return self._rho_y, self._rho2, self._aspect2, self._words

    def layout(self, uav: NDArray[np.intp]) -> tuple[F64, F64, NDArray[np.int64]]:
        """Per-candidate constants (cached): the ``(N,)`` offsets [cells] from grid to window
        coordinates and the ``(N,)`` first padded prefix row of each candidate's window."""
        key = uav.tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        first = (uav * (2 * self.height)).astype(np.int64)
        made = (
            np.asarray(self.col0[uav] + 0.5, dtype=np.float64),
            np.asarray(self.row0[uav] + 0.5, dtype=np.float64),
            first,
        )
        if len(self._cache) > 8:
            self._cache.clear()
        self._cache[key] = made
        return made

    def union_sum(self, x: F64, y: F64, uav: NDArray[np.intp]) -> F64:
        """Sums of the weights over the union of each candidate's footprints.

        Args:
            x, y: ``(P, N)`` horizon positions [m] of N candidates, step-major.
            uav: ``(N,)`` the window (UAV row of ``weights``) of each candidate.

        Returns:
            ``(N,)`` union sums.
        """
        g = self.grid
        p, n = x.shape
        wc = self.width
        off_x, off_y, first = self.layout(uav)
        xs = (x * (1.0 / g.dx) - off_x).reshape(-1)  # window columns
        ys = y * (1.0 / g.dy) - off_y  # window rows, (P, N)
        # Each candidate scans the window rows its discs can reach, from its own first row;
        # the batch scans as many rows as its longest candidate needs.
        last = self.height - 1
        top = np.ceil(ys.min(axis=0) - self._rho_y)
        np.maximum(top, 0.0, out=top)
        np.minimum(top, last, out=top)
        bottom = np.floor(ys.max(axis=0) + self._rho_y)
        np.minimum(bottom, last, out=bottom)
        hr = max(1, int(np.max(bottom - top)) + 1)
        ys = (ys - top).reshape(-1)
        ws = self._workspace(p, n)
        size = hr * p * n
        # Squared half-width [cells^2] of each disc's chord on each scan row k, as one
        # product per disc: rho^2 - s^2 (k - y)^2 = [1, k, k^2] . [rho^2 - s^2 y^2, 2 s^2 y,
        # -s^2]. Disc-major layout (P, H, N): the reductions over discs below then read
        # contiguous blocks.
        coef = ws["coef"]
        yq = ys.reshape(p, n)
        np.multiply(yq, yq, out=coef[:, 0])
        coef[:, 0] *= -self._aspect2
        coef[:, 0] += self._rho2
        np.multiply(yq, 2.0 * self._aspect2, out=coef[:, 1])
        coef[:, 2] = -self._aspect2
        h = np.matmul(self._powers[:hr], coef, out=ws["h"][:size].reshape(p, hr, n))
        with np.errstate(invalid="ignore"):
            np.sqrt(h, out=h)  # NaN on rows the disc does not reach
        # Both ends of every chord, offset to be non-negative so the integer cast truncates
        # like floor: e[0] = W - (first column inside) = floor(W - x + h), e[1] = one past
        # the last column inside = floor(x + 1 + h), both clipped to [0, W]; NaN (row not
        # reached) counts as 0, the empty chord [W, 0).
        ends = ws["e"][: 2 * size].reshape(2, p, hr, n)
        shift = ws["shift"].reshape(2, p, 1, n)
        np.subtract(wc, xs.reshape(p, 1, n), out=shift[0])
        np.add(xs.reshape(p, 1, n), 1.0, out=shift[1])
        np.add(h, shift, out=ends)
        # Per scan row, over the discs: the largest ends (fmax: rows not reached count as 0)
        # give lo (leftmost start) and hi (rightmost end); the smallest ends over the discs
        # that reach the row (fmin skips NaN) give the rightmost start and leftmost end.
        # Clipping and flooring are monotone, so they commute with max and min and are
        # applied to the reduced arrays only.
        e = ends.reshape(2, p, hr * n)
        red = ws["red"][: 4 * hr * n].reshape(4, hr * n)
        np.fmax(e[:, 0], e[:, min(1, p - 1)], out=red[:2])
        np.fmin(e[:, 0], e[:, min(1, p - 1)], out=red[2:])
        for q in range(2, p):
            np.fmax(red[:2], e[:, q], out=red[:2])
            np.fmin(red[2:], e[:, q], out=red[2:])
        np.fmax(red, 0.0, out=red)
        np.minimum(red, wc, out=red)
        ired = red.astype(np.int64).reshape(4, hr, n)
        lo = np.subtract(wc, ired[0], out=ired[0])  # (H, N), W if no disc reaches the row
        hi = ired[1]  # 0 if none
        # A row has no gap when every disc reaching it has a non-empty chord and all of
        # them overlap (rightmost start < leftmost end), or when [lo, hi) is empty.
        sure = np.subtract(wc, ired[2], out=ired[2]) < ired[3]
        sure |= hi <= lo
        np.maximum(hi, lo, out=hi)
        # Rows past the window (for candidates scanning fewer rows) read empty rows.
        row = (first + top.astype(np.int64))[None, :] + self._scan[:hr]
        base = row * (wc + 1)
        total = self._prefix.take(base + hi) - self._prefix.take(base + lo)
        check = np.flatnonzero(~sure)
        if check.size:
            r, c = np.divmod(check, n)
            chords = ends[:, :, r, c]  # (2, P, g)
            np.fmax(chords, 0.0, out=chords)
            np.minimum(chords, wc, out=chords)
            ic = chords.astype(np.int64)
            a = np.subtract(wc, ic[0], out=ic[0])
            b = np.maximum(ic[1], a, out=ic[1])  # an empty interval is [a, a)
            gi, unions = self._gaps(a, b, lo.reshape(-1)[check], hi.reshape(-1)[check])
            if gi.size:
                rows = check[gi]
                total.reshape(-1)[rows] = self._exact_rows(unions, row.reshape(-1)[rows])
        return np.asarray(total.sum(axis=0))

    def _gaps(
        self,
        a: NDArray[np.int64],
        b: NDArray[np.int64],
        lo: NDArray[np.int64],
        hi: NDArray[np.int64],
    ) -> tuple[NDArray[np.intp], list[NDArray[np.int64]]]:
        """Which of ``g`` scan rows have a gap in their union of chords.

        Args:
            a, b: ``(P, g)`` chord intervals ``[a, b)`` [columns] of the rows' discs.
            lo, hi: ``(g,)`` the rows' leftmost start and rightmost end.

        Returns:
            The indices of the rows whose union is not ``[lo, hi)``, and the union bit masks
            ``(g,)`` of those rows, one array per 62-column word.
        """
        one = np.int64(1)
        gap = np.zeros(lo.size, dtype=bool)
        unions = []
        for w in range(self._words):
            if self._words == 1:
                ma, mb = np.left_shift(one, a), np.left_shift(one, b)
                low, high = lo, hi
            else:
                ma = np.left_shift(one, np.clip(a - w * _WORD, 0, _WORD))
                mb = np.left_shift(one, np.clip(b - w * _WORD, 0, _WORD))
                low = np.clip(lo - w * _WORD, 0, _WORD)
                high = np.clip(hi - w * _WORD, 0, _WORD)
            u = np.bitwise_or.reduce(mb - ma, axis=0)
            gap |= u != (np.left_shift(one, high) - np.left_shift(one, low))
            unions.append(u)
        gi = np.flatnonzero(gap)
        return gi, [u[gi] for u in unions]

    def _exact_rows(self, unions: list[NDArray[np.int64]], row: NDArray[np.int64]) -> F64:
        """Exact sums of scan rows with a gap, from their union masks (one per word)."""
        win = self._padded.reshape(-1, self.width)[row]  # (g, W)
        out = np.zeros(row.size)
        for w, u in enumerate(unions):
            c0 = w * _WORD
            c1 = min(self.width, c0 + _WORD)
            bits = (u[:, None] >> self._shifts[: c1 - c0]) & 1
            out += (bits * win[:, c0:c1]).sum(axis=1)
        return out


def target_gain(window: CoverageWindow, x: F64, y: F64, uav: NDArray[np.intp]) -> F64:
    """J_T (Eq. 10) of N candidates: union sum of :func:`target_weights`.

    Args:
        window: a :class:`CoverageWindow` built on ``target_weights(p, delta_p)``.
        x, y: ``(P, N)`` horizon positions [m] (steps 1..P), step-major.
        uav: ``(N,)`` each candidate's UAV (row of the window's weights).
    """
    return window.union_sum(x, y, uav)


def information_gain(window: CoverageWindow, x: F64, y: F64, uav: NDArray[np.intp]) -> F64:
    """J_F (Eq. 11) of N candidates: union sum of :func:`information_weights`.

    Args:
        window: a :class:`CoverageWindow` built on ``information_weights(p, chi)``.
        x, y: ``(P, N)`` horizon positions [m] (steps 1..P), step-major.
        uav: ``(N,)`` each candidate's UAV.
    """
    return window.union_sum(x, y, uav)
