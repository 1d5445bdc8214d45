"""The learned predictor: numpy inference equals the torch network, its guarantees, its
features, the shipped weights, deterministic training, and torch kept out of the package."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.maps import BeliefMaps
from crsaet.belief.tracks import Tracks
from crsaet.config import PredictionConfig, Scenario
from crsaet.errors import MethodError
from crsaet.prediction import make_predictor
from crsaet.prediction.learned import (
    ChiTracker,
    LearnedWeights,
    forward,
    geometry_features,
)


def small_scenario(zones: bool = False) -> Scenario:
    data: dict = {
        "area": {"size": [600.0, 420.0], "cells": [10, 7]},
        "uav": {"sensor_radius": 100.0},
        "uavs": [{"position": [50.0, 50.0]}, {"position": [500.0, 300.0]}],
        "targets": [{"position": [300.0, 200.0]}],
    }
    if zones:
        data["no_fly_zones"] = [{"center": [300.0, 210.0], "radius": 60.0}]
    return Scenario.model_validate(data)


def random_weights(seed: int = 0) -> LearnedWeights:
    rng = np.random.default_rng(seed)
    return LearnedWeights(
        (rng.normal(0, 0.5, (4, 16)), rng.normal(0, 0.3, (16, 16))),
        (rng.normal(0, 0.5, (8, 16)), rng.normal(0, 0.3, (32, 16))),
        (rng.normal(0, 0.1, 16), rng.normal(0, 0.1, 16)),
        rng.normal(0, 1.0, (16, 9)),
        rng.normal(0, 0.5, 9),
        {},
    )


def test_numpy_inference_equals_the_torch_network() -> None:
    torch = pytest.importorskip("torch")
    pytest.importorskip("torch_geometric")
    from crsaet.experiments.train_predictor import build_model, grid_edges, to_weights

    torch.manual_seed(3)
    model = build_model(16).double()
    for p in model.parameters():
        torch.nn.init.normal_(p, 0.0, 0.5)
    for ny, nx in ((7, 9), (1, 5), (12, 3)):
        e, o = grid_edges(ny, nx)
        rng = np.random.default_rng(ny)
        x = rng.random((ny * nx, 4))
        p = rng.random(ny * nx)
        ref = model(torch.tensor(x), torch.tensor(p), e, o).detach().numpy()
        got = forward(to_weights(model, {}), x.reshape(1, ny, nx, 4), p.reshape(1, ny, nx))
        assert np.allclose(got.reshape(-1), ref, atol=1e-12, rtol=0)


def test_prior_is_a_convex_combination() -> None:
    w = random_weights()
    rng = np.random.default_rng(1)
    x = rng.random((2, 7, 10, 4))
    p = rng.random((2, 7, 10))
    out = forward(w, x, p)
    assert out.min() >= 0.0 and out.max() <= 1.0
    # each value lies between the smallest and largest of its 3 x 3 neighbourhood
    pad = np.pad(p, ((0, 0), (1, 1), (1, 1)), constant_values=np.nan)
    win = np.stack([pad[:, r : r + 7, c : c + 10] for r in range(3) for c in range(3)], -1)
    assert np.all(out >= np.nanmin(win, -1) - 1e-12) and np.all(out <= np.nanmax(win, -1) + 1e-12)
    flat = forward(w, x, np.full((2, 7, 10), 0.37))
    assert np.allclose(flat, 0.37)  # a map with no information stays put


def test_geometry_features() -> None:
    sc = small_scenario(zones=True)
    geo = geometry_features(sc)
    g = sc.grid
    corner = int(g.cell_at(np.array([[30.0, 30.0]]))[0])
    assert geo[corner, 0] == pytest.approx(0.3)  # 30 m from the border, R_s = 100 m
    inside = int(g.cell_at(np.array([[300.0, 210.0]]))[0])
    assert geo[inside, 1] == 1.0
    assert 0.0 < geo[corner, 1] < geo[inside, 1]
    assert np.all(geometry_features(small_scenario())[:, 1] == 0.0)


def test_chi_equals_the_missions_uncertainty_under_one_hop_exchange() -> None:
    from crsaet.experiments.prediction_study import StudySettings, simulate_chase

    ch = simulate_chase(0, StudySettings(steps=12))
    sc = ch.scenario
    fleet = sc.uav
    n = ch.uavs.shape[1]
    maps = BeliefMaps.uniform(n, sc.grid.n_cells, 0.5)
    chi = ChiTracker(sc.grid, n, fleet.sensor_radius, fleet.uncertainty_decay)
    active = np.ones(n, dtype=bool)
    for k in range(1, 13):
        maps.fuse(ch.received[k], active, 0.8, 0.2, fleet.uncertainty_decay)
        know = Knowledge(k + 1, ch.uavs[k], active, ch.neighbours[k])
        assert np.allclose(chi.update(know), maps.unc)
        assert np.allclose(chi.update(know), maps.unc)  # once per step


def test_shipped_weights_run_in_a_mission_and_keep_bounds() -> None:
    w = LearnedWeights.load()
    assert w.meta["version"] == "learned-v1" and len(str(w.meta["training_hash"])) == 64
    sc = small_scenario()
    pred = make_predictor(PredictionConfig(kind="learned"), sc)
    rng = np.random.default_rng(0)
    p = rng.random((2, sc.grid.n_cells))
    know = Knowledge(
        1,
        np.array([[50.0, 50.0, 0.0], [500.0, 300.0, 0.0]]),
        np.array([True, False]),
        np.zeros((2, 2), bool),
    )
    out = pred.predict(p, know, Tracks.empty(2, 1))
    assert out.shape == p.shape and out.min() >= 0.0 and out.max() <= 1.0
    assert np.array_equal(out[1], p[1])  # an inactive UAV's row is left as given
    held = make_predictor(PredictionConfig(kind="learned", peak_hold=True), sc)
    assert np.all(held.predict(p, know, Tracks.empty(2, 1))[0] >= p[0])


def test_missing_weights_are_a_method_error(tmp_path: Path) -> None:
    with pytest.raises(MethodError, match="train-predictor"):
        LearnedWeights.load(tmp_path / "nope.npz")
    bad = tmp_path / "bad.npz"
    np.savez(bad, layers=2)
    with pytest.raises(MethodError, match="not a weights file"):
        LearnedWeights.load(bad)


def test_weights_round_trip(tmp_path: Path) -> None:
    w = random_weights(5)
    w2 = LearnedWeights(w.w_self, w.w_msg, w.bias, w.head_w, w.head_b, {"version": "x"})
    w2.save(tmp_path / "x.npz")
    back = LearnedWeights.load(tmp_path / "x.npz")
    assert back.meta == {"version": "x"}
    assert all(np.array_equal(a, b) for a, b in zip(back.w_msg, w.w_msg, strict=True))


def test_training_is_deterministic(tmp_path: Path) -> None:
    pytest.importorskip("torch")
    pytest.importorskip("torch_geometric")
    from crsaet.experiments.train_predictor import TrainConfig, run_training

    cfg = TrainConfig(sim_chases=1, sdd_chases=0, epochs=2, max_samples_per_chase=40)
    a = run_training(cfg, tmp_path / "a.npz", None)
    b = run_training(cfg, tmp_path / "b.npz", None)
    assert a["training_hash"] == b["training_hash"] and a["loss_per_epoch"] == b["loss_per_epoch"]
    wa, wb = LearnedWeights.load(tmp_path / "a.npz"), LearnedWeights.load(tmp_path / "b.npz")
    assert np.array_equal(wa.head_w, wb.head_w)
    c = run_training(
        TrainConfig(sim_chases=1, sdd_chases=0, epochs=2, seed=1, max_samples_per_chase=40),
        tmp_path / "c.npz",
        None,
    )
    assert c["training_hash"] != a["training_hash"]


def test_the_package_does_not_import_torch() -> None:
    code = (
        "import sys, pkgutil, importlib, crsaet\n"
        "skip = {'crsaet.experiments.train_predictor'}\n"
        "for m in pkgutil.walk_packages(crsaet.__path__, 'crsaet.'):\n"
        "    if m.name not in skip and not m.name.endswith('__main__'):\n"
        "        importlib.import_module(m.name)\n"
        "from crsaet.cli import app\n"
        "from crsaet.config import PredictionConfig, Scenario\n"
        "from crsaet.prediction import make_predictor\n"
        "s = Scenario.model_validate({'uavs': [{'position': [1, 1]}],\n"
        "                             'targets': [{'position': [9, 9]}]})\n"
        "make_predictor(PredictionConfig(kind='learned'), s)\n"
        "assert 'torch' not in sys.modules, 'torch was imported'\n"
        "assert 'torch_geometric' not in sys.modules\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
