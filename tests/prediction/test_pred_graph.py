"""Invariants of the grid graph and of (directional) graph diffusion (SPEC §5)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crsaet.errors import MethodError
from crsaet.geometry.grid import Grid
from crsaet.prediction.graph import (
    adjacency,
    diffuse,
    directional_laplacian,
    edge_weights,
    laplacian,
    max_degree,
    neighbour_mean,
)

GRID = Grid(size=(2460.0, 2460.0), cells=(41, 41))  # 60 m cells, odd so a centre cell exists


def blob(grid: Grid = GRID, sigma_cells: float = 3.0, peak: float = 0.8) -> np.ndarray:
    """A Gaussian blob centred on the middle cell, far from every border."""
    ny, nx = grid.shape
    y, x = np.mgrid[0:ny, 0:nx]
    cy, cx = (ny - 1) / 2, (nx - 1) / 2
    return peak * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * sigma_cells**2))


def centroid(p: np.ndarray, grid: Grid = GRID) -> np.ndarray:
    ny, nx = grid.shape
    y, x = np.mgrid[0:ny, 0:nx]
    xs = (x + 0.5) * grid.dx
    ys = (y + 0.5) * grid.dy
    return np.array([(p * xs).sum(), (p * ys).sum()]) / p.sum()


def second_moments(p: np.ndarray, grid: Grid = GRID) -> tuple[float, float]:
    c = centroid(p, grid)
    ny, nx = grid.shape
    y, x = np.mgrid[0:ny, 0:nx]
    xs = (x + 0.5) * grid.dx - c[0]
    ys = (y + 0.5) * grid.dy - c[1]
    return float((p * xs**2).sum() / p.sum()), float((p * ys**2).sum() / p.sum())


# --------------------------------------------------------------------------- the graph
def test_weights_and_degree_match_spec() -> None:
    g = Grid(size=(6000.0, 6000.0), cells=(100, 100))
    w = edge_weights(g, 8, 100.0)
    assert w[0] == pytest.approx(math.exp(-(60.0**2) / (2 * 100.0**2)))
    assert w[1] == pytest.approx(math.exp(-(2 * 60.0**2) / (2 * 100.0**2)))
    # SPEC §5: gamma * max degree = 0.61 < 1 for the defaults
    assert 0.1 * max_degree(g) == pytest.approx(0.613, abs=1e-3)
    assert max_degree(g, 4) == pytest.approx(4 * w[0])


@pytest.mark.parametrize("connectivity", [4, 8])
def test_laplacian_is_symmetric_psd_with_zero_row_sums(connectivity: int) -> None:
    g = Grid(size=(420.0, 300.0), cells=(7, 5))
    lap = laplacian(g, connectivity).toarray()
    a = adjacency(g, connectivity).toarray()
    assert np.allclose(lap, lap.T)
    assert np.allclose(lap.sum(axis=1), 0.0)
    assert np.linalg.eigvalsh(lap).min() > -1e-12
    # interior node: 4 or 8 neighbours
    assert np.count_nonzero(a[g.index(3, 2)]) == connectivity
    assert np.count_nonzero(a[g.index(0, 0)]) == (2 if connectivity == 4 else 3)


def test_unstable_euler_step_is_refused() -> None:
    with pytest.raises(MethodError, match="unstable"):
        diffuse(blob(), GRID, gamma=0.2)
    with pytest.raises(MethodError, match="unstable"):
        diffuse(blob(), GRID, gamma=0.2, method="sparse")


def test_shapes_and_batches() -> None:
    p = blob()
    flat = p.ravel()
    ref = diffuse(p, GRID, 0.1, heading=0.3)
    assert np.allclose(diffuse(flat, GRID, 0.1, heading=0.3), ref.ravel())
    batch = np.stack([p, p.T, 0.5 * p])
    out = diffuse(batch, GRID, 0.1, heading=0.3)
    assert out.shape == batch.shape
    assert np.allclose(out[0], ref)
    out_flat = diffuse(batch.reshape(3, -1), GRID, 0.1, heading=0.3)
    assert np.allclose(out_flat.reshape(batch.shape), out)
    with pytest.raises(ValueError, match="expected"):
        diffuse(np.zeros(7), GRID, 0.1)


# --------------------------------------------------------------------------- acceptance
maps = st.integers(0, 2**32 - 1).map(lambda s: np.random.default_rng(s).random(GRID.shape))


@settings(max_examples=40, deadline=None)
@given(
    p=maps,
    gamma=st.floats(0.0, 0.16),
    phi=st.floats(-math.pi, math.pi),
    sigma=st.floats(0.1, 2.0),
    field=st.booleans(),
    connectivity=st.sampled_from([4, 8]),
)
def test_row_sum_diffusion_stays_in_unit_interval(
    p: np.ndarray, gamma: float, phi: float, sigma: float, field: bool, connectivity: int
) -> None:
    heading: float | np.ndarray = phi
    if field:
        rng = np.random.default_rng(int(p[0, 0] * 1e9))
        h = rng.uniform(-math.pi, math.pi, GRID.shape)
        h[rng.random(GRID.shape) < 0.5] = np.nan
        heading = h
    q = diffuse(p, GRID, gamma, heading=heading, sigma_theta=sigma, connectivity=connectivity)
    assert q.min() >= 0.0
    assert q.max() <= 1.0 + 1e-12


def test_isotropic_keeps_centroid_and_spreads_symmetrically() -> None:
    p = blob()
    q = p
    for _ in range(10):
        q = diffuse(q, GRID, 0.1)
    assert np.allclose(centroid(q), centroid(p), atol=1e-9)
    vx0, vy0 = second_moments(p)
    vx, vy = second_moments(q)
    assert vx > vx0 and vy > vy0
    assert vx == pytest.approx(vy, rel=1e-9)
    # symmetric under every flip and the transpose
    assert np.allclose(q, q[::-1, :]) and np.allclose(q, q[:, ::-1]) and np.allclose(q, q.T)


@pytest.mark.parametrize("phi", [0.0, math.pi / 2, math.pi, -math.pi / 4])
@pytest.mark.parametrize("form", ["row-sum", "flux"])
def test_directional_moves_centroid_along_heading(phi: float, form: str) -> None:
    p = blob()
    q = p
    for _ in range(5):
        q = diffuse(q, GRID, 0.1, heading=phi, form=form)
    shift = centroid(q) - centroid(p)
    u = np.array([math.cos(phi), math.sin(phi)])
    along = float(shift @ u)
    across = float(shift @ np.array([-u[1], u[0]]))
    assert along > 5.0  # [m] along phi, never against it
    assert abs(across) < 1e-6 * along + 1e-9
    # the same with a per-cell heading field equal to phi everywhere
    r = diffuse(p, GRID, 0.1, heading=np.full(GRID.shape, phi), form=form)
    assert np.allclose(r, diffuse(p, GRID, 0.1, heading=phi, form=form))


@pytest.mark.parametrize(
    ("heading", "form"),
    [(None, "row-sum"), (None, "flux"), (0.7, "row-sum"), (0.7, "flux"), (-2.0, "row-sum")],
)
def test_mass_of_interior_blob_is_conserved(heading: float | None, form: str) -> None:
    p = blob()
    q = diffuse(p, GRID, 0.1, heading=heading, form=form)
    assert q.sum() == pytest.approx(p.sum(), rel=1e-12)
    q4 = diffuse(p, GRID, 0.1, heading=heading, form=form, connectivity=4)
    assert q4.sum() == pytest.approx(p.sum(), rel=1e-12)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), nan_frac=st.floats(0.0, 1.0))
def test_flux_form_conserves_mass_for_any_heading_field(seed: int, nan_frac: float) -> None:
    rng = np.random.default_rng(seed)
    p = rng.random(GRID.shape)
    h = rng.uniform(-math.pi, math.pi, GRID.shape)
    h[rng.random(GRID.shape) < nan_frac] = np.nan
    q = diffuse(p, GRID, 0.12, heading=h, form="flux")
    assert q.sum() == pytest.approx(p.sum(), rel=1e-12)
    assert q.min() >= 0.0


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), nan_frac=st.floats(0.0, 1.0))
def test_row_sum_form_keeps_a_constant_map(seed: int, nan_frac: float) -> None:
    rng = np.random.default_rng(seed)
    h = rng.uniform(-math.pi, math.pi, GRID.shape)
    h[rng.random(GRID.shape) < nan_frac] = np.nan
    c = float(rng.random())
    q = diffuse(np.full(GRID.shape, c), GRID, 0.12, heading=h, form="row-sum")
    assert np.allclose(q, c, atol=1e-14)


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    nx=st.integers(1, 12),
    ny=st.integers(1, 12),
    batch=st.integers(1, 3),
    kind=st.sampled_from(["none", "scalar", "field", "field+sigma"]),
    form=st.sampled_from(["row-sum", "flux"]),
    connectivity=st.sampled_from([4, 8]),
    sigma_s=st.floats(30.0, 200.0),
)
def test_stencil_and_sparse_agree(
    seed: int,
    nx: int,
    ny: int,
    batch: int,
    kind: str,
    form: str,
    connectivity: int,
    sigma_s: float,
) -> None:
    rng = np.random.default_rng(seed)
    g = Grid(size=(60.0 * nx, 45.0 * ny), cells=(nx, ny))
    p = rng.random((batch, ny, nx))
    heading: float | np.ndarray | None = None
    sigma: float | np.ndarray = math.pi / 6
    if kind == "scalar":
        heading = float(rng.uniform(-math.pi, math.pi))
    elif kind.startswith("field"):
        h = rng.uniform(-math.pi, math.pi, p.shape)
        h[rng.random(p.shape) < 0.4] = np.nan
        heading = h
        if kind == "field+sigma":
            sigma = rng.uniform(0.2, 1.5, p.shape)
    gamma = 0.9 / max_degree(g, connectivity, sigma_s)
    kw = dict(
        heading=heading, sigma_theta=sigma, connectivity=connectivity, sigma_s=sigma_s, form=form
    )
    a = diffuse(p, g, gamma, method="stencil", **kw)  # type: ignore[arg-type]
    b = diffuse(p, g, gamma, method="sparse", **kw)  # type: ignore[arg-type]
    assert np.allclose(a, b, atol=1e-13)


def test_sparse_laplacian_of_one_heading_has_zero_interior_column_sums() -> None:
    lap = directional_laplacian(GRID, 0.4, math.pi / 6, form="row-sum").toarray()
    cols = lap.sum(axis=0).reshape(GRID.shape)
    assert np.allclose(cols[1:-1, 1:-1], 0.0)  # why one heading conserves mass
    assert np.allclose(lap.sum(axis=1), 0.0)


def test_neighbour_mean_uses_existing_neighbours() -> None:
    g = Grid(size=(180.0, 180.0), cells=(3, 3))
    p = np.arange(9.0).reshape(3, 3)
    m = neighbour_mean(p, g)
    assert m[1, 1] == pytest.approx((p.sum() - 4.0) / 8)
    assert m[0, 0] == pytest.approx((1.0 + 3.0 + 4.0) / 3)
