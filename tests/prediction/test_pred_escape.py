"""Escape-field advection (prediction/escape.py) against a cell-by-cell reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks, escape_direction
from crsaet.config import PredictionConfig, Scenario
from crsaet.prediction import EscapeAdvection, NonePredictor, make_predictor
from crsaet.sim.methods import get_method

SCEN = Scenario.model_validate(
    {
        "uavs": [{"position": [100.0 + 300 * i, 100.0]} for i in range(4)],
        "targets": [{"position": [3000.0, 3000.0], "sense_radius": 700.0}, {"position": [1, 1]}],
    }
).redacted()
GRID = SCEN.grid
SPEED = 20.0


def knowledge(seed: int) -> Knowledge:
    """Four UAVs in the middle of the map; UAV 3 failed; 0-1 hear each other, 2 alone."""
    rng = np.random.default_rng(seed)
    poses = np.column_stack(
        [rng.uniform(1500, 4500, 4), rng.uniform(1500, 4500, 4), rng.uniform(-3, 3, 4)]
    )
    nb = np.zeros((4, 4), dtype=bool)
    nb[0, 1] = nb[1, 0] = True
    return Knowledge(3, poses, np.array([True, True, True, False]), nb)


def reference(prob: np.ndarray, k: Knowledge) -> np.ndarray:
    """Cell by cell: Eq. 6 at the cell centre from the UAVs the row's owner knows, then the
    largest posterior at the points half a cell apart (or closer) that end SPEED * T_s
    back along it, those nearer than the cell's nearest UAV."""
    reach = SPEED * SCEN.step_seconds
    n = math.ceil(reach / (GRID.dx / 2))
    back = reach * np.arange(1, n + 1) / n
    out = prob.copy()
    r_t = 900.0  # the largest R_t of the scenario's targets
    for i in np.flatnonzero(k.active):
        xy = k.poses[k.known_uavs(int(i)), :2]
        for c in range(GRID.n_cells):
            centre = GRID.centers[c]
            d = np.hypot(*(centre - xy).T)
            if not np.any((d <= r_t) & (d > 0)):
                continue
            head, ok = escape_direction(centre[None], xy, np.array([r_t]))
            if not ok[0] or math.isnan(head[0]):
                continue
            u = np.array([math.cos(head[0]), math.sin(head[0])])
            nearest = d[(d <= r_t) & (d > 0)].min()
            near = back[back < nearest]  # not from beyond the nearest UAV
            if near.size:
                src = GRID.cell_at(centre[None] - near[:, None] * u[None])
                out[i, c] = max(prob[i, c], prob[i, src].max())
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_matches_cell_by_cell_reference(seed: int) -> None:
    rng = np.random.default_rng(10 + seed)
    prob = rng.uniform(0.0, 1.0, (4, GRID.n_cells)) ** 4  # a few high cells among low ones
    k = knowledge(seed)
    got = EscapeAdvection(NonePredictor(), SCEN, SPEED).predict(prob, k, Tracks.empty(4, 2))
    want = reference(prob, k)
    assert np.count_nonzero(got[:3] > prob[:3]) > 100  # the field acted on many cells
    # Eq. 6 summed in another order may put a sample point on the other side of a cell edge
    assert np.count_nonzero(got[:3] != want[:3]) <= 3
    assert np.array_equal(got[3], prob[3])  # the failed UAV's map is left alone


def test_moves_evidence_away_from_the_uavs_only_near_them() -> None:
    k = knowledge(2)
    prob = np.full((4, GRID.n_cells), 0.05)
    peak = k.poses[0, :2] + np.array([400.0, 0.0])  # 400 m east of UAV 0
    prob[:, GRID.cell_at(peak)] = 0.9
    out = EscapeAdvection(NonePredictor(), SCEN, SPEED).predict(prob, k, Tracks.empty(4, 2))
    raised = np.flatnonzero(out[0] > prob[0])
    assert raised.size > 0
    xy = k.poses[k.known_uavs(0), :2]
    near = np.hypot(*(GRID.centers[raised][:, None, :] - xy[None]).transpose(2, 0, 1))
    assert np.all(near.min(axis=1) <= 900.0)  # only within R_t of a known UAV
    # the raised cells lie downstream: further from UAV 0 than the peak, within the reach
    dist = np.hypot(*(GRID.centers[raised] - k.poses[0, :2]).T)
    assert np.all(dist > 400.0 - GRID.dx)
    assert np.all(np.hypot(*(GRID.centers[raised] - peak).T) <= SPEED * 5.0 + GRID.dx)
    assert set(np.unique(out)) <= set(np.unique(prob))  # no new values: no evidence created


def test_no_uav_in_range_changes_nothing() -> None:
    k = knowledge(0)
    far = Scenario.model_validate(
        {
            "uavs": [{"position": [100.0, 100.0]}] * 4,
            "targets": [{"position": [3000.0, 3000.0], "sense_radius": 1e-3}],
        }
    ).redacted()
    prob = np.random.default_rng(0).uniform(size=(4, GRID.n_cells))
    out = EscapeAdvection(NonePredictor(), far, SPEED).predict(prob, k, Tracks.empty(4, 1))
    assert np.array_equal(out, prob)


def test_factory_order_and_default_method() -> None:
    p = make_predictor(PredictionConfig(flee_speed=SPEED, peak_hold=True), SCEN)
    assert p.name == "directional+escape+peak-hold"
    assert make_predictor(PredictionConfig(), SCEN).name == "directional"
    default, oracle, plus = (
        get_method("crs-aet-escape+"),
        get_method("oracle"),
        get_method("crs-aet+"),
    )
    assert default.prediction.flee_speed == 15.0
    assert oracle.prediction == default.prediction  # the reference gets the default's prediction
    mine, base = default.model_dump(), plus.model_dump()
    assert (
        mine["prediction"].pop("flee_speed") == 15.0
        and base["prediction"].pop("flee_speed") is None
    )
    for d in (mine, base):
        del d["name"], d["description"]
    assert mine == base  # crs-aet+ in every other respect


def test_uav_on_a_cell_centre() -> None:
    """A UAV exactly on a cell centre adds nothing to that cell's field (r = 0 in Eq. 6); the
    other UAV's field still acts there, and no NaN reaches the map."""
    centre = GRID.centers[GRID.cell_at([3030.0, 3030.0])]
    poses = np.array([[*centre, 0.0], [centre[0] - 300.0, centre[1], 0.0]])
    k = Knowledge(0, poses, np.array([True, True]), ~np.eye(2, dtype=bool))
    prob = np.full((2, GRID.n_cells), 0.05)
    prob[:, GRID.cell_at(centre - [60.0, 0.0])] = 0.9  # just upstream of UAV 0's cell
    with np.errstate(all="raise"):
        out = EscapeAdvection(NonePredictor(), SCEN, SPEED).predict(prob, k, Tracks.empty(2, 2))
    assert np.all(np.isfinite(out))
    assert out[0, GRID.cell_at(centre)] == 0.9  # fled from UAV 1, across UAV 0's cell


class Fixed:
    """An inner predictor returning a given array (zeros, the input itself, read-only)."""

    name = "fixed"

    def __init__(self, kind: str) -> None:
        self.kind = kind

    def predict(self, prob: np.ndarray, knowledge: Knowledge, tracks: Tracks) -> np.ndarray:
        if self.kind == "zeros":
            return np.zeros_like(prob)
        if self.kind == "same":
            return prob
        out = prob.copy()
        out.flags.writeable = False
        return out


def test_reads_the_posterior_and_leaves_it_alone() -> None:
    """The upstream values come from the posterior, not from the inner prediction, and an
    inner predictor that hands back its input or a read-only map changes nothing of it."""
    k = knowledge(2)
    prob = np.full((4, GRID.n_cells), 0.05)
    peak = GRID.cell_at(k.poses[0, :2] + np.array([400.0, 0.0]))
    prob[:, peak] = 0.9
    out = EscapeAdvection(Fixed("zeros"), SCEN, SPEED).predict(prob, k, Tracks.empty(4, 2))
    assert out[0].max() == 0.9 and np.count_nonzero(out[0] == 0.9) >= 2  # moved, from prob
    for kind in ("same", "read-only"):
        before = prob.copy()
        out = EscapeAdvection(Fixed(kind), SCEN, SPEED).predict(prob, k, Tracks.empty(4, 2))
        assert np.array_equal(prob, before) and out.flags.writeable
        assert np.count_nonzero(out[0] > prob[0]) >= 1


def test_nothing_from_beyond_the_uav() -> None:
    """Evidence 42 m from a UAV does not reach the UAV's far side (a fleeing target does not
    pass through the UAV it flees), and a cell where two UAVs' fields cancel is left alone."""
    corner = np.array([3000.0, 3000.0])  # a UAV on the corner of four cells
    k = Knowledge(0, np.array([[*corner, 0.0]]), np.array([True]), np.zeros((1, 1), dtype=bool))
    prob = np.full((1, GRID.n_cells), 0.05)
    prob[0, GRID.cell_at(corner - np.array([30.0, 30.0]))] = 0.9  # 42 m south-west of it
    out = EscapeAdvection(NonePredictor(), SCEN, SPEED).predict(prob, k, Tracks.empty(1, 2))
    assert out[0, GRID.cell_at(corner + np.array([30.0, 30.0]))] == 0.05  # north-east: not
    assert out[0, GRID.cell_at(corner - np.array([90.0, 90.0]))] == 0.9  # further south-west
    centre = GRID.centers[GRID.cell_at([3030.0, 3030.0])]
    # two UAVs 120 m either side of a cell centre: the field there sums to zero
    side = np.array([120.0, 0.0])
    poses = np.array([[*(centre - side), 0.0], [*(centre + side), 0.0]])
    k = Knowledge(0, poses, np.array([True, True]), ~np.eye(2, dtype=bool))
    prob = np.full((2, GRID.n_cells), 0.05)
    prob[:, 0] = 0.9  # cell 0: where a NaN heading would be clamped to
    with np.errstate(all="raise"):
        out = EscapeAdvection(NonePredictor(), SCEN, SPEED).predict(prob, k, Tracks.empty(2, 2))
    assert out[0, GRID.cell_at(centre)] == 0.05


def test_a_failed_neighbour_is_not_fled() -> None:
    """A failed UAV left in the neighbour table moves no evidence."""
    k = knowledge(2)
    nb = k.neighbours.copy()
    nb[0, 3] = nb[3, 0] = True  # UAV 3 failed, still listed
    k3 = Knowledge(k.step, k.poses, k.active, nb)
    prob = np.random.default_rng(5).uniform(size=(4, GRID.n_cells)) ** 4
    a = EscapeAdvection(NonePredictor(), SCEN, SPEED)
    assert np.array_equal(
        a.predict(prob, k3, Tracks.empty(4, 2)), a.predict(prob, k, Tracks.empty(4, 2))
    )
