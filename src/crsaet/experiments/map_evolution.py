"""Paper Fig. 14: the probability maps of a mission, grid-only against graph-enhanced.

Two missions of ``crs-aet+`` on the same scenario and seed, one with prediction ``none``
(grid-only: the cells are independent, Table 9's first row) and one with DG-Prediction
(gamma = 0.1, 8-connectivity: the graph-enhanced representation); the fleet's map is drawn
after each of the chosen steps (:mod:`crsaet.viz.map_evolution`). The paper's figure uses SDD
tracks "with simulation augmentation": :func:`sdd_scenario` replays them with evasion
layered on, as the prediction study's SDD chases do (docs/prediction.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crsaet.config import MethodConfig, ReplayConfig, Scenario
from crsaet.errors import CrsAetError
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method
from crsaet.sim.recorder import decode_maps
from crsaet.viz.map_evolution import MapFrame, figure_map_evolution

PAPER_STEPS = (10, 30, 50)
"""The steps of the paper's Fig. 14."""
SDD_TIME_SCALE = 0.05
"""Recorded seconds per scenario second, as in the prediction study's SDD chases."""


def columns() -> tuple[tuple[str, MethodConfig], ...]:
    """The figure's two columns: grid-only and graph-enhanced ``crs-aet+``."""
    return (
        ("grid-only", get_method("crs-aet+", {"prediction": {"kind": "none"}})),
        ("graph-enhanced", get_method("crs-aet+")),
    )


def sdd_scenario(base: Scenario, source: str, seed: int, evade: bool = True) -> Scenario:
    """``base`` with its targets replaying SDD segments (shuffle ``seed``), evasion on top."""
    data = base.model_dump(mode="json")
    replay = ReplayConfig(source=source, time_scale=SDD_TIME_SCALE, seed=seed)
    data["target_model"] = {
        **data["target_model"],
        "evade": evade,
        "replay": replay.model_dump(mode="json"),
    }
    data["name"] = f"{base.name}-sdd"
    return Scenario.model_validate(data)


@dataclass(frozen=True)
class MapEvolution:
    """The frames of each column and the missions' lengths."""

    scenario: Scenario
    seed: int
    frames: dict[str, list[MapFrame]]
    steps: dict[str, int]
    """Steps each mission flew."""
    found_all: dict[str, bool]


def map_evolution(
    scenario: Scenario,
    seed: int,
    steps: Sequence[int] = PAPER_STEPS,
    methods: Sequence[tuple[str, MethodConfig]] | None = None,
) -> MapEvolution:
    """Run each column's mission and keep the maps after ``steps``.

    A step past a mission's end shows the map after its last step (the title says so).

    Raises:
        CrsAetError: no step, or a step below 1.
    """
    wanted = sorted({int(k) for k in steps})
    if not wanted or wanted[0] < 1:
        raise CrsAetError(f"--steps {list(steps)}: give steps of 1 or more, e.g. 10,30,50")
    frames: dict[str, list[MapFrame]] = {}
    flown: dict[str, int] = {}
    found: dict[str, bool] = {}
    for label, method in methods if methods is not None else columns():
        mission = Mission(scenario, method, seed)
        assert mission.recorder is not None
        mission.recorder.map_every = 1
        result = mission.run()
        arrays = mission.recorder.arrays()
        maps, at = arrays["maps"], arrays["map_steps"]
        poses, uav_on = arrays["uav_poses"], arrays["uav_active"]
        tpos, t_on = arrays["target_positions"], arrays["target_active"]
        out = []
        for k in wanted:
            i = int(np.searchsorted(at, k)) if k <= at[-1] else len(at) - 1
            step = int(at[i])
            out.append(
                MapFrame(
                    step=step,
                    requested=k,
                    prob=decode_maps(maps[i]),
                    uavs=poses[step][uav_on[step], :2],
                    targets=tpos[step][t_on[step]],
                )
            )
        frames[label] = out
        flown[label] = result.steps
        found[label] = result.found_all
    return MapEvolution(scenario, seed, frames, flown, found)


def write_map_evolution(evolution: MapEvolution, path: Path) -> Path:
    """Draw :func:`map_evolution`'s frames (Fig. 14) into ``path`` (PNG)."""
    ev = evolution
    ended = ", ".join(
        f"{label} {n} steps{'' if ev.found_all[label] else ' (not all found)'}"
        for label, n in ev.steps.items()
    )
    title = f"{ev.scenario.name}, seed {ev.seed}: crs-aet+ ({ended})"
    return figure_map_evolution(list(ev.frames.items()), ev.scenario.grid, path, title)
