"""A planner of your own in about 30 lines: registered by name, run, and compared in a study.

``hill-climb`` turns each UAV towards the best cell of its own prior map, a cell's
probability discounted by its distance (the directional prediction with peak hold keeps
that map following the evading targets). It is
registered in the planner registry, wrapped in a method, flown on scenario1 and then run in
a small study beside the sweep. A planner registered in a script is known to that process
only; for studies on several processes (``--jobs``), publish it from a package through the
``crsaet.planners`` entry-point group (docs/architecture.md).

Run: ``python examples/custom_planner.py``
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from crsaet.config import MethodConfig, PlannerConfig, Scenario
from crsaet.experiments.runner import RunSpec, run_specs
from crsaet.experiments.store import ResultStore
from crsaet.geometry.angles import wrap
from crsaet.planning import PLANNERS, PlanningContext, PlanningResult
from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission
from crsaet.sim.methods import METHODS, get_method


@PLANNERS.register("hill-climb")
class HillClimb:
    """Each UAV turns, as far as it may, towards the best nearby cell of its own map."""

    name = "hill-climb"

    def __init__(self, config: PlannerConfig, scenario: Scenario) -> None:
        self.centers = scenario.grid.centers
        self.max_turn = scenario.uav.max_turn

    def plan(self, ctx: PlanningContext, rng: np.random.Generator) -> PlanningResult:
        poses = ctx.knowledge.poses
        dist = np.linalg.norm(self.centers[None] - poses[:, None, :2], axis=-1)
        best = np.argmax(ctx.prob * np.exp(-dist / 1000.0), axis=1)
        to_peak = self.centers[best] - poses[:, :2]
        turn = wrap(np.arctan2(to_peak[:, 1], to_peak[:, 0]) - poses[:, 2])
        commands = np.where(ctx.knowledge.active, np.clip(turn, -self.max_turn, self.max_turn), 0.0)
        return PlanningResult.from_commands(commands)


METHODS.register(
    "hill-climb",
    MethodConfig.model_validate(
        {
            "name": "hill-climb",
            "description": "Example: turn towards the best nearby cell of the own map",
            "prediction": {"kind": "directional", "peak_hold": True},
            "allocation": {"kind": "none"},
            "planner": {"kind": "hill-climb"},
        }
    ),
)


def main() -> None:
    scenario = resolve("scenario1")
    result = Mission(scenario, get_method("hill-climb"), seed=0, record=False).run()
    print(f"scenario1, seed 0: {result.steps} steps, found all: {result.found_all}")
    assert result.method == "hill-climb" and result.steps > 0
    with tempfile.TemporaryDirectory() as tmp, ResultStore(Path(tmp) / "r.sqlite") as store:
        specs = [
            RunSpec("custom", scenario, name, get_method(name), seed)
            for name in ("hill-climb", "sweep")
            for seed in range(3)
        ]
        run_specs(specs, store)
        for name in ("hill-climb", "sweep"):
            rows = list(store.rows("custom"))
            steps = [r["result"]["steps"] for r in rows if r["method"] == name]
            print(f"{name:>10}: mean steps {np.mean(steps):.1f} over {len(steps)} seeds")


if __name__ == "__main__":
    main()
