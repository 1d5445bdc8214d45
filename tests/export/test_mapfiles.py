"""GeoJSON and KML exports: valid files whose content matches the run."""

from __future__ import annotations

import itertools
import json
import xml.etree.ElementTree as ET
from datetime import UTC, datetime
from pathlib import Path

import geojson
import numpy as np
import pytest

from crsaet.config import GeoConfig
from crsaet.export.geo import GeoFrame, signed_area
from crsaet.export.mapfiles import iso, run_start, write_geojson, write_kml
from crsaet.sim.rundir import RunData, load_run

GEO = GeoConfig(origin=(-33.8688, 151.2093), x_axis_bearing=60.0, flight_altitude=90.0)
START = datetime(2026, 5, 1, 9, 30, tzinfo=UTC)
NS = {"k": "http://www.opengis.net/kml/2.2", "gx": "http://www.google.com/kml/ext/2.2"}


@pytest.fixture(scope="module")
def run(mission_run: Path) -> RunData:
    return load_run(mission_run)


def test_geojson_is_valid_and_complete(run: RunData, tmp_path: Path) -> None:
    frame = GeoFrame(GEO)
    (path,) = write_geojson(run, frame, tmp_path, START)
    text = path.read_text()
    data = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
    obj = geojson.loads(text)
    assert obj.is_valid, obj.errors()
    assert len(obj["features"]) == len(data["features"])
    feats = data["features"]  # the geojson package rounds coordinates to 6 decimals
    kinds = [f["properties"]["kind"] for f in feats]
    sc = run.scenario
    assert kinds.count("area") == 1
    assert kinds.count("no_fly_zone") == kinds.count("no_fly_margin") == len(sc.no_fly_zones)
    assert kinds.count("uav_track") == sc.n_uavs
    dets = run.detections()
    assert kinds.count("detection") == len(dets) > 0
    for f in feats:
        g = f["geometry"]
        if g["type"] == "Polygon":
            ring = np.array(g["coordinates"][0])
            assert np.array_equal(ring[0], ring[-1]) and signed_area(ring) > 0  # RFC 7946
    zone = next(f for f in feats if f["properties"]["kind"] == "no_fly_zone")
    ring = frame.from_lonlat(np.array(zone["geometry"]["coordinates"][0]))
    r = np.linalg.norm(ring - np.array(sc.no_fly_zones[0].center), axis=1)
    np.testing.assert_allclose(r, sc.no_fly_zones[0].radius, atol=0.01)
    for f in feats:
        p = f["properties"]
        if p["kind"] == "uav_track":
            coords = np.array(f["geometry"]["coordinates"])
            assert coords.shape[1] == 3 and np.all(coords[:, 2] == 90.0)
            assert len(p["times"]) == len(coords) == len(p["elapsed_s"])
            assert p["times"][0] == "2026-05-01T09:30:00.000Z"
            assert np.all(np.diff(p["elapsed_s"]) > 0)
            track = run.uav_track(p["uav"] - 1)
            np.testing.assert_allclose(frame.from_lonlat(coords[:, :2]), track.xy, atol=0.01)
        if p["kind"] == "detection":
            d = next(d for d in dets if d.target + 1 == p["target"])
            assert p["step"] == d.step
            assert p["elapsed_s"] == d.step * sc.step_seconds
            xy = frame.from_lonlat(np.array(f["geometry"]["coordinates"]))
            np.testing.assert_allclose(xy, d.xy, atol=0.01)


def test_kml_tracks_zones_and_detections(run: RunData, tmp_path: Path) -> None:
    frame = GeoFrame(GEO)
    (path,) = write_kml(run, frame, tmp_path, START)
    root = ET.parse(path).getroot()
    assert root.tag == "{http://www.opengis.net/kml/2.2}kml"
    folders = {f.findtext("k:name", namespaces=NS): f for f in root.iter(f"{{{NS['k']}}}Folder")}
    assert set(folders) == {
        "Search area",
        "No-fly zones",
        "UAV tracks",
        "Targets (ground truth)",
        "Detections",
    }
    tracks = folders["UAV tracks"].findall(".//gx:Track", NS)
    assert len(tracks) == run.n_uavs
    for i, trk in enumerate(tracks):
        whens = [w.text for w in trk.findall("k:when", NS)]
        coords = [c.text.split() for c in trk.findall("gx:coord", NS)]  # type: ignore[union-attr]
        angles = trk.findall("gx:angles", NS)
        assert len(whens) == len(coords) == len(angles) == len(run.uav_track(i).t)
        times = [datetime.fromisoformat(w.replace("Z", "+00:00")) for w in whens]  # type: ignore[union-attr]
        assert times[0] == START and all(b > a for a, b in itertools.pairwise(times))
        assert trk.findtext("k:altitudeMode", namespaces=NS) == "relativeToGround"
        ll = np.array([[float(c[0]), float(c[1])] for c in coords])
        assert all(float(c[2]) == 90.0 for c in coords)
        np.testing.assert_allclose(frame.from_lonlat(ll), run.uav_track(i).xy, atol=0.01)
    zones = folders["No-fly zones"].findall(".//k:Polygon", NS)
    assert len(zones) == 2 * len(run.scenario.no_fly_zones)
    points = folders["Detections"].findall(".//k:Placemark", NS)
    assert len(points) == len(run.detections())
    for pm, d in zip(points, run.detections(), strict=True):
        when = pm.findtext("k:TimeStamp/k:when", namespaces=NS)
        assert when == iso(START, d.step * run.scenario.step_seconds)


def test_default_start_is_when_the_run_was_written(run: RunData) -> None:
    start = run_start(run)
    written = datetime.fromtimestamp((run.path / "trajectory.npz").stat().st_mtime, UTC)
    duration = run.steps * run.scenario.step_seconds
    assert abs((written - start).total_seconds() - duration) < 1.0
    naive = run_start(run, datetime(2026, 1, 1, 12, 0))
    assert naive.tzinfo is UTC
