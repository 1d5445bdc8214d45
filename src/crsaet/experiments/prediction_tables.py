"""The prediction study's rows pooled over seeds, and the tables they print (Tables 9-11)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.experiments.prediction_chase import StudySettings, Variant
from crsaet.experiments.prediction_scoring import VariantRun
from crsaet.outputs import write_text


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class StudyRow:
    """The metrics of one variant, pooled over every UAV, scored step and seed.

    Attributes:
        label, table: row label and its table.
        direction_accuracy: [%].
        rmse_1, rmse_3: 1- and 3-step position RMSE [m].
        localisation: mean localisation error [m] of the tracks.
        convergence: mean probability convergence step (censored at K).
        converged: seeds that converged.
        mass: coverage efficiency [%]: mean share of the prior's belief on the target.
        samples: number of scored predictions.
        seed_*: the same metrics per seed.
    """

    label: str
    table: str
    direction_accuracy: float
    rmse_1: float
    rmse_3: float
    localisation: float
    convergence: float
    converged: int
    mass: float
    samples: int
    seed_accuracy: tuple[float, ...]
    seed_rmse_1: tuple[float, ...]
    seed_rmse_3: tuple[float, ...]
    seed_localisation: tuple[float, ...]
    seed_convergence: tuple[float, ...]
    seed_mass: tuple[float, ...]

    def ci95(self, values: Sequence[float]) -> float:
        """Half-width of a normal 95% interval of the mean over seeds."""
        v = np.asarray(values, dtype=float)
        return float(1.96 * v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else float("nan")


def make_row(variant: Variant, runs: Sequence[VariantRun], steps: int) -> StudyRow:
    e1 = np.concatenate([r.error_1 for r in runs])
    e3 = np.concatenate([r.error_3 for r in runs])
    hits = np.concatenate([r.correct for r in runs])
    conv = [float(r.converged) if r.converged is not None else float(steps) for r in runs]
    return StudyRow(
        label=variant.label,
        table=variant.table,
        direction_accuracy=100.0 * float(hits.mean()) if hits.size else float("nan"),
        rmse_1=_rmse(e1),
        rmse_3=_rmse(e3),
        localisation=float(np.concatenate([r.localisation for r in runs]).mean()),
        convergence=float(np.mean(conv)),
        converged=sum(r.converged is not None for r in runs),
        mass=100.0 * float(np.concatenate([r.mass for r in runs]).mean()),
        samples=int(e1.size),
        seed_accuracy=tuple(100.0 * float(r.correct.mean()) for r in runs),
        seed_rmse_1=tuple(_rmse(r.error_1) for r in runs),
        seed_rmse_3=tuple(_rmse(r.error_3) for r in runs),
        seed_localisation=tuple(float(r.localisation.mean()) for r in runs),
        seed_convergence=tuple(conv),
        seed_mass=tuple(100.0 * float(r.mass.mean()) for r in runs),
    )


@dataclass
class PredictionStudyResult:
    """The study's rows with the settings that produced them."""

    rows: list[StudyRow]
    seeds: tuple[int, ...]
    settings: StudySettings
    evasion_share: float
    """Share of the scored moves that were evasions [0, 1]."""
    elapsed: float
    """Wall time [s]."""
    snapshots: dict[str, dict[tuple[int, int], dict[str, Any]]] = field(default_factory=dict)
    """Per variant label and (seed, step): records of the first seeds for Fig. 15."""
    name: str = "prediction_study"

    def row(self, label: str) -> StudyRow:
        return next(r for r in self.rows if r.label == label)

    def paired_wins(self, label: str, against: str = "isotropic") -> tuple[int, int]:
        """Seeds where ``label`` has the lower 3-step RMSE than ``against`` (wins, seeds)."""
        a, b = self.row(label).seed_rmse_3, self.row(against).seed_rmse_3
        return int(sum(x < y for x, y in zip(a, b, strict=True))), len(a)

    @property
    def targets(self) -> str:
        rp = self.settings.replay
        if rp is None:
            return "simulated evasive targets" if self.settings.evade else "simulated targets"
        ev = ", evading" if self.settings.evade else ""
        return f"replayed tracks ({rp.format.value}, {len(self.seeds)} segments{ev})"

    def to_markdown(self) -> str:
        """The tables as Markdown."""
        lines = [
            f"Seeds {self.seeds[0]}-{self.seeds[-1]} ({len(self.seeds)}), {self.targets}, "
            f"{self.settings.n_uavs} UAVs, {self.settings.steps} steps; "
            f"{100 * self.evasion_share:.1f}% of scored moves are evasions.",
            "",
        ]
        if any(r.table == "9" for r in self.rows):
            lines += [
                "### Table 9: environment representation",
                "",
                "| Representation | Mean localisation error (m) | Probability convergence steps "
                "| Converged | Coverage efficiency (%) |",
                "|---|---:|---:|---:|---:|",
            ]
            for r in self.rows:
                if r.table == "9":
                    lines.append(
                        f"| {r.label} | {pm(r.localisation, r.ci95(r.seed_localisation))} "
                        f"| {pm(r.convergence, r.ci95(r.seed_convergence))} "
                        f"| {r.converged}/{len(self.seeds)} | {pm(r.mass, r.ci95(r.seed_mass))} |"
                    )
            lines.append("")
        for title, tables in (
            ("Table 10: prediction accuracy of the diffusion variants", ("10", "ref")),
            (
                "Table 11 (prediction side): diffusion rate gamma, directional sigma_theta = pi/6",
                ("11",),
            ),
        ):
            if not any(r.table in tables for r in self.rows):
                continue
            lines += [
                f"### {title}",
                "",
                "| Variant | Direction accuracy (%) | 1-step RMSE (m) | 3-step RMSE (m) "
                "| 3-step wins vs isotropic | Samples |",
                "|---|---:|---:|---:|---:|---:|",
            ]
            has_iso = any(x.label == "isotropic" for x in self.rows)
            for r in self.rows:
                if r.table not in tables:
                    continue
                w, s = self.paired_wins(r.label) if has_iso else (0, 0)
                lines.append(
                    f"| {r.label}{' (ref.)' if r.table == 'ref' else ''} "
                    f"| {pm(r.direction_accuracy, r.ci95(r.seed_accuracy))} "
                    f"| {pm(r.rmse_1, r.ci95(r.seed_rmse_1))} "
                    f"| {pm(r.rmse_3, r.ci95(r.seed_rmse_3))} "
                    f"| {w}/{s} | {r.samples} |"
                )
            lines.append("")
        lines.append("± is the 95% interval of the mean over seeds.")
        return "\n".join(lines) + "\n"

    def to_csv(self) -> str:
        """One line per row (pooled metrics and their 95% half-widths over seeds)."""
        import csv
        import io

        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(
            [
                "table", "variant", "direction_accuracy_pct", "direction_accuracy_ci95",
                "rmse_1_m", "rmse_1_ci95", "rmse_3_m", "rmse_3_ci95", "localisation_m",
                "localisation_ci95", "convergence_steps", "converged", "coverage_efficiency_pct",
                "samples", "seeds",
            ]
        )  # fmt: skip
        for r in self.rows:
            w.writerow(
                [
                    r.table, r.label, f"{r.direction_accuracy:.3f}", na(r.ci95(r.seed_accuracy), 3),
                    f"{r.rmse_1:.3f}", na(r.ci95(r.seed_rmse_1), 3), f"{r.rmse_3:.3f}",
                    na(r.ci95(r.seed_rmse_3), 3), f"{r.localisation:.3f}",
                    na(r.ci95(r.seed_localisation), 3), f"{r.convergence:.3f}", r.converged,
                    f"{r.mass:.3f}", r.samples, len(self.seeds),
                ]
            )  # fmt: skip
        return buf.getvalue()

    def write(self, out_dir: Path) -> list[Path]:
        """Write ``<name>.md`` and ``<name>.csv`` into ``out_dir``."""
        out_dir.mkdir(parents=True, exist_ok=True)
        md = out_dir / f"{self.name}.md"
        write_text(md, self.to_markdown())  # a stop leaves the earlier file or none
        cs = out_dir / f"{self.name}.csv"
        write_text(cs, self.to_csv())
        return [md, cs]


def na(value: float, digits: int = 1) -> str:
    """``value`` with ``digits`` decimals, or ``n/a`` where it is undefined (not finite).

    Example:
        >>> na(float("nan")), na(2.345, 2)
        ('n/a', '2.35')
    """
    return f"{value:.{digits}f}" if math.isfinite(value) else "n/a"


def pm(value: float, half_width: float, digits: int = 1) -> str:
    """``value ± half_width``; the interval reads n/a when it is undefined (one seed)."""
    if not math.isfinite(half_width):
        return f"{na(value, digits)} (± n/a)"
    return f"{na(value, digits)} ± {half_width:.{digits}f}"


def _rmse(e: NDArray[np.float64]) -> float:
    return float(np.sqrt(np.mean(e * e))) if e.size else float("nan")
