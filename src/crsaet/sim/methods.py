"""Named method presets (SPEC §9) and the factory that builds a method's stages.

A method is a :class:`~crsaet.config.MethodConfig`: prediction + allocation + planning.
Ablations are configuration, not code: every preset is a choice of stage kinds and
parameters, overridable from the command line or a scenario's ``[method]`` table.

Presets are registered by name in :data:`METHODS`; a package adds its own through the
entry-point group ``crsaet.methods`` (the entry point's object is a
:class:`~crsaet.config.MethodConfig`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from crsaet.allocation import ALLOCATORS, make_allocator
from crsaet.allocation.base import Allocator
from crsaet.allocation.coverage import CoverageTasks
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
    TrackSource,
)
from crsaet.errors import MethodError
from crsaet.planning import PLANNERS, make_planner
from crsaet.planning.base import Planner
from crsaet.prediction import PREDICTORS, make_predictor
from crsaet.prediction.base import Predictor
from crsaet.registry import Registry
from crsaet.sim.truth import BeliefTracks, TruthTracker
from crsaet.world.world import World


def _method(
    name: str,
    description: str,
    prediction: PredictorKind,
    allocation: AllocatorKind,
    planner: PlannerKind = PlannerKind.DCRTO,
    tracks: TrackSource = TrackSource.BELIEF,
) -> MethodConfig:
    return MethodConfig(
        name=name,
        description=description,
        reference=tracks is TrackSource.TRUTH,
        prediction=PredictionConfig(kind=prediction),
        allocation=AllocationConfig(kind=allocation, tracks=tracks),
        planner=PlannerConfig(kind=planner),
    )


P, A, K = PredictorKind, AllocatorKind, PlannerKind
PRESETS: dict[str, MethodConfig] = {
    m.name: m
    for m in [  # the built-in presets, registered in METHODS below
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
            A.IMRAA,
            tracks=TrackSource.TRUTH,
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

FLEE_SPEED = 15.0
"""[m/s] The fastest a target is assumed to flee in the default method's escape-field
advection (the suite's evaders run at 3-15 m/s)."""

# The oracle is a bound: the default method on the truth (its prediction too), so that what
# it measures is the value of knowing where the targets are.
PRESETS["oracle"] = PRESETS["oracle"].with_overrides(
    {
        "description": "Reference bound: crs-aet-escape+ with IMRAA on ground-truth target "
        "positions (reads the truth)",
        "prediction": {"peak_hold": True, "flee_speed": FLEE_SPEED},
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

# The learned predictor (message passing on the grid graph, prediction/learned.py) in the
# default method: crs-aet+ with only the prediction kind changed, so that a paired
# comparison with crs-aet+ on the same seeds measures the predictor alone.
PRESETS["crs-aet-learned+"] = PRESETS["crs-aet+"].with_overrides(
    {
        "name": "crs-aet-learned+",
        "description": "crs-aet+ with the learned predictor (message passing on the grid graph)",
        "prediction": {"kind": P.LEARNED},
    }
)


# The default method: crs-aet+ with escape-field advection (prediction/escape.py) on top of
# DG-Prediction and peak-hold; everything else as crs-aet+, so that a paired comparison with
# crs-aet+ on the same seeds measures the advection alone (docs/suite.md).
PRESETS["crs-aet-escape+"] = PRESETS["crs-aet+"].with_overrides(
    {
        "name": "crs-aet-escape+",
        "description": "crs-aet+ with escape-field advection: evidence carried the way a "
        "target flees the UAVs (beyond the paper; the default)",
        "prediction": {"flee_speed": FLEE_SPEED},
    }
)


METHODS: Registry[MethodConfig] = Registry("crsaet.methods", "method")
"""Method presets by name; entry-point group ``crsaet.methods``."""
for _name, _preset in PRESETS.items():
    METHODS.register(_name, _preset)


def preset_names() -> list[str]:
    """Every registered method, the built-in presets first."""
    return METHODS.names()


def get_method(name: str, overrides: dict[str, Any] | None = None) -> MethodConfig:
    """A registered method by name, with optional nested overrides.

    Raises:
        MethodError: the name is not registered, an override is invalid, or a stage the
            method names is not registered.
    """
    if name not in METHODS:
        raise MethodError(
            f"unknown method {name!r}; choose one of: {', '.join(METHODS.names())} "
            "(list them with `crsaet methods`)"
        )
    base = METHODS.get(name)
    if base.name != name:
        base = base.model_copy(update={"name": name})
    method = base.with_overrides(overrides)
    check_stages(method)
    return method


def check_stages(method: MethodConfig) -> None:
    """Every stage the method names is registered.

    Raises:
        MethodError: naming the key (``planner.kind``) and the registered names.
    """
    for key, registry, name in (
        ("prediction.kind", PREDICTORS, method.prediction.kind),
        ("allocation.kind", ALLOCATORS, method.allocation.kind),
        ("planner.kind", PLANNERS, method.planner.kind),
    ):
        if name not in registry:
            raise MethodError(
                f"{key}: unknown {registry.what} {name!r}; registered: "
                f"{', '.join(registry.names())}"
            )


@dataclass
class Stages:
    """The stage objects of one mission."""

    tracker: Tracker
    """The UAVs' own tracks, kept from their maps and the intel reports."""
    allocation_tracks: BeliefTracks | TruthTracker
    """What the allocator works on: the UAVs' tracks, or the truth for a reference."""
    predictor: Predictor
    allocator: Allocator
    planner: Planner
    coverage: CoverageTasks | None = None
    """Search regions for the UAVs left without a target (``allocation.coverage.tasks``)."""


def build_stages(method: MethodConfig, scenario: Scenario, world: World) -> Stages:
    """Instantiate the stages a method names, for one scenario (truth redacted).

    ``world`` reaches only the truth-fed tracker, and only when the method chooses
    ``allocation.tracks = "truth"``.
    """
    check_stages(method)
    known = scenario.redacted()  # the stages never see the targets' true states
    return Stages(
        tracker=Tracker(known.grid, method.prediction, known),
        allocation_tracks=TruthTracker(world)
        if method.allocation.tracks is TrackSource.TRUTH
        else BeliefTracks(),
        predictor=make_predictor(method.prediction, known),
        allocator=make_allocator(method.allocation, known),
        planner=make_planner(method.planner, known),
        coverage=(
            CoverageTasks(method.allocation.coverage, known)
            if method.allocation.coverage.tasks
            else None
        ),
    )
