"""UAV step motion (SPEC §2): the world's step model.

The model itself is pure geometry and lives in :mod:`crsaet.geometry.step`, below the
configuration, so that scenario validation can use the very circles the planners fly
(docs/planning.md, the separation guarantee's start assumption); this module is its place
in the world.
"""

from __future__ import annotations

from crsaet.geometry.step import (
    StepModel,
    StepScenario,
    TableError,
    compose,
    local_goal,
    shared_step_model,
    transform,
)

__all__ = [
    "StepModel",
    "StepScenario",
    "TableError",
    "compose",
    "local_goal",
    "shared_step_model",
    "transform",
]
