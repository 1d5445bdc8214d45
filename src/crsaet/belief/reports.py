"""Intelligence reports used as priors (SPEC §4, Prior).

Each target's report is issued at its appearance step to every UAV: a position estimate
(true position + N(0, sigma_intel^2) per axis), a heading (true + N(0, heading_sigma^2)) and
the speed. The report adds a Gaussian bump to every map:
``p <- 1 - (1 - p)(1 - a exp(-|g - mu|^2 / (2 delta_0^2)))``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crsaet.geometry.angles import wrap
from crsaet.geometry.grid import Grid


@dataclass(frozen=True)
class Report:
    """One target's intelligence report."""

    target: int
    """Index of the reported target."""
    step: int
    """Step at which the report is issued (the target's appearance)."""
    position: tuple[float, float]
    """Estimated position [m]."""
    heading: float
    """Estimated heading [rad]."""
    speed: float
    """Reported speed [m/s]."""


def make_report(
    target: int,
    step: int,
    true_position: NDArray[np.float64],
    true_heading: float,
    speed: float,
    position_sigma: float,
    heading_sigma: float,
    grid: Grid,
    rng: np.random.Generator,
) -> Report:
    """Draw a noisy report of a target's true state; the estimate is kept inside the area."""
    pos = np.asarray(true_position, dtype=np.float64) + rng.normal(0.0, position_sigma, 2)
    pos = np.clip(pos, 0.0, np.asarray(grid.size, dtype=np.float64))
    hdg = float(wrap(true_heading + rng.normal(0.0, heading_sigma)))
    return Report(target, step, (float(pos[0]), float(pos[1])), hdg, float(speed))


def report_bump(report: Report, grid: Grid, spread: float, amplitude: float) -> NDArray[np.float64]:
    """The bump ``a exp(-|g - mu|^2 / (2 delta_0^2))`` over all cells, shape ``(M,)``."""
    d2 = np.sum((grid.centers - np.asarray(report.position)) ** 2, axis=1)
    return amplitude * np.exp(-d2 / (2.0 * spread * spread))


def apply_report(prob: NDArray[np.float64], bump: NDArray[np.float64]) -> NDArray[np.float64]:
    """Fuse a report bump into probability map(s) ``prob`` (``(..., M)``), returning a copy."""
    return 1.0 - (1.0 - prob) * (1.0 - bump)
