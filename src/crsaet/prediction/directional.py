"""DG-Prediction: directional stretching and directional graph diffusion (SPEC §5, §3.2).

For every valid track of UAV i (peak ``g_peak``, escape heading ``phi_j``, speed ``v_j``):

1. **Stretching** (Eq. 19-21), on the cells within the influence radius R_inf of the peak
   (the nearest peak when discs overlap): ``theta_m = atan2(y_m - y_peak, x_m - x_peak)``;
   ``d(m) = w_o vbar`` inside the sector ``|wrap(theta_m - phi_j)| <= 3 sigma_theta``, ``vbar``
   elsewhere in the disc, 0 outside every disc; ``vbar = v_j T_s / dx`` is the speed in cells
   per step (SPEC Decision); ``p~ = p + min(lambda_d d, 1) (mean_8(p) - p)``, clipped to [0, 1].
2. **Directional diffusion** (Eq. 22-30): one step of :func:`crsaet.prediction.graph.diffuse`
   with the per-cell heading ``phi_j`` inside the discs and isotropic (kappa = 1) elsewhere,
   then clipped to [0, 1].

Every UAV predicts on its own map with its own tracks; the fleet is one batched call.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet import parallel
from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.config import PredictionConfig, Scenario
from crsaet.geometry.angles import wrap
from crsaet.geometry.grid import Grid
from crsaet.prediction.base import map_active_rows
from crsaet.prediction.graph import HeadingField, max_degree, neighbour_mean_at
from crsaet.prediction.isotropic import diffuse_substeps, euler_substeps
from crsaet.prediction.stencil import compiled_pays


@dataclass(frozen=True)
class DirectionalFields:
    """Per-cell inputs of DG-Prediction for a batch of maps, on the cells of influence discs.

    Attributes:
        shape: ``(n, N_y, N_x)`` of the batch.
        cells: sorted flat indices into the batch of the cells within R_inf of a peak.
        gain_at: ``(K,)`` stretching gain ``min(lambda_d d(m), 1)``.
        sector_at: ``(K,)`` bool, inside that peak's ``3 sigma_theta`` sector.
        box_at: ``(K,)`` which box (track) each cell takes its values from, the nearest
            peak within R_inf.
        box_heading: ``(B,)`` the escape heading [rad] of each kept box (a valid track whose
            box reaches the grid), in (UAV, track) order.

    Every other cell diffuses isotropically and is not stretched. ``heading``, ``gain`` and
    ``sector`` give the dense fields (NaN, 0 and False outside the discs).
    """

    shape: tuple[int, int, int]
    cells: NDArray[np.int64]
    gain_at: NDArray[np.float64]
    sector_at: NDArray[np.bool_]
    box_at: NDArray[np.int64]
    box_heading: NDArray[np.float64]

    @cached_property
    def heading_at(self) -> NDArray[np.float64]:
        """``(K,)`` the escape heading [rad] of each cell's box."""
        return self.box_heading[self.box_at]

    def _dense(self, values: NDArray[Any], fill: Any) -> NDArray[Any]:
        out = np.full(int(np.prod(self.shape)), fill, dtype=values.dtype)
        out[self.cells] = values
        return out.reshape(self.shape)

    @property
    def heading(self) -> NDArray[np.float64]:
        """``(n, N_y, N_x)`` heading, NaN outside every influence disc (isotropic there)."""
        return self._dense(self.heading_at, np.nan)

    @property
    def gain(self) -> NDArray[np.float64]:
        """``(n, N_y, N_x)`` stretching gain, 0 outside every disc."""
        return self._dense(self.gain_at, 0.0)

    @property
    def sector(self) -> NDArray[np.bool_]:
        """``(n, N_y, N_x)`` inside a peak's ``3 sigma_theta`` sector."""
        return self._dense(self.sector_at, False)

    @property
    def heading_field(self) -> HeadingField:
        """The heading field in the form :func:`crsaet.prediction.graph.diffuse` takes."""
        ok = np.isfinite(self.heading_at)
        # the table's entries the kept cells do not read may be any finite value
        table = np.where(np.isfinite(self.box_heading), self.box_heading, 0.0)
        if ok.all():
            return HeadingField(self.cells, self.heading_at, self.box_at, table)
        return HeadingField(self.cells[ok], self.heading_at[ok], self.box_at[ok], table)


def directional_fields(
    grid: Grid,
    position: NDArray[np.float64],
    heading: NDArray[np.float64],
    speed: NDArray[np.float64],
    valid: NDArray[np.bool_],
    influence_radius: float,
    sigma_theta: float,
    w_o: float,
    lambda_d: float,
    step_seconds: float,
) -> DirectionalFields:
    """Build the heading and stretching-gain fields of a batch of maps (Eq. 19-20).

    Args:
        grid: the grid.
        position: ``(n, T, 2)`` track peaks [m].
        heading: ``(n, T)`` escape headings [rad].
        speed: ``(n, T)`` target speeds [m/s].
        valid: ``(n, T)`` which tracks exist.
        influence_radius: R_inf [m].
        sigma_theta: kernel width [rad]; the sector is ``3 sigma_theta`` wide each side.
        w_o: boost inside the sector.
        lambda_d: stretching gain.
        step_seconds: T_s [s].

    Returns:
        The fields; the cost grows with the number of tracks and the disc areas, not with M
        (one map's worth of scratch arrays is reset box by box).
    """
    n = position.shape[0]
    ny, nx = grid.shape
    r = float(influence_radius)
    # every valid track with a finite peak, in (UAV, track) order
    ii, jj = np.nonzero(valid)
    px, py = position[ii, jj, 0], position[ii, jj, 1]
    fin = np.isfinite(px) & np.isfinite(py)
    ii, jj = ii[fin], jj[fin]
    phi = heading[ii, jj]
    # The UAVs share most of their tracks (the same reports and messages): the per-cell
    # values of a box depend on its peak, heading and speed only, so they are computed once
    # per distinct (bit for bit) quadruple and read by every box that has it.
    key = np.stack([px[fin], py[fin], phi, speed[ii, jj]], axis=-1)
    _, first, which = np.unique(
        np.ascontiguousarray(key).view(np.dtype((np.void, 32))).ravel(),
        return_index=True,
        return_inverse=True,
    )
    upx, upy, uphi, uspeed = key[first].T
    x0 = np.maximum(_cell_bound(np.floor((upx - r) / grid.dx - 0.5), nx), 0)
    x1 = np.minimum(_cell_bound(np.ceil((upx + r) / grid.dx - 0.5), nx), nx - 1)
    y0 = np.maximum(_cell_bound(np.floor((upy - r) / grid.dy - 0.5), ny), 0)
    y1 = np.minimum(_cell_bound(np.ceil((upy + r) / grid.dy - 0.5), ny), ny - 1)
    wide = np.maximum(x1 - x0 + 1, 0)
    count = wide * np.maximum(y1 - y0 + 1, 0)
    keep = (count > 0)[which]
    if not keep.any():
        return DirectionalFields(
            (n, ny, nx),
            np.zeros(0, np.int64),
            np.zeros(0),
            np.zeros(0, bool),
            np.zeros(0, np.int64),
            np.zeros(0),
        )
    # every distinct box's cells, row by row, box after box: distances, angles, sector, gain
    start = np.zeros(count.size + 1, dtype=np.int64)
    np.cumsum(count, out=start[1:])
    box = np.repeat(np.arange(count.size), count)
    local = np.arange(int(start[-1])) - start[box]
    ddx = (x0[box] + local % wide[box] + 0.5) * grid.dx - upx[box]
    ddy = (y0[box] + local // wide[box] + 0.5) * grid.dy - upy[box]
    d2 = ddx**2 + ddy**2
    theta = np.arctan2(ddy, ddx)
    insec = (np.abs(wrap(theta - uphi[box])) <= 3.0 * sigma_theta) | (d2 == 0.0)
    vbar = uspeed * step_seconds / grid.dx  # [cells / step]
    g = np.minimum(lambda_d * np.where(insec, w_o * vbar[box], vbar[box]), 1.0)
    # the boxes in (UAV, track) order, each reading its distinct box's cells from ``src``
    b = which[keep]
    args = (ii[keep], x0[b], x1[b], y0[b], y1[b], start[b], d2, r * r, g, insec)
    if compiled_pays(n * ny * nx):
        from crsaet.prediction import kernels  # numba, on first use

        cells, box_at, gain_at, sector_at = kernels.disc_fields(ny * nx, nx, *args)
    else:
        cells, box_at, gain_at, sector_at = _nearest_peaks(n, ny, nx, *args)
    return DirectionalFields((n, ny, nx), cells, gain_at, sector_at, box_at, phi[keep])


def _nearest_peaks(
    n: int,
    ny: int,
    nx: int,
    uav: NDArray[np.int64],
    x0: NDArray[np.int64],
    x1: NDArray[np.int64],
    y0: NDArray[np.int64],
    y1: NDArray[np.int64],
    src: NDArray[np.int64],
    d2: NDArray[np.float64],
    r2: float,
    gain: NDArray[np.float64],
    sector: NDArray[np.bool_],
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.bool_]]:
    """:func:`crsaet.prediction.kernels.disc_fields` in numpy, one box at a time, on scratch
    maps of the whole batch (for small batches only: ``KERNEL_MIN_CELLS``)."""
    m = ny * nx
    best = np.full(n * m, np.inf)
    which = np.full(n * m, -1, dtype=np.int64)
    g = np.zeros(n * m)
    sec = np.zeros(n * m, dtype=bool)
    for k in range(uav.size):
        ys, xs = np.mgrid[y0[k] : y1[k] + 1, x0[k] : x1[k] + 1]
        f = (ys * nx + xs).ravel() + int(uav[k]) * m
        part = slice(int(src[k]), int(src[k]) + f.size)
        closer = (d2[part] <= r2) & (d2[part] < best[f])
        f = f[closer]
        best[f] = d2[part][closer]
        which[f] = k
        g[f] = gain[part][closer]
        sec[f] = sector[part][closer]
    cells = np.flatnonzero(np.isfinite(best))
    return cells, which[cells], g[cells], sec[cells]


def _cell_bound(v: NDArray[np.float64], n: int) -> NDArray[np.int64]:
    """Cell indices of box bounds, clipped to [-1, n] first (which changes no clipped box)."""
    return np.clip(v, -1, n).astype(np.int64)


def stretch(p: NDArray[np.float64], gain: NDArray[np.float64], grid: Grid) -> NDArray[np.float64]:
    """Eq. 21: ``p + gain (mean_8(p) - p)`` on the cells with a gain, clipped to [0, 1].

    Cells without gain are returned unchanged. Shapes as in ``gain`` (``(n, N_y, N_x)``);
    :func:`stretch_at` takes the gain on given cells only.
    """
    idx = np.flatnonzero(gain)
    return stretch_at(p, idx, gain.reshape(-1)[idx], grid)


def stretch_at(
    p: NDArray[np.float64], idx: NDArray[np.int64], gain_at: NDArray[np.float64], grid: Grid
) -> NDArray[np.float64]:
    """:func:`stretch` with the gain ``gain_at`` on the flat indices ``idx`` of ``p`` only.

    The cost, beyond the copy of ``p``, grows with the number of cells with a gain.
    """
    q = np.array(p, dtype=np.float64, copy=True)
    cells, values = stretched_cells(q, idx, gain_at, grid)
    q.reshape(-1)[cells] = values
    return q


def stretched_cells(
    p: NDArray[np.float64], idx: NDArray[np.int64], gain_at: NDArray[np.float64], grid: Grid
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The cells that Eq. 21 changes (those of ``idx`` with a gain) and their new values."""
    keep = gain_at != 0.0
    if not keep.all():
        idx, gain_at = idx[keep], gain_at[keep]
    pm = np.asarray(p, dtype=np.float64).reshape(-1)[idx]
    mean = neighbour_mean_at(p, idx, grid)
    return idx, np.clip(pm + gain_at * (mean - pm), 0.0, 1.0)


@contextmanager
def stretched_in_place(
    p: NDArray[np.float64], idx: NDArray[np.int64], gain_at: NDArray[np.float64], grid: Grid
) -> Iterator[None]:
    """Within the block the maps ``p`` (writeable, C-contiguous) hold Eq. 21's values at
    ``idx`` (gains ``gain_at``); after it, the values they held before.

    The stretched values are those of :func:`stretched_cells`, bit for bit: computed by
    :func:`crsaet.prediction.kernels.stretch_swap` on batches that take the kernels (whole
    maps split over the threads, :mod:`crsaet.parallel`), else by numpy.
    """
    if not (p.flags.writeable and p.flags.c_contiguous):
        raise ValueError("the maps are changed in place: give a writeable C-contiguous batch")
    flat = p.reshape(-1)
    if not compiled_pays(flat.size):
        cells, values = stretched_cells(p, idx, gain_at, grid)
        saved = flat[cells]
        flat[cells] = values
        try:
            yield
        finally:
            flat[cells] = saved
        return
    from crsaet.prediction import kernels  # numba, on first use

    ny, nx = grid.shape
    held = np.empty(idx.size)
    gain = np.ascontiguousarray(gain_at, dtype=np.float64)
    spans = parallel.cell_spans(idx, p.shape[0], ny * nx)

    def swap(compute: bool) -> None:
        def cells(a: int, b: int) -> None:  # whole maps: a cell reads its own map only
            kernels.stretch_swap(flat, idx[a:b], gain[a:b], ny, nx, held[a:b], compute)

        parallel.run(cells, spans)

    swap(True)
    try:
        yield
    finally:
        swap(False)


class DirectionalPredictor:
    """DG-Prediction on every active UAV's map with its own tracks."""

    name = "directional"

    def __init__(self, config: PredictionConfig, scenario: Scenario) -> None:
        self.config = config
        self.scenario = scenario
        self.grid = scenario.grid
        self.influence_radius = float(
            config.influence_radius
            if config.influence_radius is not None
            else scenario.prior.spread
        )
        self.substeps = euler_substeps(
            config, max_degree(self.grid, config.connectivity, config.sigma_s)
        )

    def fields(self, tracks: Tracks, rows: NDArray[np.int64]) -> DirectionalFields:
        """The stretching and heading fields of UAVs ``rows``."""
        c = self.config
        return directional_fields(
            self.grid,
            tracks.position[rows],
            tracks.heading[rows],
            tracks.speed[rows],
            tracks.valid[rows],
            self.influence_radius,
            c.sigma_theta,
            c.w_o,
            c.lambda_d,
            self.scenario.step_seconds,
        )

    def predict(
        self, prob: NDArray[np.float64], knowledge: Knowledge, tracks: Tracks
    ) -> NDArray[np.float64]:
        rows = np.flatnonzero(np.asarray(knowledge.active, dtype=bool))
        c = self.config
        f = self.fields(tracks, rows)

        def step(p: NDArray[np.float64]) -> NDArray[np.float64]:
            maps = p.reshape(rows.size, *self.grid.shape)
            heading = f.heading_field
            if not (maps.flags.writeable and maps.flags.c_contiguous):
                q = stretch_at(maps, f.cells, f.gain_at, self.grid)
                return diffuse_substeps(q, self.grid, c, self.substeps, heading=heading)
            # Stretch in place on the few cells with a gain, diffuse (which writes a new
            # array), then restore those cells: the same values as diffusing a stretched
            # copy, without copying n x M values.
            with stretched_in_place(maps, f.cells, f.gain_at, self.grid):
                return diffuse_substeps(maps, self.grid, c, self.substeps, heading=heading)

        return map_active_rows(prob, knowledge.active, step)
