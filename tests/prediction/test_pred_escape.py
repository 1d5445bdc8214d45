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
    back along it."""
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
            src = GRID.cell_at(centre[None] - back[:, None] * u[None])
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
