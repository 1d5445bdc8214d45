"""Named method presets (SPEC §9) and the factory that builds a method's stages.

A method is a :class:`~crsaet.config.MethodConfig`: prediction + allocation + planning.
Ablations are configuration, not code: every preset is a choice of stage kinds and
parameters, overridable from the command line or a scenario's ``[method]`` table.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from crsaet.allocation.base import Allocator
from crsaet.belief.tracks import Tracker
from crsaet.config import (
    AllocationConfig,
    AllocatorKind,
    MethodConfig,
    PlannerConfig,
    PlannerKind,
    PredictionConfig,
    PredictorKind,
    Scenario,
)
from crsaet.errors import MethodError
from crsaet.planning.base import Planner
from crsaet.prediction.base import Predictor


def _method(
    name: str,
    description: str,
    prediction: PredictorKind,
    allocation: AllocatorKind,
    planner: PlannerKind = PlannerKind.DCRTO,
    reference: bool = False,
) -> MethodConfig:
    return MethodConfig(
        name=name,
        description=description,
        reference=reference,
        prediction=PredictionConfig(kind=prediction),
        allocation=AllocationConfig(kind=allocation),
        planner=PlannerConfig(kind=planner),
    )


P, A, K = PredictorKind, AllocatorKind, PlannerKind
PRESETS: dict[str, MethodConfig] = {
    m.name: m
    for m in [
        _method(
            "crs-aet",
            "CRS-AET: DG-Prediction + IMRAA + DC-RTO (the paper's method)",
            P.DIRECTIONAL,
            A.IMRAA,
        ),
        _method("imraa", "IMRAA in scenarios 1-3 (= crs-aet)", P.DIRECTIONAL, A.IMRAA),
        _method(
            "gp-baseline",
            "GP-Baseline: Gaussian prediction, no allocation, DC-RTO",
            P.GAUSSIAN,
            A.NONE,
        ),
        _method(
            "dg-prediction",
            "DG-Prediction alone: directional prediction, no allocation",
            P.DIRECTIONAL,
            A.NONE,
        ),
        _method("no-allocation", "No-Allocation (= dg-prediction)", P.DIRECTIONAL, A.NONE),
        _method("imraa-gaussian", "IMRAA with Gaussian prediction", P.GAUSSIAN, A.IMRAA),
        _method(
            "dhba",
            "DHBA: directional prediction, one-hop Hungarian allocation",
            P.DIRECTIONAL,
            A.DHBA,
        ),
        _method("dcrto", "DC-RTO planner alone: no prediction, no allocation", P.NONE, A.NONE),
        _method(
            "greedy", "Reference: one-step greedy on each UAV's own map", P.NONE, A.NONE, K.GREEDY
        ),
        _method(
            "sweep", "Reference: parallel-track (lawnmower) sweep, no map", P.NONE, A.NONE, K.SWEEP
        ),
        _method(
            "oracle",
            "Reference bound: CRS-AET with IMRAA on ground-truth target "
            "positions (reads the truth)",
            P.DIRECTIONAL,
            A.ORACLE,
            reference=True,
        ),
    ]
}


PAPER_WITH_PREDICTION = (
    "crs-aet",
    "imraa",
    "gp-baseline",
    "dg-prediction",
    "no-allocation",
    "imraa-gaussian",
    "dhba",
)
"""Presets of the paper whose prediction erodes evidence (SPEC §5) and get a ``+`` variant."""

# The oracle is a bound: it gets the evidence-preserving prediction too, so that what it
# measures is the value of knowing where the targets are.
PRESETS["oracle"] = PRESETS["oracle"].with_overrides(
    {
        "description": "Reference bound: crs-aet+ with IMRAA on ground-truth target "
        "positions (reads the truth)",
        "prediction": {"peak_hold": True},
    }
)

for _name in PAPER_WITH_PREDICTION:
    _base = PRESETS[_name]
    PRESETS[f"{_name}+"] = _base.with_overrides(
        {
            "name": f"{_name}+",
            "description": f"{_name} with peak-hold prediction (beyond the paper)",
            "prediction": {"peak_hold": True},
        }
    )


def preset_names() -> list[str]:
    return list(PRESETS)


def get_method(name: str, overrides: dict[str, Any] | None = None) -> MethodConfig:
    """A preset by name, with optional nested overrides."""
    try:
        base = PRESETS[name]
    except KeyError:
        raise MethodError(
            f"unknown method {name!r}; choose one of: {', '.join(PRESETS)} "
            "(list them with `crsaet methods`)"
        ) from None
    return base.with_overrides(overrides)


@dataclass
class Stages:
    """The stage objects of one mission."""

    tracker: Tracker
    predictor: Predictor
    allocator: Allocator
    planner: Planner


def build_stages(method: MethodConfig, scenario: Scenario) -> Stages:
    """Instantiate the stages a method names, for one scenario (truth redacted)."""
    from crsaet.allocation import make_allocator
    from crsaet.planning import make_planner
    from crsaet.prediction import make_predictor

    known = scenario.redacted()  # the stages never see the targets' true states
    return Stages(
        tracker=Tracker(known.grid, method.prediction, known),
        predictor=make_predictor(method.prediction, known),
        allocator=make_allocator(method.allocation, known),
        planner=make_planner(method.planner, known),
    )
