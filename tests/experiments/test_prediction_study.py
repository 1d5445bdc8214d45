"""The prediction study (paper Tables 9-11) on the mission's simulator, and its command."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from crsaet.config import ReplayConfig
from crsaet.experiments.prediction_cli import register
from crsaet.experiments.prediction_study import (
    StudySettings,
    chase_scenario,
    gate_centroid,
    mass_on_target,
    run_prediction_study,
    simulate_chase,
    table9_variants,
    table10_variants,
)
from crsaet.experiments.store import ResultStore
from crsaet.geometry.angles import wrap
from crsaet.geometry.grid import Grid
from crsaet.world.uav import StepModel

SHORT = StudySettings(steps=20, record_step=10)


def write_csv_tracks(path: Path, n: int = 4, seconds: int = 60) -> Path:
    """Tracks that wiggle: x = 1.2 t, y = 3 sin(t / 5) + 4 id [m]."""
    lines = ["t,id,x,y"]
    for i in range(n):
        for t in range(seconds + 1):
            lines.append(f"{t},{i},{1.2 * t:.3f},{3 * math.sin(t / 5) + 4 * i:.3f}")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_chase_runs_on_the_world_and_the_step_model() -> None:
    st = StudySettings(steps=40)
    ch = simulate_chase(3, st)
    again = simulate_chase(3, st)
    assert np.array_equal(ch.target, again.target) and np.array_equal(ch.uavs, again.uavs)
    assert not np.array_equal(ch.target, simulate_chase(4, st).target)
    sc = ch.scenario
    lx, ly = sc.area.size
    assert ch.target.min() >= 0.0 and ch.target[:, 0].max() <= lx and ch.target[:, 1].max() <= ly
    step = np.hypot(*np.diff(ch.target, axis=0).T)
    routine = ~ch.evading[1:]
    inside = np.all((ch.target[1:] > 1.0) & (ch.target[1:] < lx - 1.0), axis=1)
    assert np.allclose(step[routine & inside], 8.0 * 5.0, atol=1e-6)
    for k in np.flatnonzero(ch.evading)[:10]:
        r = ch.target[k - 1] - ch.uavs[k, :, :2]
        d2 = np.sum(r * r, axis=1)
        near = d2 <= sc.targets[0].sense_radius ** 2
        v = np.sum(r[near] / d2[near, None], axis=0)
        move = ch.target[k] - ch.target[k - 1]
        if np.all((ch.target[k] > 0.0) & (ch.target[k] < lx)):  # Eq. 6
            assert abs(float(wrap(math.atan2(move[1], move[0]) - math.atan2(v[1], v[0])))) < 1e-9
    # the UAVs fly the Dubins step model: every pose is the model's advance of the last one
    model = StepModel.from_scenario(sc)
    turn = wrap(np.diff(ch.uavs[:, :, 2], axis=0))
    assert np.all(np.abs(turn) <= model.max_turn + 0.1)
    for k in (1, 10, 30):
        dpsi = ch.uavs[k, :, 2] - ch.uavs[k - 1, :, 2]
        assert np.all(
            np.hypot(*(ch.uavs[k, :, :2] - ch.uavs[k - 1, :, :2]).T) <= sc.step_distance + 1e-6
        )
        assert np.all(np.abs(wrap(dpsi)) <= math.pi)
    # every UAV received its own observation each step, and its neighbours'
    for k in range(1, st.steps + 1):
        for i in range(st.n_uavs):
            got = {o.uav for o in ch.received[k][i]}
            assert i in got
            assert got == {i, *np.flatnonzero(ch.neighbours[k, i]).tolist()}


def test_chase_scenario_takes_the_base_values() -> None:
    from crsaet.scenarios import resolve

    base = resolve("scenario1")
    sc = chase_scenario(0, SHORT, base)
    assert sc.area == base.area and sc.uav == base.uav and sc.comms == base.comms
    assert sc.n_targets == 1 and sc.n_uavs == SHORT.n_uavs and not sc.no_fly_zones


def test_gate_centroid_and_mass() -> None:
    g = Grid(size=(600.0, 600.0), cells=(10, 10))
    p = np.zeros(g.n_cells)
    p[g.index(5, 5)] = 1.0
    c = gate_centroid(p, np.array([300.0, 300.0]), 200.0, g)
    assert np.allclose(c, g.center(g.index(5, 5)))
    flat = gate_centroid(np.full(g.n_cells, 0.3), np.array([300.0, 300.0]), 200.0, g)
    assert np.allclose(flat, [300.0, 300.0])
    q = np.full(g.n_cells, 0.5)
    q[g.index(5, 5)] = 0.9
    q[g.index(0, 0)] = 0.7
    assert mass_on_target(q, g.center(g.index(5, 5)), 70.0, g, 0.5) == pytest.approx(2 / 3)
    assert mass_on_target(np.full(g.n_cells, 0.5), np.array([1.0, 1.0]), 70.0, g, 0.5) == 0.0


def test_small_study_through_the_store(
    tmp_path: Path, stop_each_write: Callable[[Callable[[], object], Path], None]
) -> None:
    variants = table9_variants() + table10_variants()
    db = tmp_path / "p.sqlite"
    res = run_prediction_study(
        seeds=range(2),
        out_dir=tmp_path / "out",
        figures_dir=tmp_path / "fig",
        settings=SHORT,
        variants=variants,
        db=db,
    )
    assert [r.label for r in res.rows] == [v.label for v in variants]
    n = 2 * SHORT.n_uavs * (SHORT.steps - 2 - SHORT.burn_in + 1)
    for r in res.rows:
        assert r.samples == n
        assert 0.0 <= r.direction_accuracy <= 100.0 and 0.0 <= r.mass <= 100.0
        assert 0.0 < r.rmse_1 < 1000.0 and 0.0 < r.rmse_3 < 1000.0 and r.localisation > 0.0
        assert 1.0 <= r.convergence <= SHORT.steps
    assert res.row("grid-only").direction_accuracy == 0.0  # no propagation: never moves
    # 8-connectivity is directional pi/6: one run serves both rows
    assert res.row("graph 8-connectivity").rmse_3 == res.row("directional pi/6").rmse_3
    with ResultStore(db) as store:
        assert store.count() == 2 * (len(variants) - 1)
    md = (tmp_path / "out" / "prediction_study.md").read_text()
    assert "Table 9" in md and "Table 10" in md and "grid-only" in md
    csv = (tmp_path / "out" / "prediction_study.csv").read_text().splitlines()
    assert csv[0].startswith("table,variant,direction_accuracy_pct")
    assert len(csv) == 1 + len(variants)
    assert (tmp_path / "fig" / "fig05_dg_effect.png").stat().st_size > 10_000
    assert (tmp_path / "fig" / "fig15_diffusion_patterns.png").stat().st_size > 10_000

    def again_from_the_store() -> None:
        run_prediction_study(
            seeds=range(2), out_dir=tmp_path / "out", figures_dir=tmp_path / "fig",
            settings=SHORT, variants=variants, db=db,
        )  # fmt: skip

    for folder in ("out", "fig"):  # a stop in any table or figure keeps the earlier ones
        stop_each_write(again_from_the_store, tmp_path / folder)
    # the same seeds give the same numbers, from the store or computed again, in a pool too
    again = run_prediction_study(seeds=range(2), settings=SHORT, variants=variants[:2], db=db)
    assert again.rows[0] == res.rows[0]
    fresh = run_prediction_study(seeds=range(2), settings=SHORT, variants=variants[:2], workers=2)
    assert fresh.rows == again.rows


def test_replayed_chases(tmp_path: Path) -> None:
    src = write_csv_tracks(tmp_path / "t.csv")
    st = StudySettings(
        steps=20, evade=False, replay=ReplayConfig(source=str(src), format="csv", time_scale=0.2)
    )
    ch = simulate_chase(1, st)
    step = np.diff(ch.target, axis=0)
    assert not ch.evading.any()
    # shape of the track (x 1.2 m/s, y a sine), speed scaled to the target's 40 m per step
    assert np.mean(np.hypot(*step.T)) == pytest.approx(40.0, rel=1e-6)
    assert np.all(step[:, 0] > 0.0)
    res = run_prediction_study(seeds=range(2), settings=st, variants=table9_variants())
    assert "replayed tracks" in res.to_markdown()


def test_command_prints_the_tables(tmp_path: Path) -> None:
    app = typer.Typer()
    register(app)

    @app.command()
    def other() -> None:  # a second command, so typer keeps sub-command names
        """Placeholder."""

    result = CliRunner().invoke(app, ["eval-prediction", "--seeds", "1", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "Table 9" in result.output and "Table 10" in result.output
    assert "Table 11" in result.output
    assert (tmp_path / "prediction_study.csv").exists()


def test_command_on_sdd_files(tmp_path: Path, sdd_root: Path) -> None:
    root = sdd_root
    app = typer.Typer()
    register(app)

    @app.command()
    def other() -> None:
        """Placeholder."""

    out = tmp_path / "out"
    args = ["eval-prediction", "--seeds", "2", "--targets", "sdd", "--sdd-root", str(root)]
    result = CliRunner().invoke(app, [*args, "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "replayed tracks" in result.output and "Table 9" in result.output
    assert (out / "prediction_study_sdd.md").exists()


@pytest.mark.slow
def test_directional_beats_isotropic_over_30_seeds() -> None:
    """Acceptance (issue 3): Table 10 over seeds 0-29."""
    res = run_prediction_study(seeds=range(30), workers=2, variants=table10_variants())
    iso = res.row("isotropic")
    dg = res.row("directional pi/6")
    assert dg.direction_accuracy > iso.direction_accuracy
    assert dg.rmse_3 < iso.rmse_3
    wins, seeds = res.paired_wins(dg.label)
    assert wins > seeds / 2
