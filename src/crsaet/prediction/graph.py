"""The grid graph of the search area and one step of graph diffusion (SPEC §5, Eq. 22-30).

Every cell is a node; edges join the 8 (or 4) neighbouring cells and carry the Gaussian
weight ``w_mn = exp(-|g_m - g_n|^2 / (2 sigma_s^2))`` (Eq. 24). The standard Laplacian is
``L = D - A``; one forward-Euler step of the heat equation is ``p <- (I - gamma dt L) p``
(Eq. 26).

Directional diffusion (Eq. 27-30) weights the flow from cell ``n`` into cell ``m`` by the
kernel ``kappa = exp(-wrap(theta - phi)^2 / (2 sigma_theta^2))`` with
``theta = angle(g_m - g_n)``, the direction of that flow (SPEC §5 orientation Decision), so
that probability moves *along* the heading ``phi``. Two discretisations are offered
(:class:`DiffusionForm`):

* ``row-sum`` (the paper's ``L~ = D~ - A~`` with ``D~`` the row sums of ``A~``): each cell
  gathers from its upwind neighbours, ``p_m <- p_m + gamma dt sum_n w~_mn (p_n - p_m)``,
  with the kernel evaluated at the receiving cell's heading. Every new value is a convex
  combination of old values (so [0, 1] is kept without clipping and a constant map is a
  fixed point); mass is conserved exactly when one heading holds everywhere on an interior
  blob (the 8 flow directions are symmetric, so in- and out-degrees agree), but not where
  the heading field changes.
* ``flux`` (conservative): the mass ``gamma dt w~_nm p_n`` that leaves ``n`` towards ``m``
  is exactly the mass that arrives at ``m`` (kernel at the sending cell's heading); the
  Laplacian uses out-degrees (column sums). Mass is conserved for every heading field, but
  values may exceed 1 where flows converge (callers clip) and a constant map is no longer a
  fixed point where the heading field changes.

Both forms are implemented as a 3 x 3 stencil (a numba kernel, the default, and its
bit-exact numpy reference, :mod:`crsaet.prediction.stencil`) and as a ``scipy.sparse``
matrix (the reference of the discretisation used in the tests); see ``benchmarks/``.

Example:
    >>> g = Grid(size=(600.0, 600.0), cells=(10, 10))
    >>> p = np.zeros(g.shape); p[5, 5] = 1.0
    >>> q = diffuse(p, g, gamma=0.1)
    >>> round(float(q.sum()), 12), bool(q[5, 5] < 1.0)
    (1.0, True)
    >>> east = diffuse(p, g, gamma=0.1, heading=0.0)
    >>> bool(east[5, 6] > east[5, 4])
    True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from crsaet import parallel
from crsaet.config import DiffusionForm
from crsaet.errors import MethodError
from crsaet.geometry.angles import wrap
from crsaet.geometry.grid import Grid
from crsaet.prediction import stencil
from crsaet.prediction.stencil import (
    degree_map,
    slices,
    uniform_stencil,
)
from crsaet.prediction.stencil import (
    uniform_stencil_reference as reference_stencil,
)

Connectivity = Literal[4, 8]

_OFFSETS_4: tuple[tuple[int, int], ...] = ((1, 0), (0, 1), (-1, 0), (0, -1))
_OFFSETS_8: tuple[tuple[int, int], ...] = (
    (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1),
)  # fmt: skip


class DiffusionMethod(StrEnum):
    """Implementation of :func:`diffuse`."""

    STENCIL = "stencil"
    """The 3 x 3 stencil, the default: by numba kernels (:mod:`crsaet.prediction.stencil`,
    :mod:`crsaet.prediction.kernels`) on batches of at least ``KERNEL_MIN_CELLS`` cells, by
    their references on smaller ones."""
    NUMPY = "numpy"
    """The same stencil by ``scipy.ndimage`` and numpy: the kernels' bit-exact reference."""
    SPARSE = "sparse"
    """A ``scipy.sparse`` Laplacian: the reference of the discretisation (equal to rounding)."""


@dataclass(frozen=True)
class HeadingField:
    """A heading field given on the directional cells only (isotropic everywhere else).

    Equivalent to the dense per-cell array of :func:`diffuse` with NaN outside ``cells``, and
    what lets DG-Prediction on large grids avoid building and scanning dense fields.
    """

    cells: NDArray[np.int64]
    """Sorted flat indices into the batch of maps ``(B * N_y * N_x)``."""
    values: NDArray[np.float64]
    """Finite headings [rad] at ``cells``."""
    index: NDArray[np.int64] | None = None
    """Optional: ``values`` is ``table[index]`` (the few headings of the tracks the cells
    take theirs from), so the kernel is evaluated per distinct entry of ``table``."""
    table: NDArray[np.float64] | None = None

    def dense(self, shape: tuple[int, ...]) -> NDArray[np.float64]:
        """The field as a dense array of ``shape`` (NaN outside ``cells``)."""
        out = np.full(int(np.prod(shape)), np.nan)
        out[self.cells] = self.values
        return out.reshape(shape)


# --------------------------------------------------------------------------- the graph
def offsets(connectivity: int = 8) -> NDArray[np.int64]:
    """Cell offsets ``(o_x, o_y)`` of a node's neighbours, shape ``(K, 2)``, K = 4 or 8.

    An edge from cell ``n`` to cell ``m = n + o`` points along ``angle(o)``.
    """
    if connectivity == 8:
        return np.array(_OFFSETS_8, dtype=np.int64)
    if connectivity == 4:
        return np.array(_OFFSETS_4, dtype=np.int64)
    raise MethodError(f"connectivity must be 4 or 8, got {connectivity}")


def edge_weights(grid: Grid, connectivity: int = 8, sigma_s: float = 100.0) -> NDArray[np.float64]:
    """Gaussian weight ``exp(-d^2 / (2 sigma_s^2))`` of each offset of :func:`offsets` (Eq. 24).

    Args:
        grid: the grid (cell size sets the edge lengths d [m]).
        connectivity: 4 or 8.
        sigma_s: spatial scale [m].

    Returns:
        ``(K,)`` weights, in the order of :func:`offsets`.
    """
    o = offsets(connectivity)
    d2 = (o[:, 0] * grid.dx) ** 2 + (o[:, 1] * grid.dy) ** 2
    return np.exp(-d2 / (2.0 * sigma_s * sigma_s))


def edge_angles(grid: Grid, connectivity: int = 8) -> NDArray[np.float64]:
    """Direction [rad] of each offset of :func:`offsets`, ``angle(g_m - g_n)`` for ``m = n + o``."""
    o = offsets(connectivity)
    return np.arctan2(o[:, 1] * grid.dy, o[:, 0] * grid.dx)


def max_degree(grid: Grid, connectivity: int = 8, sigma_s: float = 100.0) -> float:
    """Largest weighted degree of the (isotropic) grid graph: the sum of the edge weights.

    The directional kernel is at most 1, so this bounds every directional degree too.
    """
    return float(edge_weights(grid, connectivity, sigma_s).sum())


def kernel(theta: ArrayLike, phi: ArrayLike, sigma_theta: ArrayLike) -> NDArray[np.float64]:
    """Directional kernel ``exp(-wrap(theta - phi)^2 / (2 sigma_theta^2))`` (Eq. 28).

    Example:
        >>> float(kernel(0.0, 0.0, np.pi / 6))
        1.0
        >>> bool(kernel(np.pi, 0.0, np.pi / 6) < 1e-7)
        True
    """
    d = wrap(np.asarray(theta, dtype=np.float64) - np.asarray(phi, dtype=np.float64))
    s = np.asarray(sigma_theta, dtype=np.float64)
    return np.asarray(np.exp(-(d * d) / (2.0 * s * s)), dtype=np.float64)


def adjacency(grid: Grid, connectivity: int = 8, sigma_s: float = 100.0) -> sp.csr_array:
    """Weighted adjacency ``A`` (``(M, M)``, symmetric, Gaussian weights; Eq. 23-24)."""
    return _directed_adjacency(
        grid, None, math.pi / 6, connectivity, sigma_s, DiffusionForm.ROW_SUM
    )


def laplacian(grid: Grid, connectivity: int = 8, sigma_s: float = 100.0) -> sp.csr_array:
    """Standard graph Laplacian ``L = D - A`` of the weighted grid graph, ``(M, M)``.

    Example:
        >>> g = Grid(size=(300.0, 300.0), cells=(5, 5))
        >>> lap = laplacian(g)
        >>> bool(np.allclose(lap @ np.ones(25), 0.0)), bool(abs(lap - lap.T).max() < 1e-15)
        (True, True)
    """
    a = adjacency(grid, connectivity, sigma_s)
    deg = np.asarray(a.sum(axis=1)).ravel()
    return sp.csr_array(sp.diags_array(deg) - a)


def directional_laplacian(
    grid: Grid,
    heading: ArrayLike | None,
    sigma_theta: ArrayLike = math.pi / 6,
    connectivity: int = 8,
    sigma_s: float = 100.0,
    form: DiffusionForm | str = DiffusionForm.ROW_SUM,
) -> sp.csr_array:
    """Kernel-weighted Laplacian ``L~`` (Eq. 29) as a sparse ``(M, M)`` matrix.

    Args:
        grid: the grid.
        heading: None (isotropic), a scalar [rad], or a flat per-cell array ``(M,)``
            (NaN = isotropic at that cell).
        sigma_theta: kernel width [rad] (scalar or per-cell ``(M,)``).
        connectivity: 4 or 8.
        sigma_s: spatial scale [m].
        form: ``row-sum`` (``D~`` = row sums, kernel at the receiving cell) or ``flux``
            (``D~`` = column sums, kernel at the sending cell).

    Returns:
        ``L~`` such that one diffusion step is ``p - gamma dt L~ p``.
    """
    form = DiffusionForm(form)
    a = _directed_adjacency(grid, heading, sigma_theta, connectivity, sigma_s, form)
    axis = 1 if form is DiffusionForm.ROW_SUM else 0
    deg = np.asarray(a.sum(axis=axis)).ravel()
    return sp.csr_array(sp.diags_array(deg) - a)


def _directed_adjacency(
    grid: Grid,
    heading: ArrayLike | None,
    sigma_theta: ArrayLike,
    connectivity: int,
    sigma_s: float,
    form: DiffusionForm,
) -> sp.csr_array:
    """``A~[m, n] = w_mn kappa(angle(g_m - g_n), phi)``, phi of m (row-sum) or n (flux)."""
    o = offsets(connectivity)
    w = edge_weights(grid, connectivity, sigma_s)
    ang = edge_angles(grid, connectivity)
    nx, ny = grid.nx, grid.ny
    gx, gy = np.meshgrid(np.arange(nx), np.arange(ny))
    n_x, n_y = gx.ravel(), gy.ravel()
    phi = (
        None
        if heading is None
        else np.broadcast_to(np.asarray(heading, dtype=np.float64), (grid.n_cells,))
    )
    sig = np.broadcast_to(np.asarray(sigma_theta, dtype=np.float64), (grid.n_cells,))
    rows, cols, vals = [], [], []
    for k in range(o.shape[0]):
        # edge from source n to destination m = n + o
        mx, my = n_x + o[k, 0], n_y + o[k, 1]
        ok = (mx >= 0) & (mx < nx) & (my >= 0) & (my < ny)
        src = n_y[ok] * nx + n_x[ok]
        dst = my[ok] * nx + mx[ok]
        val = np.full(src.shape, w[k])
        if phi is not None:
            at = dst if form is DiffusionForm.ROW_SUM else src
            ph = phi[at]
            kap = kernel(ang[k], ph, sig[at])
            val = val * np.where(np.isnan(ph), 1.0, kap)
        rows.append(dst)
        cols.append(src)
        vals.append(val)
    m = grid.n_cells
    return sp.csr_array(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(m, m)
    )


# --------------------------------------------------------------------------- diffusion
def diffuse(
    p: ArrayLike,
    grid: Grid,
    gamma: float,
    heading: ArrayLike | HeadingField | None = None,
    sigma_theta: ArrayLike = math.pi / 6,
    connectivity: int = 8,
    sigma_s: float = 100.0,
    dt: float = 1.0,
    form: DiffusionForm | str = DiffusionForm.ROW_SUM,
    method: DiffusionMethod | str = DiffusionMethod.STENCIL,
) -> NDArray[np.float64]:
    """One forward-Euler step ``p <- (I - gamma dt L~) p`` of (directional) graph diffusion.

    Args:
        p: map(s) of shape ``(N_y, N_x)`` or ``(M,)``, optionally with leading batch axes
            (``(..., N_y, N_x)`` or ``(..., M)``).
        grid: the grid.
        gamma: diffusion coefficient gamma (>= 0).
        heading: None (isotropic, Eq. 26), a scalar heading phi [rad] for every cell, or a
            per-cell array of ``p``'s shape, NaN where the cell diffuses isotropically, or
            the same field as a :class:`HeadingField` (over the batch ``(B, N_y, N_x)``).
        sigma_theta: kernel width [rad]; a scalar or an array of ``p``'s shape.
        connectivity: 4 or 8.
        sigma_s: spatial scale of the edge weights [m].
        dt: Euler time step.
        form: ``row-sum`` or ``flux`` (module docstring).
        method: ``stencil`` (numba kernel), ``numpy`` (its reference, equal bit for bit) or
            ``sparse`` (scipy.sparse matrix, equal to rounding).

    Returns:
        The diffused map(s), same shape as ``p``. Not clipped: the ``row-sum`` form keeps
        [0, 1] by construction, the ``flux`` form may exceed 1 where flows converge.

    Raises:
        MethodError: when ``gamma dt`` times the largest weighted degree is >= 1 (forward
            Euler would be unstable and could produce negative values).
    """
    form = DiffusionForm(form)
    method = DiffusionMethod(method)
    arr = np.asarray(p, dtype=np.float64)
    shape = arr.shape
    b3 = _as_batch(arr, grid, "p")
    phi: float | NDArray[np.float64] | HeadingField | None = None
    sig: float | NDArray[np.float64]
    if isinstance(heading, HeadingField):
        if heading.cells.size and not 0 <= int(heading.cells[-1]) < b3.size:
            raise ValueError(f"heading field cells outside the {b3.shape} batch of maps")
        phi = heading
    elif heading is not None:
        h = np.asarray(heading, dtype=np.float64)
        phi = float(h) if h.ndim == 0 else _as_batch(np.broadcast_to(h, shape), grid, "heading")
    s = np.asarray(sigma_theta, dtype=np.float64)
    sig = float(s) if s.ndim == 0 else _as_batch(np.broadcast_to(s, shape), grid, "sigma_theta")
    if gamma < 0.0 or dt <= 0.0:
        raise MethodError(f"diffusion needs gamma >= 0 and dt > 0, got gamma={gamma}, dt={dt}")
    if method is DiffusionMethod.SPARSE:
        if isinstance(phi, HeadingField):
            phi = phi.dense(b3.shape)
        out = _diffuse_sparse(b3, grid, gamma * dt, phi, sig, connectivity, sigma_s, form)
    else:
        compiled = method is DiffusionMethod.STENCIL and stencil.compiled_pays(b3.size)
        out = _diffuse_stencil(
            b3, grid, gamma * dt, phi, sig, connectivity, sigma_s, form, compiled
        )
    return out.reshape(shape)


def check_stability(c: float, degree: float) -> None:
    """Raise :class:`MethodError` unless ``c * degree < 1`` (c = gamma dt)."""
    if c * degree >= 1.0:
        raise MethodError(
            f"forward-Euler diffusion is unstable: gamma*dt*max weighted degree = "
            f"{c:.4g}*{degree:.4g} = {c * degree:.3f} >= 1; lower gamma or dt, or raise "
            "the number of substeps"
        )


def _as_batch(a: NDArray[np.float64], grid: Grid, what: str) -> NDArray[np.float64]:
    """View ``(..., N_y, N_x)`` or ``(..., M)`` as ``(B, N_y, N_x)``."""
    ny, nx = grid.shape
    if a.ndim >= 2 and a.shape[-2:] == (ny, nx):
        return a.reshape(-1, ny, nx)
    if a.ndim >= 1 and a.shape[-1] == grid.n_cells:
        return a.reshape(-1, ny, nx)
    raise ValueError(
        f"{what} has shape {a.shape}; expected (..., {ny}, {nx}) or (..., {grid.n_cells})"
    )


def _diffuse_stencil(
    p: NDArray[np.float64],
    grid: Grid,
    c: float,
    phi: float | NDArray[np.float64] | HeadingField | None,
    sig: float | NDArray[np.float64],
    connectivity: int,
    sigma_s: float,
    form: DiffusionForm,
    compiled: bool,
) -> NDArray[np.float64]:
    """Uniform-weight stencil for the whole map, plus a correction on directional cells.

    With one weight per offset (isotropic, or a single heading everywhere) the step is a
    3 x 3 correlation. With a heading field, the isotropic step is taken everywhere and the
    difference ``w_o (kappa_o - 1)`` is applied on the cells with a finite heading only,
    gathered into compact arrays, so the cost of the kernel grows with the number of
    directional cells rather than with M. ``compiled``: the numba kernels, else their numpy
    references (the same values).
    """
    uniform = uniform_stencil if compiled else reference_stencil
    o = offsets(connectivity)
    w = edge_weights(grid, connectivity, sigma_s)
    ang = edge_angles(grid, connectivity)
    field = phi is not None and not isinstance(phi, float)
    if phi is None or not isinstance(phi, float) or not math.isfinite(phi):
        wk = w
    elif isinstance(sig, float):
        wk = w * kernel(ang, phi, sig)
    else:  # one heading, per-cell widths: a field of identical headings
        phi = np.full(p.shape, phi)
        field, wk = True, w
    out = uniform(p, c, o, wk, form)
    if not field:
        check_stability(c, float(wk.sum()))
        return out
    assert phi is not None and not isinstance(phi, float)
    _, ny, nx = p.shape
    lookup: tuple[NDArray[np.int64], NDArray[np.float64]] | None = None
    if isinstance(phi, HeadingField):
        idx, phi_at = phi.cells, phi.values
        if phi.index is not None and phi.table is not None:
            lookup = (phi.index, phi.table)
    else:
        idx = np.flatnonzero(np.isfinite(phi))
        phi_at = phi.ravel()[idx]
    degree = float(degree_map(ny, nx, o, w).max()) if idx.size < p.size else 0.0
    if idx.size:
        degree = max(
            degree,
            _directional_correction(
                p,
                out,
                idx,
                phi_at,
                sig if isinstance(sig, float) else sig.ravel()[idx],
                c,
                o,
                w,
                ang,
                form,
                compiled,
                lookup,
            ),
        )
    check_stability(c, degree)
    return out


def _directional_correction(
    p: NDArray[np.float64],
    out: NDArray[np.float64],
    idx: NDArray[np.int64],
    phi: NDArray[np.float64],
    sig: float | NDArray[np.float64],
    c: float,
    o: NDArray[np.int64],
    w: NDArray[np.float64],
    ang: NDArray[np.float64],
    form: DiffusionForm,
    compiled: bool = True,
    lookup: tuple[NDArray[np.int64], NDArray[np.float64]] | None = None,
) -> float:
    """Add ``w_o (kappa_o - 1)`` terms at the directional cells ``idx``; return their max degree.

    The kernel values are computed here (numpy's ``exp``); the sums by
    :func:`crsaet.prediction.kernels.directional_correction` when ``compiled``, else by
    numpy, one pass per offset, in the same order (the same values). ``lookup``: ``(index,
    table)`` with ``phi == table[index]`` (:attr:`HeadingField.index`).
    """
    sign = 1 if form is DiffusionForm.FLUX else -1  # flux: n -> n + o; row-sum: m <- m - o
    if isinstance(sig, float):
        # The cells of one track share its heading: the kernel is evaluated once per
        # distinct heading, and each cell reads its heading's column (the same values,
        # elementwise); the distinct headings are those of the table when there is one.
        if lookup is None:
            heads, which = np.unique(phi, return_inverse=True)
        else:
            heads, inverse = np.unique(lookup[1], return_inverse=True)
            which = inverse[lookup[0]]
        kap = kernel(ang[:, None], heads[None, :], sig)
    else:
        kap = kernel(ang[:, None], phi[None, :], sig[None, :])
        which = np.arange(idx.size)
    _, ny, nx = p.shape
    if not compiled:
        return _correction_numpy(p, out, idx, kap[:, which], sign * o, c, w, form)
    from crsaet.prediction import kernels  # numba, on first use

    pf, of = p.reshape(-1), out.reshape(-1)
    kap = np.ascontiguousarray(kap)
    which = np.ascontiguousarray(which, dtype=np.int64)
    so = np.ascontiguousarray(sign * o)
    flux = form is DiffusionForm.FLUX

    def cells(a: int, b: int) -> float:  # whole maps: every term a cell adds stays in its map
        return float(
            kernels.directional_correction(
                pf, of, idx[a:b], kap, which[a:b], ny, nx, so, w, float(c), flux
            )
        )

    parts = [r for r in parallel.cell_spans(idx, p.shape[0], ny * nx) if r[1] > r[0]]
    return max(parallel.run(cells, parts), default=0.0)


def _correction_numpy(
    p: NDArray[np.float64],
    out: NDArray[np.float64],
    idx: NDArray[np.int64],
    kap: NDArray[np.float64],
    o: NDArray[np.int64],
    c: float,
    w: NDArray[np.float64],
    form: DiffusionForm,
) -> float:
    """The numpy reference of the correction sums; ``o`` signed as in the kernel."""
    _, ny, nx = p.shape
    pf = p.reshape(-1)
    of = out.reshape(-1)
    x = idx % nx
    y = (idx // nx) % ny
    pm = pf[idx]
    deg = np.zeros(idx.size)
    corr = np.zeros(idx.size)
    for k in range(o.shape[0]):
        ox, oy = int(o[k, 0]), int(o[k, 1])
        ok = (x + ox >= 0) & (x + ox < nx) & (y + oy >= 0) & (y + oy < ny)
        sel = slice(None) if np.all(ok) else ok
        kp = kap[k, sel]
        other = idx[sel] + oy * nx + ox
        deg[sel] += w[k] * kp
        if form is DiffusionForm.ROW_SUM:
            corr[sel] += (c * w[k]) * (kp - 1.0) * (pf[other] - pm[sel])
        else:
            delta = (c * w[k]) * (kp - 1.0) * pm[sel]
            of[other] += delta
            corr[sel] -= delta
    of[idx] += corr
    return float(deg.max())


def _diffuse_sparse(
    p: NDArray[np.float64],
    grid: Grid,
    c: float,
    phi: float | NDArray[np.float64] | None,
    sig: float | NDArray[np.float64],
    connectivity: int,
    sigma_s: float,
    form: DiffusionForm,
) -> NDArray[np.float64]:
    b = p.shape[0]
    flat = p.reshape(b, -1)
    out = np.empty_like(flat)
    shared = phi is None or isinstance(phi, float)
    lap = None
    for i in range(b):
        if lap is None or not shared:
            ph = phi if phi is None or isinstance(phi, float) else phi[i].ravel()
            sg = sig if isinstance(sig, float) else sig[i].ravel()
            lap = directional_laplacian(grid, ph, sg, connectivity, sigma_s, form)
            check_stability(c, float(lap.diagonal().max()))
        out[i] = flat[i] - c * (lap @ flat[i])
    return out.reshape(p.shape)


# --------------------------------------------------------------------------- stencils
def neighbour_mean(p: ArrayLike, grid: Grid) -> NDArray[np.float64]:
    """Mean of the (up to) 8 neighbours of every cell, borders over existing neighbours.

    This is ``1/|N(m)| sum_{n in N(m)} p_n`` of Eq. 21. Accepts the shapes of :func:`diffuse`.
    """
    arr = np.asarray(p, dtype=np.float64)
    b3 = _as_batch(arr, grid, "p")
    _, ny, nx = b3.shape
    ring = np.ones((1, 3, 3))
    ring[0, 1, 1] = 0.0
    total = ndimage.correlate(b3, ring, mode="constant", cval=0.0)
    total /= _neighbour_count(ny, nx)
    return total.reshape(arr.shape)


def neighbour_mean_at(
    p: NDArray[np.float64], idx: NDArray[np.int64], grid: Grid
) -> NDArray[np.float64]:
    """:func:`neighbour_mean` at the flat indices ``idx`` of ``p`` (``(B, N_y, N_x)``) only.

    Sums the existing neighbours in the order of ``_OFFSETS_8``: by a numba kernel on batches
    of at least ``KERNEL_MIN_CELLS`` cells, else one numpy pass per offset (the same values).
    """
    ny, nx = grid.shape
    pf = np.ascontiguousarray(p, dtype=np.float64).reshape(-1)
    idx = np.asarray(idx, dtype=np.int64)
    if stencil.compiled_pays(pf.size):
        from crsaet.prediction import kernels  # numba, on first use

        out = np.empty(idx.size)

        def cells(a: int, b: int) -> None:
            kernels.neighbour_mean_at(pf, idx[a:b], ny, nx, out[a:b])

        parallel.run(cells, parallel.cell_spans(idx, pf.size // (ny * nx), ny * nx))
        return out
    x = idx % nx
    y = (idx // nx) % ny
    total = np.zeros(idx.size)
    count = np.zeros(idx.size)
    for ox, oy in _OFFSETS_8:
        ok = (x + ox >= 0) & (x + ox < nx) & (y + oy >= 0) & (y + oy < ny)
        nb = np.where(ok, idx + oy * nx + ox, idx)
        total += np.where(ok, pf[nb], 0.0)
        count += ok
    return total / np.maximum(count, 1.0)


def _neighbour_count(ny: int, nx: int) -> NDArray[np.float64]:
    count = np.zeros((ny, nx))
    for ox, oy in _OFFSETS_8:
        dst, _ = slices(ox, oy, ny, nx)
        count[dst] += 1.0
    return np.maximum(count, 1.0)
