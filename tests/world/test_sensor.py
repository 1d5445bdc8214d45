"""Sensor readings follow p_d on occupied cells and p_f elsewhere."""

from __future__ import annotations

import numpy as np
import pytest

from crsaet.geometry.grid import Grid
from crsaet.world.sensor import sense, split


def test_detection_and_false_alarm_rates() -> None:
    g = Grid((6000.0, 6000.0), (100, 100))
    rng = np.random.default_rng(5)
    target = g.cell_at([3000.0, 3000.0])
    hits, n, false, empty = 0, 0, 0, 0
    for k in range(400):
        xy, ids = np.array([[3000.0, 3000.0]]), np.array([0])
        (o,) = split(sense(g, xy, ids, np.array([target]), 800.0, 0.8, 0.2, rng), k)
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
    xy, far = np.array([[500.0, 500.0]]), g.cell_at([[5000.0, 5000.0]])
    (o,) = split(sense(g, xy, np.array([3]), far, 800.0, 0.8, 0.2, np.random.default_rng(0)), 0)
    assert o.uav == 3
    assert not np.isin(g.cell_at([5000.0, 5000.0]), o.cells)


@pytest.mark.parametrize("seed", range(6))
def test_the_fleet_reads_as_its_uavs_one_by_one(seed: int) -> None:
    # sense() draws the fleet's readings in one call; the stream must give each UAV the
    # values a draw per UAV, in id order, gives (and leave the stream where they leave it).
    g = Grid((3000.0, 2000.0), (60, 40))
    rng = np.random.default_rng(seed)
    k = int(rng.integers(0, 6))
    xy = rng.uniform([-300.0, -300.0], [3300.0, 2300.0], (k, 2))  # some off the area
    targets = g.cell_at(rng.uniform([0.0, 0.0], [3000.0, 2000.0], (int(rng.integers(0, 4)), 2)))
    ids = np.sort(rng.choice(10, size=k, replace=False))
    a, b = np.random.default_rng(seed + 100), np.random.default_rng(seed + 100)
    got = split(sense(g, xy, ids, targets, 400.0, 0.8, 0.2, a), 7)
    assert [o.uav for o in got] == ids.tolist()
    for o, cells in zip(got, g.footprint_indices(xy, 400.0), strict=True):
        rate = np.where(np.isin(cells, targets), 0.8, 0.2)
        assert o.step == 7
        assert np.array_equal(o.cells, cells)
        assert np.array_equal(o.readings, b.random(cells.size) < rate)
    assert a.random() == b.random()


@pytest.mark.parametrize("seed", range(8))
def test_the_footprint_kernel_reads_as_the_numpy_path(seed: int) -> None:
    # the compiled footprints and occupancy against Grid.footprint_cells and the binary
    # search, bit for bit, with UAVs off the area, on its borders and cell edges
    rng = np.random.default_rng(seed)
    nx, ny = int(rng.integers(1, 80)), int(rng.integers(1, 80))
    g = Grid((nx * 57.3, ny * 61.0), (nx, ny))
    k = int(rng.integers(0, 9))
    lo, hi = np.array([-900.0, -900.0]), np.array(g.size) + 900.0
    xy = rng.uniform(lo, hi, (k, 2))
    if k:
        xy[0] = np.round(xy[0] / 57.3) * 57.3  # a centre on a cell corner
    radius = float(rng.choice([30.0, 250.0, 400.0, 801.7]))
    targets = g.cell_at(rng.uniform([0.0, 0.0], g.size, (int(rng.integers(0, 5)), 2)))
    if k and seed % 2:
        targets = np.concatenate([targets, g.cell_at(xy[:1])])  # under a UAV
    if seed % 3 == 0:
        targets = np.concatenate([targets, targets[::-1]])  # repeated, out of order
    ids = np.arange(k) * 2
    a, b = np.random.default_rng(seed), np.random.default_rng(seed)
    want = sense(g, xy, ids, targets, radius, 0.8, 0.2, a)
    have = sense(g, xy, ids, targets, radius, 0.8, 0.2, b, kernel=True)
    for x, y in zip(have, want, strict=True):  # the batch: every field, with its dtype
        assert x.dtype == y.dtype and np.array_equal(x, y)
    ref, got = split(want, 3), split(have, 3)
    assert len(got) == len(ref) == k
    for o, r in zip(got, ref, strict=True):
        assert (o.uav, o.step) == (r.uav, r.step)
        assert o.cells.dtype == r.cells.dtype
        assert np.array_equal(o.cells, r.cells)
        assert np.array_equal(o.readings, r.readings)
    assert a.random() == b.random()
