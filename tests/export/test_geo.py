"""Geo-referencing: round trip under 1 cm over 20 km, and agreement with geodesics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pyproj import Geod

from crsaet.config import GeoConfig, Scenario, load_scenario
from crsaet.errors import ExportError
from crsaet.export.geo import GeoFrame, parse_origin, scenario_geo, signed_area
from crsaet.scenarios import resolve

ORIGINS = [(47.3977, 8.5456), (-33.9, 151.2), (69.65, 18.96), (0.0, 179.95), (35.0, -120.0)]
BEARINGS = [90.0, 0.0, 37.5, 270.0]


def _points(radius: float = 20_000.0, n: int = 400) -> np.ndarray:
    rng = np.random.default_rng(7)
    r = radius * np.sqrt(rng.uniform(0, 1, n))
    a = rng.uniform(0, 2 * math.pi, n)
    pts = np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)
    # the extreme ranges too: the ring at 20 km
    edge = radius * np.stack([np.cos(a[:50]), np.sin(a[:50])], axis=-1)
    return np.vstack([pts, edge, [[0.0, 0.0]]])


@pytest.mark.parametrize("origin", ORIGINS)
@pytest.mark.parametrize("bearing", BEARINGS)
def test_round_trip_under_one_centimetre_over_20_km(
    origin: tuple[float, float], bearing: float
) -> None:
    frame = GeoFrame(GeoConfig(origin=origin, x_axis_bearing=bearing))
    xy = _points()
    back = frame.from_lonlat(frame.to_lonlat(xy))
    err = np.linalg.norm(back - xy, axis=1)
    assert err.max() < 0.01


@pytest.mark.parametrize("origin", ORIGINS)
@pytest.mark.parametrize("bearing", BEARINGS)
def test_distance_and_azimuth_from_origin_are_the_geodesic_ones(
    origin: tuple[float, float], bearing: float
) -> None:
    """An independent reference: Geod.inv from the origin gives the local range and bearing."""
    frame = GeoFrame(GeoConfig(origin=origin, x_axis_bearing=bearing))
    xy = _points()[:-1]  # not the origin itself (no azimuth)
    ll = frame.to_lonlat(xy)
    geod = Geod(ellps="WGS84")
    lat0, lon0 = origin
    az, _, dist = geod.inv(np.full(len(ll), lon0), np.full(len(ll), lat0), ll[:, 0], ll[:, 1])
    rng = np.hypot(xy[:, 0], xy[:, 1])
    np.testing.assert_allclose(dist, rng, atol=0.01)
    # local bearing of a point: the x axis' bearing minus its angle from +x (counter-clockwise)
    local = bearing - np.degrees(np.arctan2(xy[:, 1], xy[:, 0]))
    diff = (az - local + 180.0) % 360.0 - 180.0
    # 1e-6 deg at 20 km is 0.35 mm across track
    assert np.abs(diff).max() < 1e-6


def test_axes_point_east_and_north_by_default() -> None:
    frame = GeoFrame(GeoConfig(origin=(47.0, 8.0)))
    (lon_e, lat_e), (lon_n, lat_n) = frame.to_lonlat([[1000.0, 0.0], [0.0, 1000.0]])
    assert lon_e > 8.0 and lat_e == pytest.approx(47.0, abs=1e-4)
    assert lat_n > 47.0 and lon_n == pytest.approx(8.0, abs=1e-12)
    # one km of latitude at 47 deg is about 0.008996 deg (WGS84 meridian radius 6.3677e6 m)
    assert lat_n - 47.0 == pytest.approx(0.0089955, rel=1e-3)


def test_bearing_of_headings() -> None:
    frame = GeoFrame(GeoConfig(origin=(47.0, 8.0), x_axis_bearing=90.0))
    b = frame.bearing_deg([0.0, math.pi / 2, math.pi, -math.pi / 2])
    np.testing.assert_allclose(b, [90.0, 0.0, 270.0, 180.0], atol=1e-12)
    rotated = GeoFrame(GeoConfig(origin=(47.0, 8.0), x_axis_bearing=30.0))
    assert rotated.bearing_deg([math.pi / 2])[0] == pytest.approx(300.0)


def test_rings_are_closed_and_counter_clockwise() -> None:
    frame = GeoFrame(GeoConfig(origin=(47.0, 8.0), x_axis_bearing=200.0))
    ring = frame.circle_lonlat((1000.0, 1000.0), 300.0)
    assert np.array_equal(ring[0], ring[-1])
    assert signed_area(ring) > 0
    area = frame.area_ring(resolve("scenario1"))
    assert signed_area(area) > 0
    # the area's corners come back to the local corners
    corners = frame.from_lonlat(area[[0, 10, 20, 30]])
    assert {tuple(np.round(c).astype(int)) for c in corners} == {
        (0, 0),
        (6000, 0),
        (6000, 6000),
        (0, 6000),
    }


def test_geo_table_in_a_scenario_file_and_hash_unchanged(tmp_path) -> None:
    base = resolve("scenario1")
    text = (
        'name = "field"\n[[uavs]]\nposition = [100.0, 100.0]\n[[targets]]\n'
        "position = [3000.0, 1500.0]\n[geo]\norigin = [47.3977, 8.5456]\n"
        "x_axis_bearing = 45.0\nflight_altitude = 150.0\n"
    )
    p = tmp_path / "field.toml"
    p.write_text(text)
    s = load_scenario(p)
    assert s.geo is not None
    assert s.geo.origin == (47.3977, 8.5456)
    assert s.geo.x_axis_bearing == 45.0 and s.geo.flight_altitude == 150.0
    # placing a scenario on the map does not change its content hash (stored results stay)
    assert s.config_hash() == s.model_copy(update={"geo": None}).config_hash()
    assert base.config_hash() == "f1c5aeaad97d5540"
    geo = base.model_copy(update={"geo": GeoConfig(origin=(10.0, 10.0))})
    assert geo.config_hash() == base.config_hash()


@pytest.mark.parametrize(
    "data",
    [
        {"origin": [91.0, 0.0]},
        {"origin": [0.0, 181.0]},
        {"origin": [89.5, 0.0]},
        {"origin": [0.0, 0.0], "x_axis_bearing": 360.0},
        {"origin": [0.0, 0.0], "flight_altitude": 0.0},
        {"origin": [0.0, 0.0], "bogus": 1},
    ],
)
def test_bad_geo_tables_are_rejected(data: dict[str, object]) -> None:
    from pydantic import ValidationError

    with pytest.raises(ValidationError):
        Scenario.model_validate(
            {"uavs": [{"position": [1, 1]}], "targets": [{"position": [2, 2]}], "geo": data}
        )


def test_parse_origin_and_errors() -> None:
    assert parse_origin(" 47.5, -8.25 ").origin == (47.5, -8.25)
    for bad in ("47.5", "a,b", "95,0", "0,200", "nan,0", "1,2,3"):
        with pytest.raises(ExportError):
            parse_origin(bad)


def test_scenario_geo_precedence() -> None:
    sc = resolve("scenario1")
    with pytest.raises(ExportError, match="--origin"):
        scenario_geo(sc)
    g = scenario_geo(sc, "10,20", altitude=80.0, bearing=10.0)
    assert g.origin == (10.0, 20.0) and g.flight_altitude == 80.0 and g.x_axis_bearing == 10.0
    placed = sc.model_copy(update={"geo": GeoConfig(origin=(1.0, 2.0), x_axis_bearing=33.0)})
    assert scenario_geo(placed).origin == (1.0, 2.0)
    over = scenario_geo(placed, "5,6")
    assert over.origin == (5.0, 6.0) and over.x_axis_bearing == 33.0
    with pytest.raises(ExportError):
        scenario_geo(placed, altitude=-5.0)
