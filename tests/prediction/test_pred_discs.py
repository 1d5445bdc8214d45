"""The compiled disc work of DG-Prediction (fields, directional correction, neighbour mean)
equals numpy implementations bit for bit.

The ``*_reference`` functions below are the numpy implementations the kernels replaced, kept
as they were: one box of numpy calls per track for the fields, one pass per offset for the
neighbour mean. The correction's numpy reference is ``diffuse(method="numpy")``'s.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from crsaet.config import DiffusionForm
from crsaet.geometry.angles import wrap
from crsaet.geometry.grid import Grid
from crsaet.prediction import graph, stencil
from crsaet.prediction.directional import directional_fields
from crsaet.prediction.graph import edge_angles, edge_weights, offsets

OFFSETS_8 = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))


def fields_reference(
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
) -> tuple[np.ndarray, ...]:
    """The per-track implementation of the fields (scratch maps, one box at a time)."""
    n = position.shape[0]
    ny, nx = grid.shape
    m_cells = ny * nx
    head = np.full((ny, nx), np.nan)
    gain = np.zeros((ny, nx))
    sector = np.zeros((ny, nx), dtype=bool)
    best = np.full((ny, nx), np.inf)
    r = float(influence_radius)
    half = 3.0 * sigma_theta
    parts: list[tuple[NDArray[np.int64], ...]] = []
    for i in range(n):
        boxes: list[tuple[slice, slice]] = []
        for j in np.flatnonzero(valid[i]).tolist():
            px, py = position[i, j]
            if not (np.isfinite(px) and np.isfinite(py)):
                continue
            x0 = max(int(np.floor((px - r) / grid.dx - 0.5)), 0)
            x1 = min(int(np.ceil((px + r) / grid.dx - 0.5)), nx - 1)
            y0 = max(int(np.floor((py - r) / grid.dy - 0.5)), 0)
            y1 = min(int(np.ceil((py + r) / grid.dy - 0.5)), ny - 1)
            if x1 < x0 or y1 < y0:
                continue
            ddx = (np.arange(x0, x1 + 1) + 0.5) * grid.dx - px
            ddy = (np.arange(y0, y1 + 1) + 0.5) * grid.dy - py
            d2 = ddx[None, :] ** 2 + ddy[:, None] ** 2
            box = (slice(y0, y1 + 1), slice(x0, x1 + 1))
            closer = (d2 <= r * r) & (d2 < best[box])
            if not closer.any():
                continue
            phi = float(heading[i, j])
            theta = np.arctan2(
                np.broadcast_to(ddy[:, None], d2.shape), np.broadcast_to(ddx[None, :], d2.shape)
            )
            insec = (np.abs(wrap(theta - phi)) <= half) | (d2 == 0.0)
            vbar = float(speed[i, j]) * step_seconds / grid.dx  # [cells / step]
            g = np.minimum(lambda_d * np.where(insec, w_o * vbar, vbar), 1.0)
            best[box] = np.where(closer, d2, best[box])
            head[box] = np.where(closer, phi, head[box])
            gain[box] = np.where(closer, g, gain[box])
            sector[box] = np.where(closer, insec, sector[box])
            boxes.append(box)
        if not boxes:
            continue
        flat = np.arange(m_cells).reshape(ny, nx)
        cells = np.unique(np.concatenate([flat[b][np.isfinite(best[b])] for b in boxes]))
        parts.append(
            (
                cells + i * m_cells,
                head.reshape(-1)[cells],
                gain.reshape(-1)[cells],
                sector.reshape(-1)[cells],
            )
        )
        for b in boxes:  # reset the scratch maps for the next UAV
            best[b], head[b], gain[b], sector[b] = np.inf, np.nan, 0.0, False
    if not parts:
        return (np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros(0, bool))
    return tuple(np.concatenate(a) for a in zip(*parts, strict=True))


def neighbour_mean_reference(
    p: NDArray[np.float64], idx: NDArray[np.int64], grid: Grid
) -> NDArray[np.float64]:
    """:func:`neighbour_mean` at the flat indices ``idx`` of ``p`` (``(B, N_y, N_x)``) only."""
    ny, nx = grid.shape
    pf = np.asarray(p, dtype=np.float64).reshape(-1)
    x = idx % nx
    y = (idx // nx) % ny
    total = np.zeros(idx.size)
    count = np.zeros(idx.size)
    for ox, oy in OFFSETS_8:
        ok = (x + ox >= 0) & (x + ox < nx) & (y + oy >= 0) & (y + oy < ny)
        nb = np.where(ok, idx + oy * nx + ox, idx)
        total += np.where(ok, pf[nb], 0.0)
        count += ok
    return total / np.maximum(count, 1.0)


def random_tracks(
    rng: np.random.Generator, grid: Grid, n: int, t: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Peaks inside, on and beyond the borders, close enough for discs to overlap, some
    exactly on a cell centre, some invalid or not finite."""
    w, h = grid.nx * grid.dx, grid.ny * grid.dy
    pos = np.stack(
        [rng.uniform(-700.0, w + 700.0, (n, t)), rng.uniform(-700.0, h + 700.0, (n, t))], -1
    )
    pos[:, 1::3] = pos[:, ::3][:, : pos[:, 1::3].shape[1]] + rng.normal(
        0.0, 200.0, pos[:, 1::3].shape
    )
    pos[0, 0] = (grid.dx * 10.5, grid.dy * 7.5)  # a cell centre: d2 == 0
    pos[-1, -1, 0] = np.nan
    heading = rng.uniform(-4.0, 4.0, (n, t))
    heading[:, 2::4] = heading[:, :1]  # repeated headings (one kernel evaluation each)
    speed = rng.uniform(0.0, 20.0, (n, t))
    valid = rng.random((n, t)) < 0.8
    # two peaks of one UAV symmetric about a column of cells: equal distances there, where
    # the first track wins
    pos[1, 0] = (grid.dx * 8.5, grid.dy * 20.5)
    pos[1, 1] = (grid.dx * 12.5, grid.dy * 20.5)
    valid[1, :2] = True
    return pos, heading, speed, valid


@pytest.fixture(params=["kernels", "numpy"])
def path(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Both implementations: the numba kernels, and numpy (taken below KERNEL_MIN_CELLS)."""
    monkeypatch.setattr(stencil, "KERNEL_MIN_CELLS", 0 if request.param == "kernels" else 2**62)
    return str(request.param)


@pytest.mark.parametrize("seed", range(6))
def test_fields_equal_the_per_track_reference(seed: int, path: str) -> None:
    rng = np.random.default_rng(seed)
    grid = Grid(size=(60.0 * 90, 40.0 * 70), cells=(90, 70))
    pos, heading, speed, valid = random_tracks(rng, grid, 4, 9)
    args = (
        grid,
        pos,
        heading,
        speed,
        valid,
        float(rng.uniform(200.0, 900.0)),
        math.pi / 6,
        2.0,
        0.5,
        5.0,
    )
    f = directional_fields(*args)
    ref = fields_reference(*args)
    for got, want in zip((f.cells, f.heading_at, f.gain_at, f.sector_at), ref, strict=True):
        assert got.dtype == want.dtype
        assert np.array_equal(got, want)
    assert f.cells.size > 0


@pytest.mark.parametrize("seed", range(3))
def test_fields_of_tracks_the_uavs_share_equal_the_reference(seed: int, path: str) -> None:
    """As in a mission, the UAVs hold the same tracks (some in other slots, one with another
    speed or heading): every box reads the cells of its distinct (peak, heading, speed), and
    ties between shared boxes go to the first track in each UAV's own order."""
    rng = np.random.default_rng(10 + seed)
    grid = Grid(size=(60.0 * 80, 60.0 * 60), cells=(80, 60))
    pos, heading, speed, valid = random_tracks(rng, grid, 5, 8)
    valid[0, :6] = True
    pos[0, :4] = np.stack([rng.uniform(600.0, 4200.0, 4), rng.uniform(600.0, 3000.0, 4)], -1)
    pos[0, 4] = (grid.dx * 30.5, grid.dy * 20.5)  # symmetric about column 32: equal distances
    pos[0, 5] = (grid.dx * 34.5, grid.dy * 20.5)
    for i in range(1, 5):
        pos[i], heading[i], speed[i], valid[i] = pos[0], heading[0], speed[0], valid[0]
    pos[2] = pos[2, ::-1]  # the same tracks in the other order: the other one wins the ties
    heading[2], speed[2], valid[2] = heading[2, ::-1], speed[2, ::-1], valid[2, ::-1]
    speed[3, 1] += 1.0
    heading[4, 0] = -heading[4, 0]
    pos[3, 6], pos[4, 6] = (0.0, 0.0), (-0.0, 0.0)  # two keys, the same values
    valid[3:, 6] = True
    args = (grid, pos, heading, speed, valid, 700.0, math.pi / 6, 2.0, 0.5, 5.0)
    f = directional_fields(*args)
    ref = fields_reference(*args)
    for got, want in zip((f.cells, f.heading_at, f.gain_at, f.sector_at), ref, strict=True):
        assert got.dtype == want.dtype and np.array_equal(got, want)
    assert f.cells.size > 0 and np.all(np.diff(f.cells) > 0)
    assert np.array_equal(f.box_heading[f.box_at], f.heading_at)
    m = grid.n_cells
    tie = 20 * grid.nx + 32  # the cell centre equidistant from tracks 4 and 5
    first = {i: f.heading_at[np.searchsorted(f.cells, i * m + tie)] for i in (0, 2)}
    assert first[0] == heading[0, 4] and first[2] == heading[0, 5]


@pytest.mark.parametrize("form", list(DiffusionForm))
def test_the_heading_field_of_the_fields_diffuses_as_the_dense_heading(
    form: DiffusionForm, path: str
) -> None:
    """``DirectionalFields.heading_field`` (cells, headings and their table, tracks with a
    NaN or infinite heading dropped) against the dense heading map, bit for bit."""
    rng = np.random.default_rng(7)
    grid = Grid(size=(60.0 * 60, 60.0 * 50), cells=(60, 50))
    pos, heading, speed, valid = random_tracks(rng, grid, 3, 8)
    pos[1], heading[1], speed[1], valid[1] = pos[0], heading[0], speed[0], valid[0]
    valid[:, :3] = True
    pos[:, :3] = np.array([[20.5, 25.5], [40.5, 12.5], [9.5, 9.5]]) * (grid.dx, grid.dy)
    heading[:, 1], heading[2, 2] = np.nan, np.inf
    with np.errstate(invalid="ignore"):  # the sector of an infinite heading: NaN, outside
        f = directional_fields(grid, pos, heading, speed, valid, 600.0, math.pi / 6, 2.0, 0.5, 5.0)
    field = f.heading_field
    assert field.index is not None and field.table is not None
    assert np.array_equal(field.table[field.index], field.values)
    assert np.all(np.isfinite(field.values)) and field.cells.size < f.cells.size
    p = rng.random((3, *grid.shape))
    want = graph.diffuse(p, grid, 0.1, heading=f.heading, form=form, method="numpy")
    got = graph.diffuse(p, grid, 0.1, heading=field, form=form)
    assert np.array_equal(got, want)


def test_fields_of_no_track_and_of_peaks_far_outside(path: str) -> None:
    grid = Grid(size=(600.0, 600.0), cells=(10, 10))
    pos = np.array([[[-5000.0, 300.0], [300.0, 9000.0]]])
    args = (
        grid,
        pos,
        np.zeros((1, 2)),
        np.ones((1, 2)),
        np.ones((1, 2), bool),
        300.0,
        0.5,
        2.0,
        0.5,
        5.0,
    )
    for valid in (np.ones((1, 2), bool), np.zeros((1, 2), bool)):
        f = directional_fields(*args[:4], valid, *args[5:])
        assert f.cells.size == 0 and f.cells.dtype == np.int64 and f.sector_at.dtype == bool
        assert fields_reference(*args[:4], valid, *args[5:])[0].size == 0


@pytest.mark.parametrize("form", list(DiffusionForm))
@pytest.mark.parametrize("per_cell_sigma", [False, True])
@pytest.mark.parametrize("connectivity", [4, 8])
def test_correction_equals_the_per_offset_reference(
    form: DiffusionForm, per_cell_sigma: bool, connectivity: int, threads: int
) -> None:
    rng = np.random.default_rng(connectivity + 2 * per_cell_sigma)
    grid = Grid(size=(60.0 * 50, 60.0 * 30), cells=(50, 30))
    p = rng.random((3, *grid.shape))
    out = rng.random(p.shape)
    idx = np.flatnonzero(rng.random(p.size) < 0.3)
    idx = np.union1d(idx, [0, 49, p.size - 1])  # corners
    phi = rng.choice(rng.uniform(-4.0, 4.0, 7), idx.size)
    sig = rng.uniform(0.2, 0.8, idx.size) if per_cell_sigma else math.pi / 6
    o = offsets(connectivity)
    w = edge_weights(grid, connectivity, 100.0)
    ang = edge_angles(grid, connectivity)
    want_out = out.copy()
    want = graph._directional_correction(p, want_out, idx, phi, sig, 0.1, o, w, ang, form, False)
    for compiled in (True, False):
        got_out = out.copy()
        got = graph._directional_correction(
            p, got_out, idx, phi, sig, 0.1, o, w, ang, form, compiled
        )
        assert got == want
        assert np.array_equal(got_out, want_out)
    # the headings as a table's entries (more entries than the cells read, repeated ones)
    table = np.concatenate([np.unique(phi)[::-1], rng.uniform(-4.0, 4.0, 3), [phi[0]]])
    index = np.searchsorted(np.sort(table[:-4]), phi)
    index = table[:-4].size - 1 - index  # table[:-4] is the sorted headings reversed
    assert np.array_equal(table[index], phi)
    for compiled in (True, False):
        got_out = out.copy()
        got = graph._directional_correction(
            p, got_out, idx, phi, sig, 0.1, o, w, ang, form, compiled, (index, table)
        )
        assert got == want
        assert np.array_equal(got_out, want_out)


def test_neighbour_mean_equals_the_per_offset_reference(path: str, threads: int) -> None:
    rng = np.random.default_rng(3)
    grid = Grid(size=(60.0 * 40, 60.0 * 25), cells=(40, 25))
    p = rng.random((3, *grid.shape))
    p[0, :5] = -0.0
    idx = np.union1d(np.flatnonzero(rng.random(p.size) < 0.4), [0, p.size - 1])
    got = graph.neighbour_mean_at(p, idx, grid)
    assert np.array_equal(
        got.view(np.uint64), neighbour_mean_reference(p, idx, grid).view(np.uint64)
    )


_FIELDS = """
import math, sys
import numpy as np
from crsaet.geometry.grid import Grid
from crsaet.prediction import directional

grid = Grid(size=(60.0 * 90, 40.0 * 70), cells=(90, 70))
rng = np.random.default_rng(0)
n, t = 4, 9
pos = np.stack([rng.uniform(0.0, 5400.0, (n, t)), rng.uniform(0.0, 2800.0, (n, t))], -1)
heading, speed = rng.uniform(-4.0, 4.0, (n, t)), rng.uniform(0.0, 20.0, (n, t))
valid = rng.random((n, t)) < 0.8
args = (grid, pos, heading, speed, valid, 800.0, math.pi / 6, 2.0, 0.5, 5.0)
got = directional.directional_fields(*args)
if sys.argv[-1] == "check":
    directional.compiled_pays = lambda cells: False
    want = directional.directional_fields(*args)
    fields = lambda f: (f.cells, f.heading_at, f.gain_at)
    pairs = zip(fields(got), fields(want))
    same = [np.array_equal(a, b) for a, b in pairs]
    sys.exit(0 if all(same) else f"kernel fields differ from numpy: {same}")
"""

_FUSION = """
from crsaet.sim.kernels import fusion_kernel

fusion_kernel()  # loads (or compiles) the keys and sums kernel, with a first call
"""


def test_the_cached_kernels_of_one_process_do_not_mix(tmp_path: Path) -> None:
    """The DG fields' kernel sorts cells with argsort, fusion's kernel sorts with np.sort.
    Compiled in separate processes and both loaded from numba's cache into one, the cached
    quicksort argsort ran the other's sort and left the fields' cells unsorted. In a fresh
    cache: compile the fields alone, then fusion alone (the sweep does not predict), then
    load both in one process, in the order a predicting mission loads them (the fields,
    then fusion), and check the fields against numpy. (The kernels alone, not a mission,
    so as not to compile every other kernel of the engine in the fresh cache.)"""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}

    def run(script: str, *args: str) -> None:
        done = subprocess.run(
            [sys.executable, "-c", script, *args], capture_output=True, text=True, env=env
        )
        assert done.returncode == 0, done.stderr[-2000:]

    run(_FIELDS, "compile")
    run(_FUSION)
    fields_first = _FIELDS.replace('if sys.argv[-1] == "check":', "if False:")
    assert fields_first != _FIELDS
    run(fields_first + _FUSION + _FIELDS, "check")
