"""Coverage tasks for idle UAVs (allocation.coverage.tasks): auction, values, deconfliction."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from crsaet.allocation.coverage import CoverageTasks, region_auction
from crsaet.belief.assignment import Assignment
from crsaet.belief.knowledge import Knowledge
from crsaet.config import CoverageConfig, Scenario
from crsaet.scenarios import resolve
from crsaet.sim.methods import PRESETS, build_stages
from crsaet.world.world import World


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 8),
    r=st.integers(1, 10),
    seed=st.integers(0, 10**6),
)
def test_region_auction_gives_each_open_region_at_most_one_uav(n: int, r: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    score = rng.random((n, r))
    open_ = np.broadcast_to(rng.random(r) < 0.7, (n, r)).copy()
    won = region_auction(score, open_)
    got = won[won >= 0]
    assert len(set(got.tolist())) == got.size  # capacity one
    assert open_[0, got].all()  # only open regions
    assert got.size == min(n, int(open_[0].sum()))  # nobody idle while a region is open
    if got.size:  # the best pair overall always wins (first round)
        i, j = np.unravel_index(np.argmax(np.where(open_, score, -np.inf)), score.shape)
        assert won[i] == j


def _square(n_uavs: int, comm: float = 5000.0, zones: list[dict] | None = None) -> Scenario:
    return Scenario.model_validate(
        {
            "area": {"size": [4800, 4800], "cells": [60, 60]},
            "uav": {"comm_radius": comm},
            "uavs": [{"position": [200 + 400 * i, 100]} for i in range(n_uavs)],
            "targets": [{"position": [4000, 4000]}],
            "no_fly_zones": zones or [],
        }
    )


def _know(sc: Scenario, xy: list[list[float]], comm: float, step: int = 0) -> Knowledge:
    p = np.array([[x, y, 0.0] for x, y in xy])
    d = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
    nb = (d <= comm) & ~np.eye(len(xy), dtype=bool)
    return Knowledge(step, p, np.ones(len(xy), bool), nb, found=np.zeros(1, bool))


def test_idle_uavs_go_to_distinct_region_centres_and_tasked_ones_keep_their_goal() -> None:
    sc = _square(3)
    cov = CoverageTasks(CoverageConfig(tasks=True), sc)
    know = _know(sc, [[200, 100], [600, 100], [1000, 100]], 5000.0)
    prob = np.full((3, sc.grid.n_cells), 0.5)
    goals = np.array([[300.0, 300.0], [np.nan, np.nan], [np.nan, np.nan]])
    given_ = Assignment(np.array([0, -1, -1]), goals)
    a = cov.assign(given_, know, prob, prob)
    assert a.target.tolist() == [0, -1, -1]
    assert a.goal[0].tolist() == [300.0, 300.0]
    regions = [int(cov.region_of_cell[sc.grid.cell_at(g)]) for g in a.goal[1:]]
    assert len(set(regions)) == 2
    assert np.allclose(a.goal[1:], cov.centre[regions])
    # the region holding UAV 0's target goal is not offered to the idle UAVs
    assert int(cov.region_of_cell[sc.grid.cell_at([300.0, 300.0])]) not in regions


def test_a_uav_heads_for_the_region_its_own_map_values_most() -> None:
    sc = _square(2)
    cov = CoverageTasks(CoverageConfig(tasks=True, distance=1e6), sc)
    know = _know(sc, [[200, 100], [600, 100]], 5000.0)
    prob = np.full((2, sc.grid.n_cells), 0.1)
    far = sc.grid.cell_at([4000.0, 4000.0])
    prob[1, far] = 0.99  # only UAV 1 believes in something up there
    a = cov.assign(Assignment.unassigned(2, 1), know, prob, prob)
    assert cov.region_of_cell[sc.grid.cell_at(a.goal[1])] == cov.region_of_cell[far]
    assert cov.region_of_cell[sc.grid.cell_at(a.goal[0])] != cov.region_of_cell[far]


def test_regions_in_a_no_fly_zone_are_never_goals() -> None:
    zone = {"center": [800.0, 800.0], "radius": 400.0}
    sc = _square(1, zones=[zone])
    cov = CoverageTasks(CoverageConfig(tasks=True), sc)
    know = _know(sc, [[200, 100]], 5000.0)
    prob = np.full((1, sc.grid.n_cells), 0.5)
    a = cov.assign(Assignment.unassigned(1, 1), know, prob, prob)
    assert np.hypot(*(a.goal[0] - np.array(zone["center"]))) > 400.0 + 150.0


def test_heard_deconfliction_uses_only_what_each_uav_heard_and_ages_stale_claims() -> None:
    cfg = CoverageConfig(
        tasks=True,
        deconflict="heard",
        memory=2,
        hysteresis=0.0,
    )
    sc = _square(2, comm=500.0)
    prob = np.full((2, sc.grid.n_cells), 0.5)
    near = [[800.0, 100.0], [900.0, 300.0]]  # 224 m apart: neighbours
    far = [[800.0, 100.0], [900.0, 900.0]]  # 806 m apart: out of range
    none = Assignment.unassigned(2, 1)

    def regions(cov: CoverageTasks, xy: list[list[float]], step: int) -> list[int]:
        a = cov.assign(none, _know(sc, xy, 500.0, step), prob, prob)
        return [int(cov.region_of_cell[sc.grid.cell_at(g)]) for g in a.goal]

    # never in range: nothing says the other's bid arrives, both take the nearest region
    alone = CoverageTasks(cfg, sc)
    both = regions(alone, far, 0)
    assert both[0] == both[1]
    # in range: they deconflict (UAV 1 is nearer to the shared favourite and wins it)
    cov = CoverageTasks(cfg, sc)
    first = regions(cov, near, 0)
    assert first[0] != first[1]
    assert regions(cov, near, 1) == first  # claims of step 0 heard at step 1
    # out of range again: the claims heard at step 1 hold for memory = 2 steps
    assert regions(cov, far, 2) == first
    assert regions(cov, far, 3) == first
    # then they age out: UAV 0 takes its own nearest region, the one UAV 1 holds
    assert regions(cov, far, 4) == [first[1], first[1]]


def test_the_option_is_off_in_every_preset_and_builds_no_stage() -> None:
    sc = resolve("scenario1")
    for name, m in PRESETS.items():
        assert not m.allocation.coverage.tasks, name
    assert build_stages(PRESETS["crs-aet+"], sc, World(sc)).coverage is None
    on = PRESETS["crs-aet+"].with_overrides({"allocation": {"coverage": {"tasks": True}}})
    assert isinstance(build_stages(on, sc, World(sc)).coverage, CoverageTasks)


def test_cli_runs_with_coverage_tasks_and_refuses_a_bad_map(
    crsaet_cmd: list[str], tmp_path: Path
) -> None:
    out = tmp_path / "run"
    r = subprocess.run(
        [*crsaet_cmd, "run", "scenario1", "--set", "allocation.coverage.tasks=true",
         "--set", "allocation.coverage.map=uncertainty", "--max-steps", "6",
         "--no-plot", "--out", str(out)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    cover = json.loads((out / "result.json").read_text())["method_config"]["allocation"]["coverage"]
    assert cover["tasks"] is True and cover["map"] == "uncertainty"
    bad = subprocess.run(
        [*crsaet_cmd, "run", "scenario1", "--set", "allocation.coverage.map=entropy",
         "--max-steps", "2", "--no-plot", "--out", str(tmp_path / "bad")],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert bad.returncode == 2
    assert "allocation.coverage.map" in bad.stderr and "Traceback" not in bad.stderr


def test_a_fix_no_track_explains_gets_the_nearest_idle_uav_and_its_cell_as_goal() -> None:
    sc = _square(2)
    cfg = CoverageConfig(tasks=True, map="uncertainty")
    know = _know(sc, [[200, 100], [1000, 100]], 5000.0)
    prob = np.full((2, sc.grid.n_cells), 0.5)
    unc = np.ones((2, sc.grid.n_cells))
    suspect = sc.grid.cell_at([3000.0, 3300.0])
    prob[:, suspect] = 0.85  # one detection's evidence over 0.5 (the fix threshold is 0.8)
    a = CoverageTasks(cfg, sc).assign(Assignment.unassigned(2, 1), know, prob, unc)
    assert a.goal[1].tolist() == sc.grid.center(suspect).tolist()  # UAV 1 is nearer
    assert np.hypot(*(a.goal[0] - sc.grid.center(suspect))) > 1000.0
    off = cfg.model_copy(update={"fixes": False})
    a = CoverageTasks(off, sc).assign(Assignment.unassigned(2, 1), know, prob, unc)
    assert sc.grid.center(suspect).tolist() not in a.goal.tolist()
