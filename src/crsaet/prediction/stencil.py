"""The 3 x 3 uniform-weight step of graph diffusion: a numba kernel and its numpy reference.

One forward-Euler step with one weight per offset is ``p + c (sum_o wk_o p[m - o] - D p)``
(``D`` the in- or out-degree map). The reference, :func:`uniform_stencil_reference`, is a
``scipy.ndimage.correlate`` of the 3 x 3 weights followed by three whole-array passes. The
kernel, :func:`uniform_stencil`, does the same floating-point operations in the same order
for every cell, in one pass over the maps:

* the correlation sums, from 0.0, the products ``w p`` of the 3 x 3 weights in C order
  (source rows y-1, y, y+1; columns x-1, x, x+1), skipping the weights with
  ``|w| <= DBL_EPSILON`` as ``ndimage`` does, and adding nothing for a source outside the
  grid (``ndimage`` adds ``w * 0.0``, which leaves the sum as it is);
* then ``s -= D p``, ``s *= c``, ``s += p``.

No reassociation or fused multiply-add is allowed (numba's default, no ``fastmath``), so the
two are equal bit for bit (``tests/prediction/test_pred_stencil.py`` checks it). The kernel is
compiled on first use and cached on disk (``cache=True``); ``benchmarks/`` report the compile
time of a first call apart. ``diffuse`` uses it for batches of at least
:data:`KERNEL_MIN_CELLS` cells (``method="stencil"``, the default), the reference otherwise
and with ``method="numpy"``.

**What differs from the background.** A cell's new value depends only on the 3 x 3 source
values around it, its degree, ``c`` and the weights. The kernel walks each map in tiles of
:data:`TILE` x :data:`TILE` cells (the border rows and columns apart, :func:`tile_edges`); a
tile away from the grid border (every tap of every cell
inside the grid) whose cells share one degree and whose sources (the tile and a one-cell
halo) all hold the same 64 bits ``v`` gets, in every cell, the value the per-cell arithmetic
gives for ``v``: it is computed once, by the same operations in the same order (sum from 0.0
of ``w_t v`` tap by tap, ``- D v``, ``* c``, ``+ v``), and filled. Every other tile is computed
cell by cell. So a map that equals its uniform background (1/2) except near targets and swept
ground costs one read of the background and one write, and the arithmetic only where it
differs, with the same bits.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from crsaet import parallel
from crsaet.config import DiffusionForm
from crsaet.prediction import buffers

KERNEL_MIN_CELLS = 0
"""Batches of fewer cells (maps x cells) take the numpy references of the kernels (the
stencil, the directional correction, the neighbour mean, the nearest peak of the DG fields);
both give the same values, so the choice changes no result. 0: the kernels on every batch
(the engine and the planner import numba anyway, so a small grid pays only the kernels'
loading; scenario 1's median step is about 2 ms cheaper with them, docs/performance.md);
the tests raise it to run the references."""


def compiled_pays(cells: int) -> bool:
    """Whether a batch of ``cells`` cells (maps x cells) takes the numba kernels."""
    return cells >= KERNEL_MIN_CELLS


DBL_EPSILON = float(np.finfo(np.float64).eps)
"""``ndimage.correlate`` drops the weights whose magnitude is at most this."""


def stencil_weights(o: NDArray[np.int64], wk: NDArray[np.float64]) -> NDArray[np.float64]:
    """The 3 x 3 correlation weights: ``kern[1 - o_y, 1 - o_x] = wk_o`` (the source is m - o)."""
    kern = np.zeros((3, 3))
    for k in range(o.shape[0]):
        kern[1 - o[k, 1], 1 - o[k, 0]] = wk[k]
    return kern


def degree_map(
    ny: int, nx: int, o: NDArray[np.int64], wk: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``sum_o wk_o [m - o inside the grid]`` for every cell m, ``(N_y, N_x)``, read-only."""
    return _degree_map_cached(ny, nx, tuple(map(tuple, o.tolist())), tuple(wk.tolist()))


@functools.lru_cache(maxsize=16)
def _degree_map_cached(
    ny: int, nx: int, o: tuple[tuple[int, int], ...], wk: tuple[float, ...]
) -> NDArray[np.float64]:
    deg = np.zeros((ny, nx))
    for (ox, oy), w in zip(o, wk, strict=True):
        dst, _ = slices(int(ox), int(oy), ny, nx)
        deg[dst] += w
    deg.setflags(write=False)
    return deg


def slices(ox: int, oy: int, ny: int, nx: int) -> tuple[tuple[slice, slice], tuple[slice, slice]]:
    """(destination, source) slices of the last two axes for edges ``n -> m = n + o``."""
    dy = slice(max(oy, 0), ny + min(oy, 0))
    sy = slice(max(-oy, 0), ny + min(-oy, 0))
    dx = slice(max(ox, 0), nx + min(ox, 0))
    sx = slice(max(-ox, 0), nx + min(-ox, 0))
    return (dy, dx), (sy, sx)


def _degree(
    p: NDArray[np.float64], o: NDArray[np.int64], wk: NDArray[np.float64], form: DiffusionForm
) -> NDArray[np.float64]:
    _, ny, nx = p.shape
    # row-sum: in-degree (sources m - o inside the grid); flux: out-degree (n + o inside)
    return degree_map(ny, nx, o if form is DiffusionForm.ROW_SUM else -o, wk)


def uniform_stencil_reference(
    p: NDArray[np.float64],
    c: float,
    o: NDArray[np.int64],
    wk: NDArray[np.float64],
    form: DiffusionForm,
) -> NDArray[np.float64]:
    """``p + c (sum_o wk_o p[m - o] - D p)`` on ``(B, N_y, N_x)`` maps, in numpy and scipy."""
    s = ndimage.correlate(p, stencil_weights(o, wk)[None], mode="constant", cval=0.0)
    s -= _degree(p, o, wk, form) * p
    s *= c
    s += p
    return s


TILE = (8, 64)
"""Rows and columns of the kernel's tiles (module docstring): small enough that the ground a
few targets and UAVs touch covers few tiles, large enough that the halo (the tile's border
of one cell, read twice) and the per-tile test cost little. On 50 maps of 1000 x 1000 cells
8 x 64 and 16 x 16 are the fastest shapes measured; 32 x 32 takes about twice as long (more
rows streamed at once)."""


def uniform_stencil(
    p: NDArray[np.float64],
    c: float,
    o: NDArray[np.int64],
    wk: NDArray[np.float64],
    form: DiffusionForm,
    tile: tuple[int, int] = TILE,
) -> NDArray[np.float64]:
    """:func:`uniform_stencil_reference` by the numba kernel: the same values, one pass.

    ``tile`` is the (rows, columns) shape of the tiles on which a uniform neighbourhood is
    filled rather than computed cell by cell (module docstring); every shape gives the same
    values.
    """
    if min(tile) < 1:
        raise ValueError(f"tile sides must be >= 1, got {tile}")
    kern = stencil_weights(o, wk)
    present = np.abs(kern) > DBL_EPSILON  # ndimage skips the other weights
    src = np.ascontiguousarray(p, dtype=np.float64)
    out = buffers.empty(src.shape)  # the kernel writes every cell
    deg = np.ascontiguousarray(_degree(src, o, wk, form))
    _, ny, nx = src.shape
    ey, ex = tile_edges(ny, int(tile[0])), tile_edges(nx, int(tile[1]))
    bits = src.view(np.uint64)  # the same memory, compared bit for bit
    run_kernel, w, on = _kernel(), kern.ravel(), present.ravel()

    def maps(a: int, b: int) -> None:  # each map from its own sources: any split, same bits
        run_kernel(src[a:b], bits[a:b], w, on, deg, float(c), ey, ex, out[a:b])

    parallel.run(maps, parallel.spans(src.shape[0], ny * nx))
    return out


def tile_edges(n: int, tile: int, band: int = 1) -> NDArray[np.int64]:
    """Tile boundaries along an axis of ``n`` cells: a band of ``band`` cells at each end
    (the border cells alone for the stencil), tiles of ``tile`` cells between.

    Example:
        >>> tile_edges(10, 4).tolist()
        [0, 1, 5, 9, 10]
        >>> tile_edges(12, 4, band=2).tolist()
        [0, 2, 6, 10, 12]
    """
    inner = range(band, n - band, tile) if n > 2 * band else range(0)
    return np.array(sorted({0, n, *inner, max(n - band, 0)}), dtype=np.int64)


@functools.cache
def _kernel() -> Callable[..., Any]:
    """The compiled kernel (numba is imported, and the kernel loaded or compiled, on first use)."""
    from crsaet.prediction import kernels

    return kernels.stencil
