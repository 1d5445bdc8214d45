"""The learned predictor: inference equals the torch network and, bit for bit, the plain
whole-array numpy form of its arithmetic; its guarantees, its features, the shipped weights,
deterministic training, and torch kept out of the package."""

from __future__ import annotations

import json
import math
import os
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
    OFFSETS,
    TILE,
    ChiTracker,
    LearnedPredictor,
    LearnedWeights,
    forward,
    geometry_features,
    node_features,
)
from crsaet.scenarios import resolve
from crsaet.sim.engine import Mission
from crsaet.sim.methods import get_method
from crsaet.sim.metrics import MissionResult

# --- the reference: the kernel's arithmetic (ARITHMETIC) in whole-array numpy ---------------


def shift_reference(a: np.ndarray, dr: int, dc: int) -> np.ndarray:
    """``out[..., r, c, :] = a[..., r + dr, c + dc, :]`` (zero outside)."""
    out = np.zeros_like(a)
    ny, nx = a.shape[-3], a.shape[-2]
    rs = slice(max(0, -dr), ny - max(0, dr))
    cs = slice(max(0, -dc), nx - max(0, dc))
    rd = slice(max(0, dr), ny - max(0, -dr) if dr < 0 else ny)
    cd = slice(max(0, dc), nx - max(0, -dc) if dc < 0 else nx)
    out[..., rs, cs, :] = a[..., rd, cd, :]
    return out


def valid_offsets_reference(ny: int, nx: int) -> np.ndarray:
    """``(ny, nx, 9)``: offset o of cell (r, c) lies inside the grid."""
    ones = np.ones((ny, nx, 1))
    return np.concatenate([shift_reference(ones, dr, dc) for dr, dc in OFFSETS], axis=-1) > 0.5


def exp_libm(a: np.ndarray) -> np.ndarray:
    """The C library's exp element by element (what ``math.exp`` and the kernel call)."""
    return np.vectorize(math.exp, otypes=[np.float64])(a)


def forward_reference(
    weights: LearnedWeights, features: np.ndarray, prob: np.ndarray
) -> np.ndarray:
    """:data:`ARITHMETIC` in whole-array numpy: zero-padded shifted copies, the sums written
    out term by term in their order, ``np.where`` for the grid's edges, ``math.exp``."""
    ny, nx = prob.shape[-2], prob.shape[-1]
    valid = valid_offsets_reference(ny, nx)
    deg = valid[..., 1:].sum(axis=-1, keepdims=True).astype(np.float64)
    h = features
    for ws, wm, b in zip(weights.w_self, weights.w_msg, weights.bias, strict=True):
        fin, fout = ws.shape
        wd, wc = ws - wm[fin:], wm[:fin] + wm[fin:]  # W_m = [A; B]: W_s - B and A + B
        total = np.zeros_like(h)
        for dr, dc in OFFSETS[1:]:
            total = total + shift_reference(h, dr, dc)  # + 0.0 outside: the sum is unchanged
        mean = total / deg
        z = np.broadcast_to(b, (*h.shape[:-1], fout))
        for k in range(fin):
            z = z + h[..., k : k + 1] * wd[k]
        for k in range(fin):
            z = z + mean[..., k : k + 1] * wc[k]
        h = np.where((z > 0.0) | np.isnan(z), z, 0.0)
    logits = np.broadcast_to(weights.head_b, (*h.shape[:-1], len(OFFSETS)))
    for k in range(h.shape[-1]):
        logits = logits + h[..., k : k + 1] * weights.head_w[k]
    logits = np.where(valid, logits, -np.inf)
    e = np.where(valid, exp_libm(logits - logits.max(axis=-1, keepdims=True)), 0.0)
    total = e[..., 0]
    for t in range(1, len(OFFSETS)):
        total = total + e[..., t]
    p = prob[..., None]
    out = np.zeros(prob.shape)
    for t, (dr, dc) in enumerate(OFFSETS):
        term = (e[..., t] / total) * shift_reference(p, dr, dc)[..., 0]
        out = out + np.where(valid[..., t], term, 0.0)
    return out


def chi_update_reference(chi: ChiTracker, knowledge: Knowledge) -> np.ndarray:
    """:meth:`ChiTracker.update` with a full-map mask and ``np.where`` per UAV."""
    if knowledge.step == chi.step:
        return chi.chi
    chi.step = knowledge.step
    if knowledge.step == 0:
        return chi.chi
    cells = chi.grid.footprint_indices(knowledge.poses[:, :2], chi.sensor_radius)
    for i in np.flatnonzero(knowledge.active).tolist():
        seen = np.zeros(chi.grid.n_cells, dtype=bool)
        for j in [i, *np.flatnonzero(knowledge.neighbours[i]).tolist()]:
            seen[cells[j]] = True
        chi.chi[i] *= np.where(seen, chi.eta, 1.0 - chi.eta)
    return chi.chi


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


def random_weights(seed: int = 0, hidden: int = 16, layers: int = 2) -> LearnedWeights:
    rng = np.random.default_rng(seed)
    dims = [4] + [hidden] * layers
    return LearnedWeights(
        tuple(rng.normal(0, 0.5, (dims[i], dims[i + 1])) for i in range(layers)),
        tuple(rng.normal(0, 0.3, (2 * dims[i], dims[i + 1])) for i in range(layers)),
        tuple(rng.normal(0, 0.1, dims[i + 1]) for i in range(layers)),
        rng.normal(0, 1.0, (hidden, 9)),
        rng.normal(0, 0.5, 9),
        {},
    )


def test_inference_equals_the_torch_network() -> None:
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


def border_maps(rng: np.random.Generator, b: int, ny: int, nx: int) -> np.ndarray:
    """Random maps with exact zeros and ones, and mass on the border rows and columns."""
    p = rng.random((b, ny, nx))
    p[rng.random(p.shape) < 0.15] = 0.0
    p[rng.random(p.shape) < 0.05] = 1.0
    p[:, 0, :] = rng.random((b, nx))
    p[:, :, -1] = 0.0
    if ny > 1 and nx > 1:
        p[:, -1, 0] = 1.0
    return p


def features_of(rng: np.random.Generator, p: np.ndarray) -> np.ndarray:
    b, ny, nx = p.shape
    chi = rng.random((b, ny * nx))
    chi[:, ::7] = 1.0
    geo = np.stack([np.minimum(rng.random(ny * nx) * 2, 1.0), np.zeros(ny * nx)], axis=1)
    return node_features(p.reshape(b, -1), chi, geo).reshape(b, ny, nx, 4)


@pytest.mark.parametrize("batch", [1, 3, 7])
def test_forward_equals_the_reference_bit_for_bit(batch: int) -> None:
    rng = np.random.default_rng(batch)
    other = (random_weights(batch), random_weights(batch, 12), random_weights(batch, 5, 3))
    for weights in (LearnedWeights.load(), *other):  # widths off the kernel's blocks of 8
        for ny, nx in ((7, 10), (1, 5), (6, 1), (2, 2), (23, 31), (100, 100)):
            p = border_maps(rng, batch, ny, nx)
            x = features_of(rng, p)
            ref = forward_reference(weights, x, p)
            for tile in (TILE, (1, 1), (3, 5), (200, 200)):
                got = forward(weights, x, p, tile)
                assert got.dtype == np.float64 and got.flags.c_contiguous
                assert np.array_equal(got, ref), (ny, nx, tile)


def uniform_ground(
    rng: np.random.Generator, b: int, ny: int, nx: int
) -> tuple[np.ndarray, np.ndarray]:
    """Maps of one background (features and probability) with a few small patches that
    differ, some in one feature only, at random places (near tile edges included)."""
    p = np.full((b, ny, nx), 0.37)
    x = np.empty((b, ny, nx, 4))
    x[..., 0], x[..., 1], x[..., 2], x[..., 3] = 0.37, 0.61, 1.0, 0.0
    for m in range(b):
        for _ in range(rng.integers(0, 6)):
            r, c = rng.integers(0, ny), rng.integers(0, nx)
            s = (slice(r, r + rng.integers(1, 3)), slice(c, c + rng.integers(1, 3)))
            k = rng.integers(0, 5)  # 4: the probability only (the features keep theirs)
            if k == 4:
                p[m][s] = rng.random()
            else:
                x[m][(*s, k)] = rng.random()
                if k == 0:
                    p[m][s] = x[m][(*s, 0)]
    return x, p


def test_uniform_tiles_are_filled_with_the_arithmetics_value() -> None:
    rng = np.random.default_rng(11)
    for trial in range(40):
        weights = LearnedWeights.load() if trial % 4 else random_weights(trial, 12, 3)
        ny, nx = int(rng.integers(8, 60)), int(rng.integers(8, 70))
        x, p = uniform_ground(rng, 2, ny, nx)
        ref = forward_reference(weights, x, p)
        for tile in (TILE, (4, 4), (5, 7), (1, 3)):
            assert np.array_equal(forward(weights, x, p, tile), ref), (trial, ny, nx, tile)
    # a background cell's value differs from the background itself (ulps): the fill is the
    # arithmetic's value, not a copy of the probability
    x, p = uniform_ground(np.random.default_rng(0), 1, 40, 80)
    x[:], p[:] = x[0, 0, 0], 0.37
    weights = LearnedWeights.load()
    out = forward(weights, x, p)
    assert np.unique(out[0, 2:-2, 2:-2]).size == 1 and out[0, 20, 40] == ref_cell(weights, x, p)
    assert out[0, 20, 40] != 0.37  # 0.36999999999999994 with the shipped weights


def ref_cell(weights: LearnedWeights, x: np.ndarray, p: np.ndarray) -> float:
    return float(forward_reference(weights, x[:, 15:26, 35:46], p[:, 15:26, 35:46])[0, 5, 5])


def test_forward_refuses_mismatched_shapes_and_empty_tiles() -> None:
    w = LearnedWeights.load()
    with pytest.raises(ValueError, match="do not match"):
        forward(w, np.zeros((1, 4, 5, 3)), np.zeros((1, 4, 5)))
    with pytest.raises(ValueError, match="do not match"):
        forward(w, np.zeros((1, 4, 5, 4)), np.zeros((1, 5, 4)))
    with pytest.raises(ValueError, match="tile sides"):
        forward(w, np.zeros((1, 4, 5, 4)), np.zeros((1, 4, 5)), (0, 4))


def test_forward_on_a_single_cell_is_nan_like_the_reference() -> None:
    # no neighbour: the mean divides 0 by 0 in both forms (a 1-cell grid is degenerate)
    rng = np.random.default_rng(0)
    p = rng.random((2, 1, 1))
    x = features_of(rng, p)
    with np.errstate(invalid="ignore"):
        ref = forward_reference(random_weights(), x, p)
        got = forward(random_weights(), x, p)
    assert np.all(np.isnan(ref)) and np.array_equal(got, ref, equal_nan=True)


def test_node_features_are_the_concatenated_maps() -> None:
    rng = np.random.default_rng(2)
    p, chi, geo = rng.random((3, 20)), rng.random((3, 20)), rng.random((20, 2))
    ref = np.concatenate([p[..., None], chi[..., None], np.broadcast_to(geo, (3, 20, 2))], -1)
    assert np.array_equal(node_features(p, chi, geo), ref)
    buf = np.full((3, 20, 4), np.nan)
    assert node_features(p, chi, geo, buf) is buf and np.array_equal(buf, ref)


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


def test_chi_update_equals_the_reference_bit_for_bit() -> None:
    from crsaet.experiments.prediction_study import StudySettings, simulate_chase

    ch = simulate_chase(1, StudySettings(steps=15))
    sc = ch.scenario
    n = ch.uavs.shape[1]
    fast = ChiTracker(sc.grid, n, sc.uav.sensor_radius, sc.uav.uncertainty_decay)
    ref = ChiTracker(sc.grid, n, sc.uav.sensor_radius, sc.uav.uncertainty_decay)
    rng = np.random.default_rng(0)
    for k in range(0, 16):
        active = np.asarray(rng.random(n) < 0.8, dtype=bool)
        know = Knowledge(k, ch.uavs[k], active, ch.neighbours[k])
        assert np.array_equal(fast.update(know), chi_update_reference(ref, know))
    assert np.any(fast.chi < 1.0)


def missions_with(monkeypatch: pytest.MonkeyPatch, reference: bool, spec: str) -> dict:
    import crsaet.prediction.learned as learned

    with monkeypatch.context() as m:
        if reference:
            m.setattr(learned, "forward", forward_reference)
            m.setattr(ChiTracker, "update", chi_update_reference)
        scenario, seed = spec.split(":")
        mission = Mission(resolve(scenario), get_method("crs-aet-learned+"), int(seed),
                          record=False, max_steps=8)  # fmt: skip
        return mission.run().deterministic_dict()


def test_a_mission_without_zones_fills_uniform_ground_as_the_reference(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The built-in scenarios all have no-fly zones, whose feature leaves no uniform tile;
    a generated one without zones and without intel reports (uniform prior) has mostly
    uniform ground: every prediction of 8 steps against the reference forward."""
    from crsaet.scenarios.generate import generate

    sc = generate("corner-no-intel", 2)
    assert not sc.no_fly_zones and sc.grid.n_cells > 10_000
    original = LearnedPredictor.predict
    filled: list[float] = []

    def checked(self: LearnedPredictor, prob, knowledge, tracks):
        got = original(self, prob, knowledge, tracks)
        with monkeypatch.context() as m:
            m.setattr("crsaet.prediction.learned.forward", forward_reference)
            assert np.array_equal(got, original(self, prob, knowledge, tracks))
        filled.append(float(np.mean(got == np.median(got))))  # the background's share
        return got

    with monkeypatch.context() as m:
        m.setattr(LearnedPredictor, "predict", checked)
        Mission(sc, get_method("crs-aet-learned+"), 0, record=False, max_steps=8).run()
    assert len(filled) >= 7 and min(filled) > 0.5  # most of every prior is uniform ground


def test_missions_equal_those_of_the_reference_forward(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    calls: list[int] = []
    original = LearnedPredictor.predict

    def checked(self: LearnedPredictor, prob, knowledge, tracks):
        calls.append(1)
        got = original(self, prob, knowledge, tracks)
        with monkeypatch.context() as m:
            m.setattr("crsaet.prediction.learned.forward", forward_reference)
            assert np.array_equal(got, original(self, prob, knowledge, tracks))
        return got

    with monkeypatch.context() as m:
        m.setattr(LearnedPredictor, "predict", checked)
        missions_with(monkeypatch, False, "scenario2:1")
    assert len(calls) >= 7  # every prediction step of the mission was checked
    ref = missions_with(monkeypatch, True, "scenario1:0")
    assert ref == missions_with(monkeypatch, False, "scenario1:0")
    # and what users run: the CLI in a subprocess gives the reference's result
    out = tmp_path / "run"
    r = subprocess.run(
        [sys.executable, "-m", "crsaet", "run", "scenario1", "--method", "crs-aet-learned+",
         "--seed", "0", "--max-steps", "8", "--no-plot", "--out", str(out)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    res = MissionResult.from_dict(json.loads((out / "result.json").read_text()))
    assert res.deterministic_dict() == ref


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
    # shapes that do not chain are refused, at load and when built (the kernel reads unchecked)
    w = random_weights(3)
    cut = LearnedWeights(w.w_self, w.w_msg, w.bias, w.head_w, w.head_b, {})
    cut.save(tmp_path / "ok.npz")
    np.savez(tmp_path / "cut.npz", **{**np.load(tmp_path / "ok.npz"), "head_w": w.head_w[:8]})
    with pytest.raises(MethodError, match=r"cut.npz: not a weights file .*head \(8, 9\)"):
        LearnedWeights.load(tmp_path / "cut.npz")
    for args, what in (
        ((w.w_self, w.w_msg[:1], w.bias, w.head_w, w.head_b), "2 self, 1 message"),
        (((w.w_self[0], w.w_self[0]), w.w_msg, w.bias, w.head_w, w.head_b), "layer 1: W_s"),
        ((w.w_self, (w.w_msg[0][:4], w.w_msg[1]), w.bias, w.head_w, w.head_b), "layer 0: W_m"),
        ((w.w_self, w.w_msg, w.bias, w.head_w, w.head_b[:8]), "head"),
    ):
        with pytest.raises(MethodError, match=what):
            LearnedWeights(*args, {})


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


def test_a_second_process_loads_the_kernel_from_the_cache(tmp_path: Path) -> None:
    """``cache=True`` must hold: in a fresh numba cache, the first process compiles the
    kernel and writes it; a second one loads it and writes nothing (a kernel numba cannot
    cache, a closure over arrays for example, is compiled again in every process: seconds
    at every mission's first step)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    code = (
        "import numpy as np\n"
        "from crsaet.prediction.learned import LearnedWeights, forward\n"
        "forward(LearnedWeights.load(), np.random.rand(2, 9, 11, 4), np.random.rand(2, 9, 11))\n"
    )

    def files() -> dict[str, int]:
        return {str(f.relative_to(tmp_path)): f.stat().st_mtime_ns for f in tmp_path.rglob("*")}

    def run() -> None:
        r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr

    run()
    first = files()
    assert any(name.endswith(".nbc") for name in first)
    run()
    assert files() == first
