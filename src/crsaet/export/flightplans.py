"""Flight plans an autopilot can fly: MAVLink WPL 110 ``.waypoints`` and QGroundControl ``.plan``.

One file per UAV. The UAV's flown path is thinned to waypoints by
:func:`~crsaet.export.thin.thin_path` (largest cross-track error ``tolerance`` [m], legs
kept out of the no-fly zones), placed on the Earth by a :class:`~crsaet.export.geo.GeoFrame`
and flown at the geo-reference's ``flight_altitude`` [m above home].

Mission items (MAVLink ``MAV_CMD``):

- the home position: the UAV's start point at ``ground_altitude`` [m above mean sea level]
  (WPL: item 0, frame 0 = ``MAV_FRAME_GLOBAL``; QGC: ``plannedHomePosition``);
- one ``MAV_CMD_NAV_WAYPOINT`` (16) per waypoint, frame 3 = ``MAV_FRAME_GLOBAL_RELATIVE_ALT``
  (hold 0 s, the autopilot's default acceptance radius);
- optionally a final ``MAV_CMD_NAV_RETURN_TO_LAUNCH`` (20).

The simulation starts its UAVs airborne, so there is no take-off item: load the plan and
switch to AUTO once airborne (or add a take-off in the ground station).

QGC plans (file format of QGroundControl's developer guide, plan version 1, mission version
2) also carry a geofence: each no-fly zone as an exclusion circle of radius R_w, and the
search area grown by ``fence_margin`` [m] as an inclusion polygon (clockwise); and one rally
point, the UAV's start point at flight altitude. Files are strict JSON (no NaN).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from enum import IntEnum, StrEnum
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.config import GeoConfig
from crsaet.export.geo import GeoFrame
from crsaet.export.thin import thin_path
from crsaet.outputs import replaced
from crsaet.sim.rundir import RunData

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_TYPE_FIXED_WING = 1
QGC_ALTITUDE_MODE_RELATIVE = 1


class Firmware(IntEnum):
    """``MAV_AUTOPILOT`` values for the QGC plan's ``firmwareType``."""

    ARDUPILOT = 3
    PX4 = 12


class FirmwareName(StrEnum):
    ARDUPILOT = "ardupilot"
    PX4 = "px4"


@dataclass(frozen=True)
class PlanOptions:
    """How flight plans are made from a flown path."""

    tolerance: float = 20.0
    """Largest cross-track error [m] between the flown path and the waypoint legs."""
    rtl: bool = True
    """End each mission with ``MAV_CMD_NAV_RETURN_TO_LAUNCH``."""
    firmware: Firmware = Firmware.ARDUPILOT
    """QGC ``firmwareType``."""
    fence_margin: float = 500.0
    """[m] the inclusion fence is the search area grown by this much on every side."""


def uav_waypoints(run: RunData, i: int, tolerance: float) -> NDArray[np.float64]:
    """UAV ``i``'s flown path thinned to waypoints ``(m, 2)`` [m, local frame]."""
    track = run.uav_track(i)
    keep = thin_path(track.xy, tolerance, run.scenario.no_fly_zones)
    return np.asarray(track.xy[keep], dtype=float)


def wpl_text(lonlat: NDArray[np.float64], geo: GeoConfig, *, rtl: bool = True) -> str:
    """MAVLink WPL 110 text: home, then one NAV_WAYPOINT per (lon, lat) row.

    Columns (tab separated): index, current, frame, command, param1-4, latitude, longitude,
    altitude, autocontinue.
    """

    def line(seq: int, cur: int, frame: int, cmd: int, lat: float, lon: float, alt: float) -> str:
        vals = [f"{seq}", f"{cur}", f"{frame}", f"{cmd}", "0", "0", "0", "0"]
        vals += [f"{lat:.8f}", f"{lon:.8f}", f"{alt:.3f}", "1"]
        return "\t".join(vals)

    home_lon, home_lat = lonlat[0]
    lines = ["QGC WPL 110"]
    lines.append(
        line(0, 1, MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT, home_lat, home_lon, geo.ground_altitude)
    )
    for n, (lon, lat) in enumerate(lonlat, start=1):
        lines.append(
            line(
                n,
                0,
                MAV_FRAME_GLOBAL_RELATIVE_ALT,
                MAV_CMD_NAV_WAYPOINT,
                lat,
                lon,
                geo.flight_altitude,
            )
        )
    if rtl:
        lines.append(
            line(len(lonlat) + 1, 0, MAV_FRAME_MISSION, MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0)
        )
    return "\n".join(lines) + "\n"


def _grown_area(run: RunData, margin: float) -> NDArray[np.float64]:
    lx, ly = run.scenario.area.size
    m = margin
    return np.array([[-m, -m], [lx + m, -m], [lx + m, ly + m], [-m, ly + m]], dtype=float)


def qgc_plan(
    run: RunData, i: int, frame: GeoFrame, options: PlanOptions = PlanOptions()
) -> dict[str, Any]:
    """The QGroundControl plan of UAV ``i`` as a JSON-ready mapping."""
    geo = frame.geo
    wps = frame.to_lonlat(uav_waypoints(run, i, options.tolerance))
    alt = float(geo.flight_altitude)
    items: list[dict[str, Any]] = []
    for n, (lon, lat) in enumerate(wps, start=1):
        items.append(
            {
                "AMSLAltAboveTerrain": None,
                "Altitude": alt,
                "AltitudeMode": QGC_ALTITUDE_MODE_RELATIVE,
                "autoContinue": True,
                "command": MAV_CMD_NAV_WAYPOINT,
                "doJumpId": n,
                "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
                "params": [0, 0, 0, None, float(lat), float(lon), alt],
                "type": "SimpleItem",
            }
        )
    if options.rtl:
        items.append(
            {
                "autoContinue": True,
                "command": MAV_CMD_NAV_RETURN_TO_LAUNCH,
                "doJumpId": len(items) + 1,
                "frame": MAV_FRAME_MISSION,
                "params": [0, 0, 0, 0, 0, 0, 0],
                "type": "SimpleItem",
            }
        )
    home_lon, home_lat = wps[0]
    circles = []
    for z in run.scenario.no_fly_zones:
        lon, lat = frame.to_lonlat(np.asarray(z.center, dtype=float))
        circles.append(
            {
                "circle": {"center": [float(lat), float(lon)], "radius": float(z.radius)},
                "inclusion": False,
                "version": 1,
            }
        )
    ring = frame.ring_lonlat(_grown_area(run, options.fence_margin))[:-1][::-1]  # clockwise
    polygons = [
        {
            "inclusion": True,
            "polygon": [[float(lat), float(lon)] for lon, lat in ring],
            "version": 1,
        }
    ]
    return {
        "fileType": "Plan",
        "geoFence": {"circles": circles, "polygons": polygons, "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": float(run.scenario.uav.speed),
            "firmwareType": int(options.firmware),
            "globalPlanAltitudeMode": QGC_ALTITUDE_MODE_RELATIVE,
            "hoverSpeed": 5,
            "items": items,
            "plannedHomePosition": [
                float(home_lat),
                float(home_lon),
                float(geo.ground_altitude),
            ],
            "vehicleType": MAV_TYPE_FIXED_WING,
            "version": 2,
        },
        "rallyPoints": {"points": [[float(home_lat), float(home_lon), alt]], "version": 2},
        "version": 1,
    }


def write_waypoints(
    run: RunData, frame: GeoFrame, out: Path, options: PlanOptions = PlanOptions()
) -> list[Path]:
    """One ``uavN.waypoints`` (WPL 110) per UAV into ``out``."""
    written = []
    for i in range(run.n_uavs):
        lonlat = frame.to_lonlat(uav_waypoints(run, i, options.tolerance))
        p = out / f"uav{i + 1}.waypoints"
        with replaced(p) as part:
            part.write_text(wpl_text(lonlat, frame.geo, rtl=options.rtl), encoding="utf-8")
        written.append(p)
    return written


def write_qgc(
    run: RunData, frame: GeoFrame, out: Path, options: PlanOptions = PlanOptions()
) -> list[Path]:
    """One ``uavN.plan`` (QGroundControl) per UAV into ``out``."""
    written = []
    for i in range(run.n_uavs):
        plan = qgc_plan(run, i, frame, options)
        p = out / f"uav{i + 1}.plan"
        with replaced(p) as part:
            part.write_text(json.dumps(plan, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        written.append(p)
    return written
