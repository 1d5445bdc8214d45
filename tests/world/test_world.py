"""The world's compiled flight (world/flight_kernel.py) flies as its numpy form, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from crsaet.scenarios import resolve
from crsaet.world.world import World, flight_kernel

Flight = tuple[np.ndarray, int]


def fly_both(seed: int, zones: int) -> tuple[World, World, Flight, Flight]:
    """One random fleet flown by the kernel and by numpy: the worlds and (paths, entries)."""
    rng = np.random.default_rng(seed)
    sc = resolve("scenario1")
    worlds = [World(sc, kernels=True), World(sc, kernels=False)]
    n = int(worlds[0].uav_poses.shape[0])
    poses = np.column_stack([rng.uniform(-200.0, 3000.0, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    active = np.asarray(rng.random(n) < 0.7)
    commands = np.asarray(rng.uniform(-1.5, 1.5, n))  # some beyond the largest turn: clamped
    centers = rng.uniform(0.0, 2800.0, (zones, 2))
    radius = rng.uniform(50.0, 600.0, zones)
    if zones:
        poses[0, :2] = centers[0] + [radius[0] + 60.0, 0.0]  # a UAV at a zone's edge
        active[0] = True
    out = []
    for w in worlds:
        w.uav_poses, w.uav_active = poses.copy(), active.copy()
        w.zone_centers, w.zone_radius = centers, radius
        out.append(w.move_uavs(commands.copy()))
    return worlds[0], worlds[1], out[0], out[1]


@pytest.mark.parametrize("zones", [0, 1, 3])
@pytest.mark.parametrize("seed", range(8))
def test_the_compiled_flight_flies_as_numpy(seed: int, zones: int) -> None:
    assert flight_kernel() is not None  # numpy's loops are at hand on the test machines
    got, ref, (paths, entries), (ref_paths, ref_entries) = fly_both(seed, zones)
    assert np.array_equal(paths, ref_paths)
    assert entries == ref_entries
    assert np.array_equal(got.uav_poses, ref.uav_poses)
    assert np.array_equal(got.entered, ref.entered)
    held = ~got.uav_active  # inactive UAVs hold their pose along the whole path
    assert np.array_equal(paths[held], np.repeat(paths[held][:, :1], paths.shape[1], axis=1))


def test_the_cases_enter_zones() -> None:
    # the comparison above covers entries, not only clear paths
    assert any(fly_both(seed, 3)[2][1] for seed in range(8))
