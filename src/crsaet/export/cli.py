"""``crsaet export``: a run folder as flight plans and maps (WGS84)."""

from __future__ import annotations

from datetime import datetime
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

console = Console(stderr=True)


class ExportFormat(StrEnum):
    WAYPOINTS = "waypoints"
    GEOJSON = "geojson"
    KML = "kml"
    QGC = "qgc"


def _out_dir(out: Path) -> Path:
    import os

    from crsaet.errors import ExportError

    if out.exists() and not out.is_dir():
        raise ExportError(f"--out {out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ExportError(f"--out {out}: cannot create the folder ({exc.strerror})") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise ExportError(f"--out {out}: the folder is not writable")
    return out


def _start_time(text: str | None) -> datetime | None:
    from crsaet.errors import ExportError

    if text is None:
        return None
    try:
        return datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise ExportError(
            f"--start-time {text!r}: expected an ISO 8601 time, e.g. 2026-05-01T09:30:00Z"
        ) from None


def register(app: typer.Typer) -> None:
    @app.command()
    def export(
        run_dir: Annotated[Path, typer.Argument(help="Run folder written by `crsaet run --out`")],
        format: Annotated[
            ExportFormat, typer.Option("--format", "-f", help="waypoints | geojson | kml | qgc")
        ],
        out: Annotated[Path, typer.Option(help="Output folder")],
        origin: Annotated[
            str | None,
            typer.Option(
                help="LAT,LON (degrees) of the local origin, when the scenario has no geo table"
            ),
        ] = None,
        altitude: Annotated[
            float | None,
            typer.Option(help="Flight altitude, m above home (default: the geo table's, 120)"),
        ] = None,
        bearing: Annotated[
            float | None,
            typer.Option(
                help="Bearing of the x axis, degrees from north (default: the geo table's, 90)"
            ),
        ] = None,
        tolerance: Annotated[
            float,
            typer.Option(min=0.001, help="Plans: largest cross-track error (m) of the thinning"),
        ] = 20.0,
        rtl: Annotated[bool, typer.Option(help="Plans: end with return-to-launch")] = True,
        firmware: Annotated[str, typer.Option(help="QGC plan firmware: ardupilot | px4")] = (
            "ardupilot"
        ),
        start_time: Annotated[
            str | None,
            typer.Option(help="Mission start, ISO 8601 (default: when the run was written)"),
        ] = None,
    ) -> None:
        """Export a run as autopilot flight plans (waypoints, qgc) or maps (geojson, kml)."""
        from crsaet.errors import ExportError
        from crsaet.export.flightplans import Firmware, PlanOptions, write_qgc, write_waypoints
        from crsaet.export.geo import GeoFrame, scenario_geo
        from crsaet.export.mapfiles import run_start, write_geojson, write_kml
        from crsaet.sim.rundir import load_run

        firmwares = {"ardupilot": Firmware.ARDUPILOT, "px4": Firmware.PX4}
        if firmware not in firmwares:
            raise ExportError(f"--firmware {firmware!r}: expected ardupilot or px4")
        run = load_run(run_dir)
        frame = GeoFrame(scenario_geo(run.scenario, origin, altitude=altitude, bearing=bearing))
        start = _start_time(start_time)
        dest = _out_dir(out)
        options = PlanOptions(tolerance=tolerance, rtl=rtl, firmware=firmwares[firmware])
        if format is ExportFormat.WAYPOINTS:
            files = write_waypoints(run, frame, dest, options)
        elif format is ExportFormat.QGC:
            files = write_qgc(run, frame, dest, options)
        elif format is ExportFormat.GEOJSON:
            files = write_geojson(run, frame, dest, run_start(run, start))
        else:
            files = write_kml(run, frame, dest, run_start(run, start))
        lat, lon = frame.geo.origin
        console.print(
            f"wrote {len(files)} file(s) to {dest} (origin {lat:.6f}, {lon:.6f}; "
            f"x axis at {frame.geo.x_axis_bearing:g} deg)"
        )
