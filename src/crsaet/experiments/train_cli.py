"""``crsaet train-predictor``: train the learned predictor's weights (extra ``[learn]``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape

console = Console()


def register(app: typer.Typer) -> None:
    """Add the ``train-predictor`` command to ``app``."""

    @app.command("train-predictor")
    def train_predictor(
        out: Annotated[
            Path, typer.Option(help="Weights file to write (.npz, and .json beside)")
        ] = Path("learned-v1.npz"),
        sdd_root: Annotated[
            Path | None,
            typer.Option(help="SDD root folder (default: $CRSAET_SDD_ROOT)"),
        ] = None,
        sim_chases: Annotated[int, typer.Option(min=0, help="Simulated chases (seeds 1000+)")] = 24,
        sdd_chases: Annotated[int, typer.Option(min=0, help="SDD chases (segments 50+)")] = 24,
        epochs: Annotated[int, typer.Option(min=1, help="Training epochs")] = 12,
        seed: Annotated[
            int, typer.Option(min=0, help="Seed of the draws and the initial weights")
        ] = 0,
    ) -> None:
        """Train the learned predictor on simulated evasive chases and SDD tracks kept apart
        from the evaluation; the defaults reproduce the shipped learned-v1 weights."""
        from crsaet.errors import CrsAetError
        from crsaet.experiments.prediction_cli import sdd_root as find_sdd_root
        from crsaet.experiments.train_predictor import TrainConfig, _torch, run_training

        if out.suffix != ".npz":
            raise CrsAetError(f"--out {out}: the weights file must end in .npz")
        if out.exists() and out.is_dir():
            raise CrsAetError(f"--out {out}: is a folder; give a file path ending in .npz")
        _torch()
        source = str(find_sdd_root(sdd_root)) if sdd_chases else None
        cfg = TrainConfig(sim_chases=sim_chases, sdd_chases=sdd_chases, epochs=epochs, seed=seed)
        meta = run_training(
            cfg, out, source, log=lambda m: console.print(escape(m), highlight=False)
        )
        console.print(
            escape(
                f"weights written to {out} ({meta['samples']} windows, training hash "
                f"{meta['training_hash'][:16]}, {meta['seconds']} s)"
            ),
            highlight=False,
        )
