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
