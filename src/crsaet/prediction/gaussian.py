"""GP-Baseline (ref. [19]): isotropic Gaussian blur of every map (SPEC §5).

``sigma = v_max T_s`` expressed in cells per axis, ``v_max`` the fastest reported target
speed (before any report nothing is known to move and the map is left as it is), borders
by reflection (``scipy.ndimage.gaussian_filter``, ``mode='reflect'``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.config import Scenario
from crsaet.prediction import buffers
from crsaet.prediction.base import map_active_rows


def max_reported_speed(knowledge: Knowledge) -> float:
    """Fastest speed [m/s] among the reports issued so far (0 before any report)."""
    return float(max((r.speed for r in knowledge.reports), default=0.0))


class GaussianPredictor:
    """Blur each active UAV's map with ``sigma = v_max T_s`` (in cells)."""

    name = "gaussian"

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.grid = scenario.grid

    def sigma_cells(self, knowledge: Knowledge) -> tuple[float, float]:
        """Blur widths ``(sigma_y, sigma_x)`` [cells]."""
        s = max_reported_speed(knowledge) * self.scenario.step_seconds
        return s / self.grid.dy, s / self.grid.dx

    def predict(
        self, prob: NDArray[np.float64], knowledge: Knowledge, tracks: Tracks
    ) -> NDArray[np.float64]:
        sy, sx = self.sigma_cells(knowledge)
        shape = self.grid.shape

        def step(p: NDArray[np.float64]) -> NDArray[np.float64]:
            out = buffers.empty(p.shape)  # recycled memory in a mission; every cell written
            if sy == 0.0 and sx == 0.0:
                np.copyto(out, p)
                return out
            maps = p.reshape(p.shape[0], *shape)
            ndimage.gaussian_filter(
                maps, sigma=(0.0, sy, sx), mode="reflect", output=out.reshape(maps.shape)
            )
            return out

        return map_active_rows(prob, knowledge.active, step)
