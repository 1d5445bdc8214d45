"""Maps of a run: GeoJSON (RFC 7946) and KML (Google Earth), both in WGS84.

Both hold the same content:

- the search area and each no-fly zone (radius R_w, and its cost margin R_all) as polygons;
- each UAV's flown track at the flight altitude [m above ground], with a time per sample;
- each target's true track (a step-end sample each step it was active);
- each detection as a point at the target's position when it was confirmed.

Times are UTC: mission time t [s] is added to ``start`` (the run's start instant). GeoJSON has
no time type: a track's ``times`` property lists one ISO 8601 instant per coordinate and
``elapsed_s`` the mission time (the convention of GPX converters such as togeojson's
``coordTimes``). KML tracks are ``gx:Track`` elements (one ``when`` and one ``gx:coord`` per
sample, headings as ``gx:angles``), so Google Earth's time slider replays the mission; the
detections carry a ``TimeStamp``.
"""

from __future__ import annotations

import json
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.errors import ExportError
from crsaet.export.geo import GeoFrame
from crsaet.outputs import replaced
from crsaet.sim.rundir import RunData, Track

DECIMALS = 8
"""Decimal places of exported degrees (1e-8 deg is about 1 mm)."""


def iso(start: datetime, seconds: float) -> str:
    """``start + seconds`` as an ISO 8601 UTC instant, to the millisecond."""
    t = start + timedelta(seconds=float(seconds))
    return t.astimezone(UTC).strftime("%Y-%m-%dT%H:%M:%S.") + f"{t.microsecond // 1000:03d}Z"


def run_start(run: RunData, start: datetime | None = None) -> datetime:
    """The instant the mission started: ``start`` if given (naive = UTC), else the time the
    run's ``trajectory.npz`` was written minus the mission's duration, to the second."""
    if start is not None:
        return start if start.tzinfo else start.replace(tzinfo=UTC)
    written = (run.path / "trajectory.npz").stat().st_mtime
    t = datetime.fromtimestamp(written, UTC).replace(microsecond=0)
    return t - timedelta(seconds=run.steps * run.scenario.step_seconds)


def _coords(frame: GeoFrame, xy: NDArray[np.float64], alt: float | None) -> list[list[float]]:
    ll = np.round(frame.to_lonlat(xy), DECIMALS)
    if alt is None:
        return [[float(a), float(b)] for a, b in ll]
    return [[float(a), float(b), float(alt)] for a, b in ll]


def _ring(ring: NDArray[np.float64]) -> list[list[float]]:
    return [[float(a), float(b)] for a, b in np.round(ring, DECIMALS)]


def _line(track: Track) -> Track:
    """A track a LineString can hold (at least two positions)."""
    if track.xy.shape[0] >= 2:
        return track
    xy = np.vstack([track.xy, track.xy])
    return Track(xy, np.repeat(track.heading, 2), np.repeat(track.t, 2))


# --------------------------------------------------------------------------- GeoJSON
def geojson_collection(run: RunData, frame: GeoFrame, start: datetime) -> dict[str, Any]:
    """The run as a GeoJSON FeatureCollection mapping."""
    sc = run.scenario
    alt = frame.geo.flight_altitude
    feats: list[dict[str, Any]] = []

    def feature(geometry: dict[str, Any], props: dict[str, Any]) -> None:
        feats.append({"type": "Feature", "geometry": geometry, "properties": props})

    feature(
        {"type": "Polygon", "coordinates": [_ring(frame.area_ring(sc))]},
        {"kind": "area", "name": sc.name, "size_m": list(sc.area.size)},
    )
    for f, z in enumerate(sc.no_fly_zones):
        for kind, r in (("no_fly_zone", z.radius), ("no_fly_margin", z.cost_radius)):
            feature(
                {"type": "Polygon", "coordinates": [_ring(frame.circle_lonlat(z.center, r))]},
                {"kind": kind, "zone": f + 1, "radius_m": r},
            )
    fails = {i: u.fails_at for i, u in enumerate(sc.uavs)}
    for i in range(run.n_uavs):
        tr = _line(run.uav_track(i))
        feature(
            {"type": "LineString", "coordinates": _coords(frame, tr.xy, alt)},
            {
                "kind": "uav_track",
                "uav": i + 1,
                "altitude_m": alt,
                "fails_at": fails[i],
                "times": [iso(start, t) for t in tr.t],
                "elapsed_s": [round(float(t), 3) for t in tr.t],
                "bearing_deg": [
                    round(float(b), 2) for b in np.nan_to_num(frame.bearing_deg(tr.heading))
                ],
            },
        )
    for j in range(sc.n_targets):
        tt = run.target_track(j)
        if tt is None:
            continue
        tt = _line(tt)
        feature(
            {"type": "LineString", "coordinates": _coords(frame, tt.xy, None)},
            {
                "kind": "target_track",
                "target": j + 1,
                "times": [iso(start, t) for t in tt.t],
                "elapsed_s": [round(float(t), 3) for t in tt.t],
            },
        )
    for d in run.detections():
        t = d.step * sc.step_seconds
        feature(
            {"type": "Point", "coordinates": _coords(frame, d.xy[None, :], None)[0]},
            {
                "kind": "detection",
                "target": d.target + 1,
                "step": d.step,
                "time": iso(start, t),
                "elapsed_s": t,
            },
        )
    return {"type": "FeatureCollection", "features": feats}


def write_geojson(run: RunData, frame: GeoFrame, out: Path, start: datetime) -> list[Path]:
    """``mission.geojson`` into ``out`` (strict JSON, checked with the geojson package)."""
    data = geojson_collection(run, frame, start)
    text = json.dumps(data, allow_nan=False)
    try:
        import geojson
    except ModuleNotFoundError:
        raise ExportError(
            "GeoJSON export needs the geojson package; install the export extra: "
            "python3 -m pip install 'crs-aet[export]'"
        ) from None
    obj = geojson.loads(text)
    if not obj.is_valid:
        raise AssertionError(f"bug: invalid GeoJSON written: {obj.errors()}")
    p = out / "mission.geojson"
    with replaced(p) as part:
        part.write_text(text + "\n", encoding="utf-8")
    return [p]


# --------------------------------------------------------------------------- KML
def _simplekml() -> Any:
    try:
        import simplekml
    except ModuleNotFoundError:
        raise ExportError(
            "KML export needs simplekml; install the export extra: "
            "python3 -m pip install 'crs-aet[export]'"
        ) from None
    return simplekml


def kml_document(run: RunData, frame: GeoFrame, start: datetime) -> Any:
    """The run as a ``simplekml.Kml`` document."""
    sk = _simplekml()
    sc = run.scenario
    alt = frame.geo.flight_altitude
    kml = sk.Kml(name=f"{sc.name} - {run.result.get('method', 'run')}")
    area = kml.newfolder(name="Search area")
    border = [tuple(p) for p in _ring(frame.area_ring(sc))]
    pol = area.newpolygon(name=sc.name, outerboundaryis=border)
    pol.style.polystyle.fill = 0
    pol.style.linestyle.color = sk.Color.white
    pol.style.linestyle.width = 2
    zones = kml.newfolder(name="No-fly zones")
    for f, z in enumerate(sc.no_fly_zones):
        for label, r, colour in (
            ("zone", z.radius, sk.Color.changealphaint(140, sk.Color.red)),
            ("margin", z.cost_radius, sk.Color.changealphaint(50, sk.Color.red)),
        ):
            zp = zones.newpolygon(
                name=f"no-fly {label} {f + 1} ({r:g} m)",
                outerboundaryis=[tuple(p) for p in _ring(frame.circle_lonlat(z.center, r))],
            )
            zp.style.polystyle.color = colour
            zp.style.linestyle.color = sk.Color.red
    palette = [sk.Color.cyan, sk.Color.yellow, sk.Color.lime, sk.Color.orange, sk.Color.magenta]
    uavs = kml.newfolder(name="UAV tracks")
    for i in range(run.n_uavs):
        tr = run.uav_track(i)
        trk = uavs.newgxtrack(name=f"UAV {i + 1}")
        trk.altitudemode = sk.AltitudeMode.relativetoground
        trk.newwhen([iso(start, t) for t in tr.t])
        trk.newgxcoord([tuple(c) for c in _coords(frame, tr.xy, alt)])
        bearings = np.nan_to_num(frame.bearing_deg(tr.heading))
        trk.newgxangle([(round(float(b), 2), 0, 0) for b in bearings])
        trk.style.linestyle.color = palette[i % len(palette)]
        trk.style.linestyle.width = 3
    targets = kml.newfolder(name="Targets (ground truth)")
    for j in range(sc.n_targets):
        tt = run.target_track(j)
        if tt is None:
            continue
        trk = targets.newgxtrack(name=f"T{j + 1}")
        trk.altitudemode = sk.AltitudeMode.clamptoground
        trk.newwhen([iso(start, t) for t in tt.t])
        trk.newgxcoord([(c[0], c[1], 0.0) for c in _coords(frame, tt.xy, None)])
        trk.style.linestyle.color = sk.Color.white
    dets = kml.newfolder(name="Detections")
    for d in run.detections():
        lon, lat = _coords(frame, d.xy[None, :], None)[0]
        pt = dets.newpoint(name=f"T{d.target + 1} found at step {d.step}", coords=[(lon, lat)])
        pt.timestamp.when = iso(start, d.step * sc.step_seconds)
        pt.style.iconstyle.color = sk.Color.gold
    return kml


def write_kml(run: RunData, frame: GeoFrame, out: Path, start: datetime) -> list[Path]:
    """``mission.kml`` into ``out``."""
    p = out / "mission.kml"
    with replaced(p) as part:
        kml_document(run, frame, start).save(str(part))
    return [p]
