"""Isotropic graph heat diffusion ``p_s = (I - gamma dt L) p`` (SPEC §5, Eq. 26)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.config import PredictionConfig, Scenario
from crsaet.geometry.grid import Grid
from crsaet.prediction.base import map_active_rows
from crsaet.prediction.graph import HeadingField, diffuse, max_degree


def euler_substeps(config: PredictionConfig, degree: float) -> int:
    """Forward-Euler substeps: ``config.substeps``, or the fewest that are stable.

    Example:
        >>> euler_substeps(PredictionConfig(), 6.13)
        1
        >>> euler_substeps(PredictionConfig(gamma=0.2), 6.13)
        2
    """
    if config.substeps is not None:
        return int(config.substeps)
    return max(1, math.floor(config.gamma * config.dt * degree) + 1)


def diffuse_substeps(
    p: NDArray[np.float64],
    grid: Grid,
    config: PredictionConfig,
    substeps: int,
    heading: float | NDArray[np.float64] | HeadingField | None = None,
) -> NDArray[np.float64]:
    """One prediction's diffusion: ``substeps`` Euler steps of ``dt / substeps`` each.

    ``heading`` None is the isotropic Laplacian; otherwise the directional kernel of
    width ``config.sigma_theta`` (see :func:`crsaet.prediction.graph.diffuse`).
    """
    for _ in range(substeps):
        p = diffuse(
            p,
            grid,
            config.gamma,
            heading=heading,
            sigma_theta=config.sigma_theta,
            connectivity=config.connectivity,
            sigma_s=config.sigma_s,
            dt=config.dt / substeps,
            form=config.diffusion_form,
        )
    return p


class IsotropicPredictor:
    """Standard-Laplacian diffusion of every active UAV's map, values clipped to [0, 1]."""

    name = "isotropic"

    def __init__(self, config: PredictionConfig, scenario: Scenario) -> None:
        self.config = config
        self.grid = scenario.grid
        self.substeps = euler_substeps(
            config, max_degree(self.grid, config.connectivity, config.sigma_s)
        )

    def predict(
        self, prob: NDArray[np.float64], knowledge: Knowledge, tracks: Tracks
    ) -> NDArray[np.float64]:
        c = self.config

        def step(p: NDArray[np.float64]) -> NDArray[np.float64]:
            return diffuse_substeps(p, self.grid, c, self.substeps)

        return map_active_rows(prob, knowledge.active, step)
