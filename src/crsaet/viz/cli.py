"""``crsaet animate``: a run folder replayed as a GIF or an MP4."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

console = Console(stderr=True)


def register(app: typer.Typer) -> None:
    @app.command()
    def animate(
        run_dir: Annotated[Path, typer.Argument(help="Run folder written by `crsaet run --out`")],
        out: Annotated[Path, typer.Option(help="mission.gif or mission.mp4")] = Path("mission.gif"),
        fps: Annotated[float, typer.Option(help="Frames per second")] = 5.0,
        every: Annotated[int, typer.Option(help="Show every K-th step (and the last)")] = 1,
        uav: Annotated[
            int | None,
            typer.Option(help="Background: this UAV's map (1-based); default the fleet's max"),
        ] = None,
        dpi: Annotated[
            int,
            typer.Option(
                min=20,
                max=400,
                help="Frame resolution (dots per inch; the frame is 6.4 inches square)",
            ),
        ] = 80,
    ) -> None:
        """Animate a run: tracks, headings, footprints, targets true and believed, maps."""
        from crsaet.sim.rundir import load_run
        from crsaet.viz.animation import animate_run

        run = load_run(run_dir)
        res = animate_run(
            run, out, fps=fps, every=every, uav=None if uav is None else uav - 1, dpi=dpi
        )
        note = (
            ""
            if res.background != "none"
            else " (no maps in trajectory.npz: run with --record-maps N for a background)"
        )
        console.print(f"wrote {res.path}: {res.frames} frames, background {res.background}{note}")
