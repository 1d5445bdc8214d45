"""Report bumps on their support equal the whole-map formula bit for bit (SPEC §4, Prior)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crsaet.belief.reports import (
    BUMP_FLOOR,
    Report,
    apply_report,
    apply_reports,
    report_bump,
    support_radius,
)
from crsaet.geometry.grid import Grid

GRID = Grid((9000.0, 6000.0), (150, 100))


def whole_map_bump(rep: Report, spread: float, amplitude: float) -> np.ndarray:
    """The bump over every cell, as the formula reads (the reference)."""
    d2 = np.sum((GRID.centers - np.asarray(rep.position)) ** 2, axis=1)
    return amplitude * np.exp(-d2 / (2.0 * spread * spread))


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_reports=st.integers(1, 4),
    spread=st.floats(60.0, 2000.0),
    amplitude=st.sampled_from([0.0, 1e-20, 0.3, 0.5, 0.9, 1.0]),
)
def test_support_bumps_equal_the_whole_map_formula(
    seed: int, n_reports: int, spread: float, amplitude: float
) -> None:
    rng = np.random.default_rng(seed)
    # maps with a uniform 1/2 part, values below and above 1/2, and exact 0 and 1
    p = rng.random((3, GRID.n_cells)) ** rng.uniform(0.2, 5.0)
    p[:, : GRID.n_cells // 3] = 0.5
    p[:, 7], p[:, 8] = 0.0, 1.0
    reps = [
        Report(0, 0, (rng.uniform(-500, 9500), rng.uniform(-500, 6500)), 0.0, 8.0)
        for _ in range(n_reports)
    ]
    ref = p.copy()
    for r in reps:
        ref[[0, 2]] = 1.0 - (1.0 - ref[[0, 2]]) * (1.0 - whole_map_bump(r, spread, amplitude))
    bumps = [report_bump(r, GRID, spread, amplitude) for r in reps]
    for kernel in (False, True):  # numpy, and the compiled bumps and update
        mine = [report_bump(r, GRID, spread, amplitude, kernel=kernel) for r in reps]
        for a, b in zip(mine, bumps, strict=True):
            assert (a.ys, a.xs) == (b.ys, b.xs)
            assert np.array_equal(a.values.view(np.uint64), b.values.view(np.uint64))
        out = p.copy()
        apply_reports(out, mine, np.array([0, 2]), kernel=kernel)
        assert np.array_equal(out.view(np.uint64), ref.view(np.uint64))
        assert np.array_equal(out[1], p[1])  # rows not asked for are untouched


@pytest.mark.parametrize("kernel", [False, True])
def test_rows_equal_to_the_last_computed_row_take_its_result(kernel: bool) -> None:
    """Rows that repeat the previous computed row bit for bit take its result; a row that
    differs from it in one cell is computed on its own, and so are the rows after it."""
    rng = np.random.default_rng(5)
    base = rng.random(GRID.n_cells) ** 3
    base[:4] = 0.0
    p = np.stack([base] * 6)
    p[2, 4000] += 1e-3  # differs in one cell, inside the first bump
    reps = [Report(0, 0, (4000.0, 2500.0), 0.0, 8.0), Report(1, 0, (7000.0, 900.0), 0.0, 8.0)]
    bumps = [report_bump(r, GRID, 600.0, 0.9, kernel=kernel) for r in reps]
    ref = p.copy()
    for b in bumps:
        ref = 1.0 - (1.0 - ref) * (1.0 - b.dense())
    out = p.copy()
    apply_reports(out, bumps, kernel=kernel)
    assert np.array_equal(out.view(np.uint64), ref.view(np.uint64))
    assert not np.array_equal(out[2], out[1]) and np.array_equal(out[3], out[1])


def test_bump_is_below_the_floor_outside_its_support() -> None:
    rep = Report(0, 0, (3010.0, 2990.0), 0.0, 8.0)
    full = whole_map_bump(rep, 200.0, 0.5)
    b = report_bump(rep, GRID, 200.0, 0.5)
    dense = b.dense()
    inside = dense != 0.0
    assert np.array_equal(dense[inside], full[inside])
    assert full[~inside].max() < BUMP_FLOOR
    assert float(np.float64(1.0) - full[~inside].max()) == 1.0  # exactly no change
    # the support is the box around the disc of support_radius, far smaller than the map
    r = support_radius(200.0, 0.5)
    assert b.values.shape[0] == pytest.approx(2 * r / GRID.dy, abs=3)
    assert inside.sum() < 0.5 * GRID.n_cells


def test_apply_report_returns_a_copy_of_any_batch_shape() -> None:
    rep = Report(0, 0, (3030.0, 3030.0), 0.0, 8.0)
    p = np.full((2, 2, GRID.n_cells), 0.25)
    q = apply_report(p, report_bump(rep, GRID, 300.0, 0.9))
    assert q.shape == p.shape and (p == 0.25).all()
    ref = 1.0 - (1.0 - p) * (1.0 - whole_map_bump(rep, 300.0, 0.9))
    assert np.array_equal(q, ref)


def test_in_place_update_needs_contiguous_maps() -> None:
    rep = Report(0, 0, (3030.0, 3030.0), 0.0, 8.0)
    p = np.full((GRID.n_cells, 2), 0.5).T
    with pytest.raises(ValueError, match="C-contiguous"):
        apply_reports(p, [report_bump(rep, GRID, 300.0, 0.9)])


def test_repeated_rows_are_refused() -> None:
    """A row given twice would take its own first result instead of a second update."""
    p = np.full((2, GRID.n_cells), 0.1)
    bump = report_bump(Report(0, 0, (4000.0, 2500.0), 0.0, 8.0), GRID, 300.0, 0.9)
    with pytest.raises(ValueError, match="distinct rows"):
        apply_reports(p, [bump], np.array([1, 0, 1]))
    assert np.all(p == 0.1)  # nothing written
