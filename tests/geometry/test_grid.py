"""Grid indexing and footprints (SPEC §1)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from crsaet.geometry.grid import Grid

G = Grid((6000.0, 6000.0), (100, 100))


def test_row_major_rows_are_y() -> None:
    assert int(G.index(0, 0)) == 0
    assert int(G.index(1, 0)) == 1
    assert int(G.index(0, 1)) == 100
    np.testing.assert_allclose(G.center(G.index(99, 0)), [5970.0, 30.0])
    m = np.zeros(G.n_cells)
    m[G.index(5, 2)] = 1.0
    assert m.reshape(G.shape)[2, 5] == 1.0


@settings(max_examples=100, deadline=None)
@given(x=st.floats(0, 6000), y=st.floats(0, 6000))
def test_cell_at_contains_point_and_inverts_center(x: float, y: float) -> None:
    m = int(G.cell_at([x, y]))
    c = G.center(m)
    assert abs(c[0] - x) <= 30.0 + 1e-9 and abs(c[1] - y) <= 30.0 + 1e-9
    assert int(G.cell_at(c)) == m


@settings(max_examples=60, deadline=None)
@given(x=st.floats(-500, 6500), y=st.floats(-500, 6500), r=st.floats(10, 1500))
def test_footprint_matches_brute_force(x: float, y: float, r: float) -> None:
    fast = np.sort(G.footprint_indices(np.array([[x, y]]), r)[0])
    brute = np.flatnonzero(np.linalg.norm(G.centers - [x, y], axis=1) <= r)
    np.testing.assert_array_equal(fast, brute)


def test_paper_footprint_size() -> None:
    n = int(G.footprint_mask(np.array([[3010.0, 3010.0]]), 800.0).sum())
    assert abs(n - np.pi * 800**2 / 3600) < 15  # ~558 cells


def test_footprints_of_many_points_are_the_discs_in_row_major_order() -> None:
    """The one-pass footprint equals a brute-force disc over the whole grid, per point."""
    import numpy as np

    from crsaet.geometry.grid import Grid

    g = Grid(size=(1000.0, 3000.0), cells=(37, 53))
    rng = np.random.default_rng(3)
    cx = (np.arange(g.nx) + 0.5) * g.dx
    cy = (np.arange(g.ny) + 0.5) * g.dy
    for radius in (20.0, 300.0, 2500.0):
        pts = rng.uniform(-800.0, 3800.0, (25, 2))
        got = g.footprint_indices(pts, radius)
        for p, cells in zip(pts, got, strict=True):
            d2 = (cx[None, :] - p[0]) ** 2 + (cy[:, None] - p[1]) ** 2
            assert np.array_equal(cells, np.flatnonzero(d2 <= radius * radius))
    assert g.footprint_indices(np.empty((0, 2)), 100.0) == []
