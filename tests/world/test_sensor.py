"""Sensor readings follow p_d on occupied cells and p_f elsewhere."""

from __future__ import annotations

import numpy as np
import pytest

from crsaet.geometry.grid import Grid
from crsaet.world.sensor import observe


def test_detection_and_false_alarm_rates() -> None:
    g = Grid((6000.0, 6000.0), (100, 100))
    rng = np.random.default_rng(5)
    target = g.cell_at([3000.0, 3000.0])
    hits, n, false, empty = 0, 0, 0, 0
    for k in range(400):
        (o,) = observe(
            g,
            np.array([[3000.0, 3000.0]]),
            np.array([0]),
            np.array([target]),
            800.0,
            0.8,
            0.2,
            k,
            rng,
        )
        occ = o.cells == target
        hits += int(o.readings[occ].sum())
        n += int(occ.sum())
        false += int(o.readings[~occ].sum())
        empty += int((~occ).sum())
    assert n == 400
    assert hits / n == pytest.approx(0.8, abs=0.05)
    assert false / empty == pytest.approx(0.2, abs=0.005)


def test_target_outside_footprint_is_never_seen_more_than_false_alarms() -> None:
    g = Grid((6000.0, 6000.0), (100, 100))
    (o,) = observe(
        g,
        np.array([[500.0, 500.0]]),
        np.array([3]),
        g.cell_at([[5000.0, 5000.0]]),
        800.0,
        0.8,
        0.2,
        0,
        np.random.default_rng(0),
    )
    assert o.uav == 3
    assert not np.isin(g.cell_at([5000.0, 5000.0]), o.cells)


@pytest.mark.parametrize("seed", range(6))
def test_the_fleet_reads_as_its_uavs_one_by_one(seed: int) -> None:
    # observe() draws the fleet's readings in one call; the stream must give each UAV the
    # values a draw per UAV, in id order, gives (and leave the stream where they leave it).
    g = Grid((3000.0, 2000.0), (60, 40))
    rng = np.random.default_rng(seed)
    k = int(rng.integers(0, 6))
    xy = rng.uniform([-300.0, -300.0], [3300.0, 2300.0], (k, 2))  # some off the area
    targets = g.cell_at(rng.uniform([0.0, 0.0], [3000.0, 2000.0], (int(rng.integers(0, 4)), 2)))
    ids = np.sort(rng.choice(10, size=k, replace=False))
    a, b = np.random.default_rng(seed + 100), np.random.default_rng(seed + 100)
    got = observe(g, xy, ids, targets, 400.0, 0.8, 0.2, 7, a)
    assert [o.uav for o in got] == ids.tolist()
    for o, cells in zip(got, g.footprint_indices(xy, 400.0), strict=True):
        rate = np.where(np.isin(cells, targets), 0.8, 0.2)
        assert o.step == 7
        assert np.array_equal(o.cells, cells)
        assert np.array_equal(o.readings, b.random(cells.size) < rate)
    assert a.random() == b.random()
