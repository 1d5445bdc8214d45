"""Checkers shipped with the package (run in CI): determinism and the belief/truth wall.

Example:
    >>> from crsaet.scenarios import resolve
    >>> from crsaet.sim.methods import get_method
    >>> check_determinism(resolve("prediction"), get_method("sweep"), seed=1, max_steps=5)
"""

from __future__ import annotations

from typing import Any, NoReturn

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.assignment import Assignment
from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.config import MethodConfig, Scenario
from crsaet.errors import InvariantError
from crsaet.planning.problem import PlanningResult
from crsaet.sim.engine import Mission


def check_determinism(
    scenario: Scenario, method: MethodConfig, seed: int, max_steps: int | None = None
) -> None:
    """Two runs with the same scenario, method and seed must give identical results."""
    a = Mission(scenario, method, seed, record=False, max_steps=max_steps).run()
    b = Mission(scenario, method, seed, record=False, max_steps=max_steps).run()
    da, db = a.deterministic_dict(), b.deterministic_dict()
    if da != db:
        diff = sorted(k for k in da if da[k] != db[k])
        raise InvariantError(f"same seed, different results in: {', '.join(diff)}")


class TruthWallBreach(InvariantError):
    """A planning stage read the targets' ground truth."""


class _Poisoned:
    """Stands in for the targets' true state while the UAVs decide."""

    def __getattr__(self, name: str) -> NoReturn:
        raise TruthWallBreach(
            f"a decision stage read the targets' ground truth ({name!r}) while planning"
        )


class _WalledMission(Mission):
    def _walled(self, phase: Any, *args: Any) -> Any:
        truth: Any = self.world.targets
        self.world.targets = _Poisoned()  # type: ignore[assignment]
        try:
            return phase(*args)
        finally:
            self.world.targets = truth

    def _predict(self, know: Knowledge) -> tuple[Tracks, NDArray[np.float64]]:
        return self._walled(super()._predict, know)

    def _decide(
        self, know: Knowledge, tracks: Tracks, prior: NDArray[np.float64]
    ) -> tuple[Assignment, PlanningResult]:
        return self._walled(super()._decide, know, tracks, prior)


def check_truth_wall(
    scenario: Scenario, method: MethodConfig, seed: int, max_steps: int | None = None
) -> None:
    """Run a mission with the targets' true state poisoned during every decision phase.

    The stages are built on the scenario with the targets' true states erased
    (:meth:`~crsaet.config.Scenario.redacted`) and read a
    :class:`~crsaet.belief.knowledge.Knowledge` (poses, graph, the noisy intel reports);
    while they track, predict, allocate and plan, the world's targets raise on any access.

    Raises:
        TruthWallBreach: if a stage touched the ground truth. A reference method that
            chose the truth-fed tracker (``allocation.tracks = "truth"``, the ``oracle``)
            is caught, by design.
    """
    _WalledMission(scenario, method, seed, record=False, max_steps=max_steps).run()
