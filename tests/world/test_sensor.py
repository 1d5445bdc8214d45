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
