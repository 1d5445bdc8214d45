"""The search grid (SPEC §1).

Cells are 0-based ``(n_x, n_y)``; the flat index is ``m = n_y * N_x + n_x`` (row-major,
rows are y), so a flat map reshapes to ``(N_y, N_x)``. Cell centres are
``((n_x + 0.5) dx, (n_y + 0.5) dy)``.

Example:
    >>> g = Grid(size=(6000.0, 6000.0), cells=(100, 100))
    >>> int(g.index(3, 2))
    203
    >>> g.center(203).tolist()
    [210.0, 150.0]
    >>> int(g.footprint_mask(np.array([[3000.0, 3000.0]]), 800.0).sum())
    556
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class Grid:
    """A rectangular grid of ``N_x x N_y`` cells over ``L_x x L_y`` metres."""

    size: tuple[float, float]
    """(L_x, L_y) [m]."""
    cells: tuple[int, int]
    """(N_x, N_y)."""
    _cache: dict[str, object] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        if min(self.size) <= 0 or min(self.cells) < 1:
            raise ValueError(f"grid needs positive size and cell counts, got {self}")

    @property
    def nx(self) -> int:
        return int(self.cells[0])

    @property
    def ny(self) -> int:
        return int(self.cells[1])

    @property
    def n_cells(self) -> int:
        """M = N_x N_y."""
        return self.nx * self.ny

    @property
    def shape(self) -> tuple[int, int]:
        """Shape ``(N_y, N_x)`` of a map reshaped to 2-D (rows are y)."""
        return (self.ny, self.nx)

    @property
    def dx(self) -> float:
        """Cell width [m]."""
        return float(self.size[0]) / self.nx

    @property
    def dy(self) -> float:
        """Cell height [m]."""
        return float(self.size[1]) / self.ny

    def index(self, n_x: ArrayLike, n_y: ArrayLike) -> NDArray[np.int64]:
        """Flat index of cell(s) ``(n_x, n_y)``."""
        return np.asarray(n_y, dtype=np.int64) * self.nx + np.asarray(n_x, dtype=np.int64)

    def cell_of_index(self, m: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """``(n_x, n_y)`` of flat index(es) ``m``."""
        mm = np.asarray(m, dtype=np.int64)
        return mm % self.nx, mm // self.nx

    def center(self, m: ArrayLike) -> NDArray[np.float64]:
        """Centre(s) [m] of flat index(es) ``m``, shape ``(..., 2)``."""
        n_x, n_y = self.cell_of_index(m)
        return np.stack([(n_x + 0.5) * self.dx, (n_y + 0.5) * self.dy], axis=-1)

    @cached_property
    def centers(self) -> NDArray[np.float64]:
        """All cell centres [m], shape ``(M, 2)``, in flat-index order."""
        return self.center(np.arange(self.n_cells))

    def cell_at(self, xy: ArrayLike) -> NDArray[np.int64]:
        """Flat index of the cell containing point(s) ``xy`` [m] (clamped to the grid)."""
        p = np.asarray(xy, dtype=np.float64)
        # minimum/maximum, not np.clip: same values, far cheaper on integer arrays
        n_x = np.minimum(np.maximum(np.floor(p[..., 0] / self.dx).astype(np.int64), 0), self.nx - 1)
        n_y = np.minimum(np.maximum(np.floor(p[..., 1] / self.dy).astype(np.int64), 0), self.ny - 1)
        return self.index(n_x, n_y)

    def footprint_mask(self, xy: ArrayLike, radius: float) -> NDArray[np.bool_]:
        """Cells whose centre lies within ``radius`` [m] of each point.

        Args:
            xy: points [m], shape ``(n, 2)``.
            radius: disc radius [m].

        Returns:
            Boolean array ``(n, M)``.
        """
        p = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        out = np.zeros((p.shape[0], self.n_cells), dtype=bool)
        for i, idx in enumerate(self.footprint_indices(p, radius)):
            out[i, idx] = True
        return out

    def footprint_indices(self, xy: ArrayLike, radius: float) -> list[NDArray[np.int64]]:
        """Flat indices of the cells whose centre lies within ``radius`` of each point.

        Only the bounding box of each disc is examined, so the cost is independent of M.
        Within a disc the indices are in row-major order (rows are y). All points are
        processed in one pass over boxes of a common size.
        """
        flat, counts = self.footprint_cells(xy, radius)
        if counts.size == 0:
            return []
        return np.split(flat, np.cumsum(counts)[:-1])

    def footprint_cells(
        self, xy: ArrayLike, radius: float
    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """:meth:`footprint_indices` of every point concatenated, and the count per point.

        Returns:
            ``(total,)`` the points' cell lists one after the other, and ``(k,)`` counts.
        """
        p = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        k = p.shape[0]
        if k == 0:
            return np.empty(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        r2 = radius * radius
        x, y = p[:, 0], p[:, 1]
        x0 = np.maximum(np.floor((x - radius) / self.dx - 0.5).astype(np.int64), 0)
        x1 = np.minimum(np.ceil((x + radius) / self.dx - 0.5).astype(np.int64), self.nx - 1)
        y0 = np.maximum(np.floor((y - radius) / self.dy - 0.5).astype(np.int64), 0)
        y1 = np.minimum(np.ceil((y + radius) / self.dy - 0.5).astype(np.int64), self.ny - 1)
        bx = max(int((x1 - x0).max()) + 1, 0)
        by = max(int((y1 - y0).max()) + 1, 0)
        if bx == 0 or by == 0:
            return np.empty(0, dtype=np.int64), np.zeros(k, dtype=np.int64)
        ix = x0[:, None] + np.arange(bx)  # (k, bx)
        iy = y0[:, None] + np.arange(by)  # (k, by)
        cx = (ix + 0.5) * self.dx
        cy = (iy + 0.5) * self.dy
        inside = (cx[:, None, :] - x[:, None, None]) ** 2 + (
            cy[:, :, None] - y[:, None, None]
        ) ** 2 <= r2
        inside &= (ix <= x1[:, None])[:, None, :] & (iy <= y1[:, None])[:, :, None]
        u, jy, jx = np.nonzero(inside)
        flat = self.index(ix[u, jx], iy[u, jy])
        return np.asarray(flat, dtype=np.int64), np.bincount(u, minlength=k)

    def contains(self, xy: ArrayLike) -> NDArray[np.bool_]:
        """True where point(s) lie inside the area (borders included)."""
        p = np.asarray(xy, dtype=np.float64)
        return (
            (p[..., 0] >= 0.0)
            & (p[..., 0] <= self.size[0])
            & (p[..., 1] >= 0.0)
            & (p[..., 1] <= self.size[1])
        )
