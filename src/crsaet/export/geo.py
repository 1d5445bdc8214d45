"""Geo-referencing: local metres of a scenario <-> WGS84 latitude and longitude.

The local frame (SPEC §0: x, y in metres, origin at the area's south-west corner) is placed on
the Earth by a :class:`~crsaet.config.GeoConfig`: its origin (0, 0) at ``origin`` and its +x
axis along the compass bearing ``x_axis_bearing``. Points go through an azimuthal-equidistant
projection on the WGS84 ellipsoid centred on the origin (PROJ ``aeqd``): distance and azimuth
from the origin are exact (geodesic), and over a 20 km mission area the scale error elsewhere
stays below 1e-6.

Let beta be the bearing of +x (clockwise from true north). The projection's (east, north)
and the local (x, y) are related by the rotation

    east  = x sin(beta) - y cos(beta)        x = east sin(beta) + north cos(beta)
    north = x cos(beta) + y sin(beta)        y = -east cos(beta) + north sin(beta)

so that with beta = 90 deg x is east and y is north.

Example:
    >>> from crsaet.config import GeoConfig
    >>> frame = GeoFrame(GeoConfig(origin=(47.0, 8.0)))
    >>> lon, lat = frame.to_lonlat([[0.0, 1000.0]])[0]
    >>> round(float(lat), 5), round(float(lon), 5)
    (47.009, 8.0)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crsaet.config import GeoConfig, Scenario
from crsaet.errors import ExportError

FloatArray = NDArray[np.float64]


def _pyproj() -> Any:
    try:
        import pyproj
    except ModuleNotFoundError:
        raise ExportError(
            "geo-referencing needs pyproj; install the export extra: "
            "python3 -m pip install 'crs-aet[export]'"
        ) from None
    return pyproj


class GeoFrame:
    """The transform between one scenario's local frame and WGS84.

    Args:
        geo: the scenario's geo-reference.
    """

    def __init__(self, geo: GeoConfig) -> None:
        pyproj = _pyproj()
        self.geo = geo
        lat0, lon0 = geo.origin
        self.lat0, self.lon0 = float(lat0), float(lon0)
        crs = pyproj.CRS.from_proj4(
            f"+proj=aeqd +lat_0={self.lat0!r} +lon_0={self.lon0!r} +x_0=0 +y_0=0 "
            "+datum=WGS84 +units=m +no_defs"
        )
        self._fwd = pyproj.Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
        self._inv = pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True)
        b = math.radians(geo.x_axis_bearing)
        self._sin, self._cos = math.sin(b), math.cos(b)

    # ------------------------------------------------------------------ points
    def to_lonlat(self, xy: ArrayLike) -> FloatArray:
        """Local points ``(..., 2)`` [m] -> ``(..., 2)`` (longitude, latitude) [deg]."""
        p = np.asarray(xy, dtype=float)
        x, y = p[..., 0], p[..., 1]
        east = x * self._sin - y * self._cos
        north = x * self._cos + y * self._sin
        lon, lat = self._fwd.transform(east, north)
        return np.stack([np.asarray(lon, dtype=float), np.asarray(lat, dtype=float)], axis=-1)

    def from_lonlat(self, lonlat: ArrayLike) -> FloatArray:
        """(longitude, latitude) ``(..., 2)`` [deg] -> local points ``(..., 2)`` [m]."""
        q = np.asarray(lonlat, dtype=float)
        east, north = self._inv.transform(q[..., 0], q[..., 1])
        east = np.asarray(east, dtype=float)
        north = np.asarray(north, dtype=float)
        x = east * self._sin + north * self._cos
        y = -east * self._cos + north * self._sin
        return np.stack([x, y], axis=-1)

    def bearing_deg(self, heading: ArrayLike) -> FloatArray:
        """Local headings [rad, counter-clockwise from +x] -> compass bearings [deg, 0-360).

        The meridian convergence inside the area (under 0.2 deg over 10 km at mid latitudes)
        is neglected: the bearing is the one at the origin.
        """
        h = np.degrees(np.asarray(heading, dtype=float))
        return np.asarray(np.mod(self.geo.x_axis_bearing - h, 360.0), dtype=float)

    # ------------------------------------------------------------------ shapes
    def circle_lonlat(self, center: tuple[float, float], radius: float, n: int = 72) -> FloatArray:
        """A closed ring ``(n + 1, 2)`` of (lon, lat) around a local circle, counter-clockwise
        on the map (the GeoJSON exterior-ring orientation)."""
        t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
        xy = np.stack([center[0] + radius * np.cos(t), center[1] + radius * np.sin(t)], axis=-1)
        return self.ring_lonlat(xy)

    def ring_lonlat(self, xy: ArrayLike) -> FloatArray:
        """A local polygon ``(n, 2)`` -> a closed (lon, lat) ring, counter-clockwise on the map."""
        ll = self.to_lonlat(xy)
        ll = np.vstack([ll, ll[:1]])
        if signed_area(ll) < 0.0:
            ll = ll[::-1]
        return ll

    def area_ring(self, scenario: Scenario, per_side: int = 10) -> FloatArray:
        """The search area's border as a closed (lon, lat) ring, each side densified."""
        lx, ly = scenario.area.size
        t = np.linspace(0.0, 1.0, per_side, endpoint=False)
        sides = [
            np.stack([t * lx, np.zeros_like(t)], axis=-1),
            np.stack([np.full_like(t, lx), t * ly], axis=-1),
            np.stack([(1 - t) * lx, np.full_like(t, ly)], axis=-1),
            np.stack([np.zeros_like(t), (1 - t) * ly], axis=-1),
        ]
        return self.ring_lonlat(np.vstack(sides))


def signed_area(ring: ArrayLike) -> float:
    """Shoelace area of a planar ring (positive when counter-clockwise)."""
    r = np.asarray(ring, dtype=float)
    x, y = r[:, 0], r[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def parse_origin(text: str) -> GeoConfig:
    """``"LAT,LON"`` (decimal degrees) -> a :class:`GeoConfig` with default bearing and altitudes.

    Raises:
        ExportError: when the text is not two finite numbers in range.
    """
    from pydantic import ValidationError

    parts = [p.strip() for p in text.split(",")]
    try:
        if len(parts) != 2:
            raise ValueError
        lat, lon = (float(p) for p in parts)
    except ValueError:
        raise ExportError(
            f"--origin {text!r}: expected LAT,LON in decimal degrees, e.g. 47.3977,8.5456"
        ) from None
    if not (math.isfinite(lat) and -90.0 <= lat <= 90.0):
        raise ExportError(f"--origin {text!r}: latitude {lat} is not within -90 to 90 degrees")
    if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
        raise ExportError(f"--origin {text!r}: longitude {lon} is not within -180 to 180 degrees")
    try:
        return GeoConfig(origin=(lat, lon))
    except ValidationError as exc:
        msgs = "; ".join(e["msg"].removeprefix("Value error, ") for e in exc.errors())
        raise ExportError(f"--origin {text!r}: {msgs}") from None


def scenario_geo(
    scenario: Scenario,
    origin: str | None = None,
    *,
    altitude: float | None = None,
    bearing: float | None = None,
) -> GeoConfig:
    """The geo-reference to use: ``origin`` (``"LAT,LON"``) if given, else the scenario's.

    ``altitude`` and ``bearing`` override the flight altitude [m above home] and the x-axis
    bearing [deg].

    Raises:
        ExportError: when neither gives an origin.
    """
    if origin is not None:
        geo = parse_origin(origin)
        if scenario.geo is not None:
            geo = geo.model_copy(
                update={
                    "x_axis_bearing": scenario.geo.x_axis_bearing,
                    "ground_altitude": scenario.geo.ground_altitude,
                    "flight_altitude": scenario.geo.flight_altitude,
                }
            )
    elif scenario.geo is not None:
        geo = scenario.geo
    else:
        raise ExportError(
            f"scenario {scenario.name!r} is not geo-referenced; give the local origin with "
            "--origin LAT,LON, or add a geo table to the scenario (origin = lat, lon in "
            "degrees)"
        )
    update: dict[str, float] = {}
    if altitude is not None:
        update["flight_altitude"] = altitude
    if bearing is not None:
        update["x_axis_bearing"] = bearing
    if update:
        from pydantic import ValidationError

        try:
            geo = GeoConfig.model_validate({**geo.model_dump(), **update})
        except ValidationError as exc:
            msgs = "; ".join(
                f"{'.'.join(str(x) for x in e['loc'])}: {e['msg']}" for e in exc.errors()
            )
            raise ExportError(f"invalid geo option: {msgs}") from None
    return geo
