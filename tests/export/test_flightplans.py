"""Flight plans: WPL files that pymavlink loads, QGC plans, thinning within its tolerance."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavwp

from crsaet.config import GeoConfig, NoFlyZoneConfig
from crsaet.export.flightplans import (
    PlanOptions,
    qgc_plan,
    uav_waypoints,
    write_qgc,
    write_waypoints,
)
from crsaet.export.geo import GeoFrame
from crsaet.export.thin import cross_track_error, point_segment_distance, thin_path
from crsaet.sim.rundir import RunData, load_run

GEO = GeoConfig(origin=(47.3977, 8.5456), ground_altitude=488.0, flight_altitude=150.0)


@pytest.fixture(scope="module")
def run(mission_run: Path) -> RunData:
    return load_run(mission_run)


# --------------------------------------------------------------------------- thinning
def test_thinning_keeps_the_tolerance_on_the_real_paths(run: RunData) -> None:
    for tol in (5.0, 20.0, 60.0):
        for i in range(run.n_uavs):
            track = run.uav_track(i)
            keep = thin_path(track.xy, tol)
            assert keep[0] == 0 and keep[-1] == len(track.xy) - 1
            assert np.all(np.diff(keep) > 0)
            assert cross_track_error(track.xy, keep) <= tol + 1e-9
            # thinning does thin: Dubins arcs at 125 m per step need few points at 20 m
            if tol >= 20.0:
                assert len(keep) < 0.5 * len(track.xy)


def test_thinning_is_tight() -> None:
    """A looser tolerance never keeps more points, and a straight line keeps its ends only."""
    line = np.stack([np.linspace(0, 1000, 50), np.linspace(0, 500, 50)], axis=-1)
    assert thin_path(line, 0.01).tolist() == [0, 49]
    t = np.linspace(0, 2 * math.pi, 200)
    arc = np.stack([300 * np.cos(t), 300 * np.sin(t)], axis=-1)
    counts = [len(thin_path(arc, tol)) for tol in (1.0, 5.0, 20.0, 80.0)]
    assert counts == sorted(counts, reverse=True)
    # a chord of a circle of radius R with sagitta e spans 2 acos(1 - e/R): at least that many
    for tol in (1.0, 20.0):
        need = 2 * math.pi / (2 * math.acos(1 - tol / 300))
        assert len(thin_path(arc, tol)) - 1 >= math.floor(need)


def test_thinned_legs_stay_out_of_zones() -> None:
    # a path that bends round a zone: with a large tolerance the chord would cut the zone
    t = np.linspace(math.pi, 0.0, 60)
    path = np.stack([1000 + 420 * np.cos(t), 1000 + 420 * np.sin(t)], axis=-1)
    zone = NoFlyZoneConfig(center=(1000.0, 1000.0), radius=300.0)
    loose = thin_path(path, 500.0)
    assert loose.tolist() == [0, 59]  # the chord through the zone
    guarded = thin_path(path, 500.0, [zone])
    c = np.array([1000.0, 1000.0])
    for a, b in itertools.pairwise(guarded):
        assert point_segment_distance(c[None], path[a], path[b])[0] >= 300.0
    assert cross_track_error(path, guarded) <= 500.0


def test_thin_rejects_non_positive_tolerance() -> None:
    with pytest.raises(ValueError):
        thin_path(np.zeros((3, 2)), 0.0)


# --------------------------------------------------------------------------- WPL
def test_waypoint_files_load_in_pymavlink(run: RunData, tmp_path: Path) -> None:
    frame = GeoFrame(GEO)
    files = write_waypoints(run, frame, tmp_path, PlanOptions(tolerance=20.0))
    assert [f.name for f in files] == [f"uav{i + 1}.waypoints" for i in range(run.n_uavs)]
    for i, f in enumerate(files):
        assert f.read_text().splitlines()[0] == "QGC WPL 110"
        loader = mavwp.MAVWPLoader()
        n = loader.load(str(f))
        wps = uav_waypoints(run, i, 20.0)
        assert n == len(wps) + 2  # home, the waypoints, return-to-launch
        items = [loader.wp(k) for k in range(loader.count())]
        assert [w.seq for w in items] == list(range(n))
        home, legs, last = items[0], items[1:-1], items[-1]
        assert (home.frame, home.command) == (0, 16)
        assert home.z == pytest.approx(488.0)
        assert all((w.command, w.frame, w.autocontinue) == (16, 3, 1) for w in legs)
        assert all(w.z == pytest.approx(150.0) for w in legs)
        assert last.command == 20
        # positions come back to the thinned local path (8 decimals: about 1 mm)
        back = frame.from_lonlat([[w.y, w.x] for w in legs])
        np.testing.assert_allclose(back, wps, atol=0.01)
        start = run.uav_track(i).xy[0]
        np.testing.assert_allclose(frame.from_lonlat([[home.y, home.x]])[0], start, atol=0.01)


def test_waypoints_without_rtl(run: RunData, tmp_path: Path) -> None:
    write_waypoints(run, GeoFrame(GEO), tmp_path, PlanOptions(rtl=False))
    loader = mavwp.MAVWPLoader()
    loader.load(str(tmp_path / "uav1.waypoints"))
    assert all(loader.wp(k).command == 16 for k in range(loader.count()))


# --------------------------------------------------------------------------- QGC
def test_qgc_plan_structure(run: RunData, tmp_path: Path) -> None:
    frame = GeoFrame(GEO)
    files = write_qgc(run, frame, tmp_path, PlanOptions(tolerance=20.0))
    assert len(files) == run.n_uavs
    sc = run.scenario
    for i, f in enumerate(files):
        text = f.read_text()
        plan = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
        assert plan["fileType"] == "Plan" and plan["version"] == 1
        assert plan["groundStation"] == "QGroundControl"
        m = plan["mission"]
        assert m["version"] == 2 and m["vehicleType"] == 1 and m["firmwareType"] == 3
        assert m["cruiseSpeed"] == sc.uav.speed
        assert m["globalPlanAltitudeMode"] == 1
        items = m["items"]
        wps = uav_waypoints(run, i, 20.0)
        assert len(items) == len(wps) + 1
        assert [it["doJumpId"] for it in items] == list(range(1, len(items) + 1))
        nav = items[:-1]
        assert all(it["type"] == "SimpleItem" and it["command"] == 16 for it in nav)
        assert all(it["frame"] == 3 and it["Altitude"] == 150.0 for it in nav)
        assert all(len(it["params"]) == 7 and it["params"][6] == 150.0 for it in nav)
        latlon = np.array([it["params"][4:6] for it in nav])
        np.testing.assert_allclose(frame.from_lonlat(latlon[:, ::-1]), wps, atol=0.01)
        assert items[-1]["command"] == 20
        home = m["plannedHomePosition"]
        assert home[:2] == pytest.approx(latlon[0].tolist()) and home[2] == 488.0
        fence = plan["geoFence"]
        assert fence["version"] == 2
        assert len(fence["circles"]) == len(sc.no_fly_zones)
        for c, z in zip(fence["circles"], sc.no_fly_zones, strict=True):
            assert c["inclusion"] is False and c["circle"]["radius"] == z.radius
            lat, lon = c["circle"]["center"]
            np.testing.assert_allclose(frame.from_lonlat([[lon, lat]])[0], z.center, atol=0.01)
        (poly,) = fence["polygons"]
        ring = np.array(poly["polygon"])[:, ::-1]
        from crsaet.export.geo import signed_area

        assert poly["inclusion"] is True and signed_area(ring) < 0  # clockwise
        local = frame.from_lonlat(ring)
        lx, ly = sc.area.size
        assert local[:, 0].min() == pytest.approx(-500.0, abs=0.01)
        assert local[:, 1].max() == pytest.approx(ly + 500.0, abs=0.01)
        assert local[:, 0].max() == pytest.approx(lx + 500.0, abs=0.01)
        # every waypoint lies inside the inclusion fence
        assert np.all((wps > -500.0) & (wps < np.array([lx, ly]) + 500.0))
        (rally,) = plan["rallyPoints"]["points"]
        assert plan["rallyPoints"]["version"] == 2 and rally[2] == 150.0


def test_qgc_plan_px4_and_no_rtl(run: RunData) -> None:
    from crsaet.export.flightplans import Firmware

    plan = qgc_plan(run, 0, GeoFrame(GEO), PlanOptions(firmware=Firmware.PX4, rtl=False))
    assert plan["mission"]["firmwareType"] == 12
    assert all(it["command"] == 16 for it in plan["mission"]["items"])
