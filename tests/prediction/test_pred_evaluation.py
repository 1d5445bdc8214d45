"""The prediction study (paper Table 10/11): its chase generator, metrics and command."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from crsaet.geometry.angles import wrap
from crsaet.geometry.grid import Grid
from crsaet.prediction.cli import register
from crsaet.prediction.evaluation import (
    StudySettings,
    gate_centroid,
    run_prediction_study,
    simulate_chase,
    table10_variants,
)

SHORT = StudySettings(steps=20, record_step=10)


def test_chase_follows_the_target_model() -> None:
    st = StudySettings(steps=40)
    ch = simulate_chase(3, st)
    again = simulate_chase(3, st)
    assert np.array_equal(ch.target, again.target) and np.array_equal(ch.uavs, again.uavs)
    assert not np.array_equal(ch.target, simulate_chase(4, st).target)
    sc = ch.scenario
    assert ch.target.min() >= 0.0 and ch.target.max() <= 6000.0
    step = np.hypot(*np.diff(ch.target, axis=0).T)
    routine = ~ch.evading[1:]
    # routine moves are v T_s long (reflection keeps the length unless at a corner)
    assert np.allclose(step[routine], 8.0 * 5.0, atol=1e-6)
    for k in np.flatnonzero(ch.evading)[:10]:
        r = ch.target[k - 1] - ch.uavs[k, :, :2]
        d2 = np.sum(r * r, axis=1)
        near = d2 <= sc.targets[0].sense_radius ** 2
        v = np.sum(r[near] / d2[near, None], axis=0)
        move = ch.target[k] - ch.target[k - 1]
        inside = np.all((ch.target[k] > 0.0) & (ch.target[k] < 6000.0))
        if inside:  # Eq. 6: straight away from the UAVs in range
            assert abs(float(wrap(math.atan2(move[1], move[0]) - math.atan2(v[1], v[0])))) < 1e-9
    uav_step = np.hypot(*np.diff(ch.uavs[:, :, :2], axis=0).transpose(2, 0, 1))
    assert np.all(uav_step <= 125.0 + 1e-9)
    turn = np.abs(wrap(np.diff(ch.uavs[:, :, 2], axis=0)))
    assert np.all(turn <= math.pi / 4 + 1e-9)
    # every UAV observed its footprint every step
    assert all(len(obs) == st.n_uavs for obs in ch.observations[1:])


def test_gate_centroid() -> None:
    g = Grid(size=(600.0, 600.0), cells=(10, 10))
    p = np.zeros(g.n_cells)
    p[g.index(5, 5)] = 1.0
    c = gate_centroid(p, np.array([300.0, 300.0]), 200.0, g)
    assert np.allclose(c, g.center(g.index(5, 5)))
    flat = gate_centroid(np.full(g.n_cells, 0.3), np.array([300.0, 300.0]), 200.0, g)
    assert np.allclose(flat, [300.0, 300.0])


def test_small_study_writes_tables_and_figures(tmp_path: Path) -> None:
    variants = table10_variants()
    res = run_prediction_study(
        seeds=range(2),
        out_dir=tmp_path / "out",
        figures_dir=tmp_path / "fig",
        settings=SHORT,
        variants=variants,
    )
    assert [r.label for r in res.rows] == [v.label for v in variants]
    n = 2 * SHORT.n_uavs * (SHORT.steps - 2 - SHORT.burn_in + 1)
    for r in res.rows:
        assert r.samples == n
        assert 0.0 <= r.direction_accuracy <= 100.0
        assert 0.0 < r.rmse_1 < 1000.0 and 0.0 < r.rmse_3 < 1000.0
        assert len(r.seed_rmse_3) == 2
    md = (tmp_path / "out" / "prediction_study.md").read_text()
    assert "Table 10" in md and "Table 11" in md and "isotropic" in md
    csv = (tmp_path / "out" / "prediction_study.csv").read_text().splitlines()
    assert csv[0].startswith("table,variant,direction_accuracy_pct")
    assert len(csv) == 1 + len(variants)
    assert (tmp_path / "fig" / "fig05_dg_effect.png").stat().st_size > 10_000
    assert (tmp_path / "fig" / "fig15_diffusion_patterns.png").stat().st_size > 10_000
    # the same seeds give the same numbers
    again = run_prediction_study(seeds=range(2), settings=SHORT, variants=variants[:1])
    assert again.rows[0] == res.rows[0]


def test_command_prints_both_tables(tmp_path: Path) -> None:
    app = typer.Typer()
    register(app)

    @app.command()
    def other() -> None:  # a second command, so typer keeps sub-command names
        """Placeholder."""

    result = CliRunner().invoke(app, ["eval-prediction", "--seeds", "1", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "Table 10" in result.output and "Table 11" in result.output
    assert (tmp_path / "prediction_study.csv").exists()


@pytest.mark.slow
def test_directional_beats_isotropic_over_30_seeds() -> None:
    """Acceptance (issue 3): Table 10 over seeds 0-29."""
    res = run_prediction_study(seeds=range(30), workers=2)
    iso = res.row("isotropic")
    dg = res.row("directional pi/6")
    assert dg.direction_accuracy > iso.direction_accuracy
    assert dg.rmse_3 < iso.rmse_3
    wins, seeds = res.paired_wins(dg.label)
    assert wins > seeds / 2
