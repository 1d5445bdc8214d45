"""Scenario and method models (SPEC §10), validated and frozen, with TOML input/output.

A scenario is one TOML file. Every key has the default of the paper's Table 1 and may be
omitted, except ``uavs`` and ``targets``. Unknown keys are errors. Units are SI and stated
beside every field.

Example:
    >>> s = Scenario.model_validate({"uavs": [{"position": [100, 100]}],
    ...                              "targets": [{"position": [3000, 1500]}]})
    >>> s.grid.n_cells
    10000
    >>> round(s.step_distance, 1)
    125.0
"""

from __future__ import annotations

from crsaet.config.base import (
    Frozen,
    NonNegFloat,
    Point,
    PositiveFloat,
    Probability,
    Problems,
    format_validation_error,
    located_problems,
)
from crsaet.config.io import (
    BYTES_PER_CELL,
    DEFAULT_MEMORY_LIMIT,
    MAPS_PER_UAV,
    MEMORY_LIMIT_ENV,
    belief_bytes,
    check_memory,
    check_mission,
    dump_scenario,
    load_scenario,
    memory_limit,
    parse_bytes,
    scenario_from_dict,
    scenario_start_circles,
    start_circle_problems,
    start_problems,
)
from crsaet.config.method import (
    AllocationConfig,
    AllocatorKind,
    DiffusionForm,
    GreedyConfig,
    MethodConfig,
    MethodOverrides,
    PlannerConfig,
    PlannerKind,
    PlannerWeights,
    PredictionConfig,
    PredictorKind,
    PsoConfig,
    RepulsionConfig,
    SafetyConfig,
    SweepConfig,
    TrackSource,
    identity,
)
from crsaet.config.scenario import (
    AreaConfig,
    CommsConfig,
    FleetConfig,
    GeoConfig,
    NoFlyZoneConfig,
    PriorConfig,
    PriorKind,
    RelayKind,
    ReplayConfig,
    ReplayFormat,
    Scenario,
    TargetConfig,
    TargetModelConfig,
    UavConfig,
)

__all__ = [
    "BYTES_PER_CELL",
    "DEFAULT_MEMORY_LIMIT",
    "MAPS_PER_UAV",
    "MEMORY_LIMIT_ENV",
    "AllocationConfig",
    "AllocatorKind",
    "AreaConfig",
    "CommsConfig",
    "DiffusionForm",
    "FleetConfig",
    "Frozen",
    "GeoConfig",
    "GreedyConfig",
    "MethodConfig",
    "MethodOverrides",
    "NoFlyZoneConfig",
    "NonNegFloat",
    "PlannerConfig",
    "PlannerKind",
    "PlannerWeights",
    "Point",
    "PositiveFloat",
    "PredictionConfig",
    "PredictorKind",
    "PriorConfig",
    "PriorKind",
    "Probability",
    "Problems",
    "PsoConfig",
    "RelayKind",
    "ReplayConfig",
    "ReplayFormat",
    "RepulsionConfig",
    "SafetyConfig",
    "Scenario",
    "SweepConfig",
    "TargetConfig",
    "TargetModelConfig",
    "TrackSource",
    "UavConfig",
    "belief_bytes",
    "check_memory",
    "check_mission",
    "dump_scenario",
    "format_validation_error",
    "identity",
    "load_scenario",
    "located_problems",
    "memory_limit",
    "parse_bytes",
    "scenario_from_dict",
    "scenario_start_circles",
    "start_circle_problems",
    "start_problems",
]
