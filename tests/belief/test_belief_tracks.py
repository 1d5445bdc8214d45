"""Track estimates per UAV and target (SPEC §5.1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.reports import Report
from crsaet.belief.tracks import (
    Tracker,
    escape_direction,
    gate_peaks,
    gate_peaks_reference,
    gate_radius,
    slide_along_border,
)
from crsaet.config import PredictionConfig, Scenario
from crsaet.geometry.grid import Grid

SCEN = Scenario.model_validate(
    {
        "uavs": [
            {"position": [100.0, 100.0]},
            {"position": [5900.0, 100.0]},
            {"position": [3000.0, 100.0]},
        ],
        "targets": [
            {"position": [3000.0, 3000.0]},
            {"position": [1000.0, 5000.0], "sense_radius": 500.0},
        ],
    }
)
GRID = SCEN.grid


def knowledge(
    xy: list[tuple[float, float]],
    links: list[tuple[int, int]] = (),  # type: ignore[assignment]
    active: list[bool] | None = None,
    found: list[bool] | None = None,
    reports: tuple[Report, ...] = (),
) -> Knowledge:
    n = len(xy)
    nb = np.zeros((n, n), dtype=bool)
    for a, b in links:
        nb[a, b] = nb[b, a] = True
    poses = np.array([[x, y, 0.0] for x, y in xy])
    return Knowledge(
        step=1,
        poses=poses,
        active=np.array(active or [True] * n),
        neighbours=nb,
        reports=reports,
        found=np.array(found or [False, False]),
    )


FAR = [(100.0, 100.0), (5900.0, 100.0), (3000.0, 100.0)]
REP0 = Report(0, 0, (3030.0, 3030.0), 0.0, 8.0)
REP1 = Report(1, 0, (1010.0, 5010.0), math.pi / 2, 8.0)


def flat(value: float = 0.5) -> np.ndarray:
    return np.full((3, GRID.n_cells), value)


def test_gate_radius_is_spec_value() -> None:
    assert float(gate_radius(8.0, 5.0, 3, 60.0)) == 240.0


def test_start_gives_every_uav_the_report() -> None:
    tr = Tracker(GRID, PredictionConfig(), SCEN)
    tr.start(REP0)
    t = tr.tracks
    assert t.valid[:, 0].all() and not t.valid[:, 1].any()
    assert np.allclose(t.position[:, 0], [3030.0, 3030.0])
    assert np.allclose(t.heading[:, 0], 0.0) and np.allclose(t.speed[:, 0], 8.0)


def test_peak_inside_gate_is_found_and_outside_is_ignored() -> None:
    tr = Tracker(GRID, PredictionConfig(), SCEN)
    tr.start(REP0)
    p = flat()
    near = GRID.cell_at([3030.0 + 40.0 + 150.0, 3030.0])  # within 240 m of the advanced mu
    far = GRID.cell_at([3030.0 - 600.0, 3030.0])
    p[0, near] = 0.9
    p[1, far] = 0.99
    t = tr.update(p, knowledge(FAR))
    assert np.allclose(t.position[0, 0], GRID.center(near))
    # UAV 1's only bump is outside its gate: ties resolved towards the gate centre
    assert np.allclose(t.position[1, 0], GRID.center(GRID.cell_at([3070.0, 3030.0])))


def test_escape_heading_uses_only_the_uavs_a_uav_knows() -> None:
    tr = Tracker(GRID, PredictionConfig(), SCEN)
    tr.start(REP0)
    p = flat()
    c = GRID.cell_at([3070.0, 3030.0])
    p[:, c] = 0.9
    peak = GRID.center(c)
    # UAV 2 sits 500 m south of the peak; UAV 0 is its neighbour, UAV 1 is not
    xy = [(100.0, 100.0), (5900.0, 100.0), (float(peak[0]), float(peak[1]) - 500.0)]
    t = tr.update(p, knowledge(xy, links=[(0, 2)]))
    assert t.heading[2, 0] == pytest.approx(math.pi / 2)  # flee north, away from itself
    assert t.heading[0, 0] == pytest.approx(math.pi / 2)  # knows UAV 2
    assert t.heading[1, 0] == pytest.approx(0.0)  # knows nobody in range: report heading


def test_escape_direction_weights_by_inverse_distance() -> None:
    peak = np.array([[0.0, 0.0]])
    uavs = np.array([[-100.0, 0.0], [0.0, -400.0], [5000.0, 5000.0]])
    h, ok = escape_direction(peak, uavs, np.array([900.0]))
    # r/|r|^2: (0.01, 0) + (0, 0.0025)
    assert bool(ok[0])
    assert float(h[0]) == pytest.approx(math.atan2(0.0025, 0.01))
    h, ok = escape_direction(peak, uavs[2:], np.array([900.0]))
    assert not ok[0] and np.isnan(h[0])


def test_sense_radius_is_the_reported_targets() -> None:
    tr = Tracker(GRID, PredictionConfig(), SCEN)
    tr.start(REP1)  # target 1 has R_t = 500 m
    p = flat()
    c = GRID.cell_at([1010.0, 5050.0])
    p[:, c] = 0.9
    peak = GRID.center(c)
    xy = [(float(peak[0]) - 700.0, float(peak[1])), (5900.0, 100.0), (3000.0, 100.0)]
    t = tr.update(p, knowledge(xy))
    assert t.heading[0, 1] == pytest.approx(math.pi / 2)  # 700 m > 500 m: no evasion


def test_border_slide() -> None:
    h = slide_along_border(
        np.array([[5990.0, 3000.0]]), np.array([math.pi / 4]), np.array([40.0]), (6000.0, 6000.0)
    )
    assert float(h[0]) == pytest.approx(math.pi / 2)
    h = slide_along_border(
        np.array([[5990.0, 5990.0]]), np.array([math.pi / 4]), np.array([40.0]), (6000.0, 6000.0)
    )
    assert float(h[0]) == pytest.approx(math.pi / 4)  # corner: nowhere to slide


def test_found_targets_and_failed_uavs_close_tracks() -> None:
    tr = Tracker(GRID, PredictionConfig(), SCEN)
    tr.start(REP0)
    tr.start(REP1)
    t = tr.update(flat(), knowledge(FAR, active=[True, False, True], found=[False, True]))
    assert t.valid.tolist() == [[True, False], [False, False], [True, False]]
    assert np.isnan(t.position[~t.valid]).all()
    tr.start(REP1)  # a repeated report does not reopen a found target's track
    tr.start(REP0)  # nor a failed UAV's
    t = tr.update(flat(), knowledge(FAR, active=[True, False, True]))
    assert t.valid.tolist() == [[True, False], [False, False], [True, False]]


def test_reports_in_knowledge_start_tracks() -> None:
    tr = Tracker(GRID, PredictionConfig(), SCEN)
    t = tr.update(flat(), knowledge(FAR, reports=(REP1,)))
    assert t.valid[:, 1].all() and not t.valid[:, 0].any()


def test_adaptive_heading_follows_the_tracks_own_motion() -> None:
    cfg = PredictionConfig(adaptive=True)
    fixed = Tracker(GRID, PredictionConfig(), SCEN)
    adapt = Tracker(GRID, cfg, SCEN)
    rep = Report(0, 0, (3030.0, 3030.0), 0.0, 8.0)  # reported east, but it goes north
    for tr in (fixed, adapt):
        tr.start(rep)
    for k in range(1, 8):
        p = flat(0.1)
        p[:, GRID.cell_at([3030.0, 3030.0 + 60.0 * k])] = 0.9
        for tr in (fixed, adapt):
            t = tr.update(p, knowledge(FAR))
    assert t.heading[0, 0] == pytest.approx(math.pi / 2, abs=0.1)
    assert fixed.tracks.heading[0, 0] == pytest.approx(0.0)


def test_gate_peaks_vectorised_rows() -> None:
    p = np.zeros((2, GRID.n_cells))
    a, b = GRID.cell_at([1000.0, 1000.0]), GRID.cell_at([2000.0, 2000.0])
    p[0, a] = 1.0
    p[1, b] = 1.0
    got = gate_peaks(p, np.array([[1050.0, 1000.0], [2000.0, 1900.0]]), 240.0, GRID)
    assert got.tolist() == [int(a), int(b)]


@pytest.mark.parametrize("reacquire", [True, False])
def test_track_reacquires_a_target_detected_beyond_its_gate(reacquire: bool) -> None:
    tr = Tracker(GRID, PredictionConfig(reacquire=reacquire), SCEN)
    tr.start(Report(0, 0, (3030.0, 3030.0), math.pi / 2, 8.0))  # 500 m off the target
    target = GRID.cell_at([3530.0, 3030.0])
    for _ in range(8):  # swept ground, the target seen in its cell
        p = flat(0.05)
        p[:, target] = 0.95
        t = tr.update(p, knowledge(FAR))
    err = float(np.hypot(*(t.position[0, 0] - GRID.center(target))))
    if reacquire:
        assert err == 0.0
    else:  # SPEC gate only: the track coasts north and never sees the detection
        assert err > 400.0


@pytest.mark.parametrize("search", [True, False])
def test_lost_track_is_searched_for_where_it_can_have_gone(search: bool) -> None:
    """No fix anywhere: reacquire_search moves the track to the likeliest reachable cell."""
    cfg = PredictionConfig(reacquire=True, reacquire_search=search)
    tr = Tracker(GRID, cfg, SCEN)
    tr.start(Report(0, 0, (3030.0, 3030.0), math.pi / 2, 8.0))
    hint = GRID.cell_at([3530.0, 3030.0])  # 500 m east: beyond the gate, below a fix
    unreachable = GRID.cell_at([5500.0, 3030.0])  # more likely, but too far to be reached
    for _ in range(8):
        p = flat(0.05)
        p[:, hint] = 0.6
        p[:, unreachable] = 0.7
        t = tr.update(p, knowledge(FAR))
    err = float(np.hypot(*(t.position[0, 0] - GRID.center(hint))))
    if search:
        assert err == 0.0
    else:  # the gate result: the track coasts north from the report
        assert err > 400.0


@pytest.mark.parametrize("seed", range(8))
def test_gate_kernel_equals_the_reference(seed: int) -> None:
    """The compiled gate search picks the reference's cells: ties on flat and quantised
    maps, NaN cells, gates beyond the border and too small to hold a cell centre,
    preferences, row subsets, rectangular cells."""
    rng = np.random.default_rng(seed)
    grid = Grid(size=(1800.0, 1200.0), cells=(30, 24))  # 60 m x 50 m cells
    n = 6
    prob = np.round(rng.uniform(0.0, 1.0, (n, grid.n_cells)), 1)  # many ties
    prob[0] = 0.5  # flat: the nearest cell wins
    prob[1, rng.integers(0, grid.n_cells, 40)] = np.nan
    rows = rng.permutation(n)[: 4 + seed % 3]
    centres = rng.uniform(-300.0, 2100.0, (rows.size, 2))
    centres[0] = (930.0, 625.0)  # a cell centre
    centres[1] = (900.0, 600.0)  # a cell corner on a flat map: four cells tie
    prob[rows[1]] = 0.25
    for radius in (0.0, 20.0, rng.uniform(50.0, 700.0, rows.size)):
        for prefer in (None, rng.uniform(0.0, 1800.0, (rows.size, 2))):
            for r in (rows, None):
                c = centres if r is not None else rng.uniform(0.0, 1200.0, (n, 2))
                rad = radius if np.ndim(radius) == 0 or r is not None else 300.0
                pre = prefer if prefer is None or r is not None else None
                got = gate_peaks(prob, c, rad, grid, prefer=pre, rows=r)
                want = gate_peaks_reference(prob, c, rad, grid, prefer=pre, rows=r)
                assert got.dtype == want.dtype == np.int64
                assert np.array_equal(got, want)
