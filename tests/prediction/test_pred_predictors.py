"""The four predictors and the factory (SPEC §5)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.reports import Report
from crsaet.config import PredictionConfig, Scenario
from crsaet.prediction import (
    DirectionalPredictor,
    GaussianPredictor,
    IsotropicPredictor,
    NonePredictor,
    Tracker,
    Tracks,
    make_predictor,
    stencil,
)
from crsaet.prediction.directional import (
    directional_fields,
    stretch,
    stretched_cells,
    stretched_in_place,
)
from crsaet.prediction.graph import diffuse, neighbour_mean

SCEN = Scenario.model_validate(
    {
        "uavs": [{"position": [100.0, 100.0]}, {"position": [5900.0, 100.0]}],
        "targets": [{"position": [3000.0, 3000.0]}, {"position": [1000.0, 1000.0]}],
    }
)
GRID = SCEN.grid
KNOW = Knowledge(
    step=1,
    poses=np.array([[100.0, 100.0, 0.0], [5900.0, 100.0, 0.0]]),
    active=np.array([True, True]),
    neighbours=np.zeros((2, 2), dtype=bool),
    reports=(Report(0, 0, (3030.0, 3030.0), 0.0, 8.0),),
)


def tracks_with(headings: list[float], peak: tuple[float, float] = (3030.0, 3030.0)) -> Tracks:
    t = Tracks.empty(2, 2)
    t.position[:, 0] = peak
    t.heading[:, 0] = headings
    t.speed[:, 0] = 8.0
    t.valid[:, 0] = True
    return t


def bump(centre: tuple[float, float] = (3030.0, 3030.0), sigma: float = 150.0) -> np.ndarray:
    d2 = np.sum((GRID.centers - np.asarray(centre)) ** 2, axis=1)
    return 0.05 + 0.9 * np.exp(-d2 / (2 * sigma**2))


def centroid_x_y(p: np.ndarray, centre: tuple[float, float], radius: float = 900.0) -> np.ndarray:
    d = np.hypot(*(GRID.centers - np.asarray(centre)).T)
    w = np.where(d <= radius, p - 0.05, 0.0)
    return (w[:, None] * GRID.centers).sum(axis=0) / w.sum()


def all_predictors(**kw: object) -> list[object]:
    return [
        make_predictor(PredictionConfig(kind=k, **kw), SCEN)
        for k in ("none", "gaussian", "isotropic", "directional")
    ]


def test_factory_names_and_types() -> None:
    preds = all_predictors()
    assert [p.name for p in preds] == ["none", "gaussian", "isotropic", "directional"]  # type: ignore[attr-defined]
    assert [type(p) for p in preds] == [
        NonePredictor,
        GaussianPredictor,
        IsotropicPredictor,
        DirectionalPredictor,
    ]


@settings(max_examples=20, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    gamma=st.sampled_from([0.02, 0.1, 0.2]),
    form=st.sampled_from(["row-sum", "flux"]),
)
def test_every_predictor_keeps_unit_interval(seed: int, gamma: float, form: str) -> None:
    rng = np.random.default_rng(seed)
    p = rng.random((2, GRID.n_cells)) ** 3
    p[:, rng.integers(0, GRID.n_cells, 50)] = 1.0
    t = Tracks.empty(2, 2)
    t.valid[:] = rng.random((2, 2)) < 0.8
    t.position[:] = rng.uniform(0.0, 6000.0, (2, 2, 2))
    t.heading[:] = rng.uniform(-math.pi, math.pi, (2, 2))
    t.speed[:] = 8.0
    for pred in all_predictors(gamma=gamma, diffusion_form=form):
        q = pred.predict(p, KNOW, t)  # type: ignore[attr-defined]
        assert q.shape == p.shape
        assert q.min() >= 0.0 and q.max() <= 1.0


def test_inactive_uavs_are_left_alone() -> None:
    k = Knowledge(
        step=1,
        poses=KNOW.poses,
        active=np.array([True, False]),
        neighbours=np.zeros((2, 2), dtype=bool),
        reports=KNOW.reports,
    )
    p = np.stack([bump(), bump()])
    for pred in all_predictors():
        q = pred.predict(p, k, tracks_with([0.0, 0.0]))  # type: ignore[attr-defined]
        assert np.array_equal(q[1], p[1])


def test_none_is_identity_and_returns_a_copy() -> None:
    p = np.stack([bump(), bump()])
    q = NonePredictor().predict(p, KNOW, tracks_with([0.0, 0.0]))
    assert np.array_equal(q, p) and q is not p


def test_gaussian_uses_reported_speed_in_cells() -> None:
    g = GaussianPredictor(SCEN)
    assert g.sigma_cells(KNOW) == pytest.approx((8.0 * 5.0 / 60.0, 8.0 * 5.0 / 60.0))
    p = np.stack([bump(), bump()])
    q = g.predict(p, KNOW, tracks_with([0.0, 0.0]))
    ref = ndimage.gaussian_filter(p[0].reshape(GRID.shape), 40.0 / 60.0, mode="reflect")
    assert np.allclose(q[0], ref.ravel())
    const = g.predict(np.full((2, GRID.n_cells), 0.5), KNOW, tracks_with([0.0, 0.0]))
    assert np.allclose(const, 0.5)


def test_isotropic_is_one_diffusion_step() -> None:
    p = np.stack([bump(), bump((1000.0, 1000.0))])
    q = IsotropicPredictor(PredictionConfig(kind="isotropic"), SCEN).predict(
        p, KNOW, tracks_with([0.0, 0.0])
    )
    assert np.allclose(q, diffuse(p, GRID, 0.1))


def test_large_gamma_uses_stable_substeps() -> None:
    pred = IsotropicPredictor(PredictionConfig(kind="isotropic", gamma=0.2), SCEN)
    assert pred.substeps == 2
    p = np.stack([bump(), bump()])
    q = pred.predict(p, KNOW, tracks_with([0.0, 0.0]))
    two = diffuse(diffuse(p, GRID, 0.2, dt=0.5), GRID, 0.2, dt=0.5)
    assert np.allclose(q, two)


@pytest.mark.parametrize("phi", [0.0, math.pi / 2, math.pi, -math.pi / 4])
def test_directional_moves_the_bump_along_the_track_heading(phi: float) -> None:
    centre = (3030.0, 3030.0)
    p = np.stack([bump(centre), bump(centre)])
    d = DirectionalPredictor(PredictionConfig(), SCEN)
    q = d.predict(p, KNOW, tracks_with([phi, phi + math.pi], centre))
    u = np.array([math.cos(phi), math.sin(phi)])
    shift0 = centroid_x_y(q[0], centre) - centre
    shift1 = centroid_x_y(q[1], centre) - centre
    # per UAV: each follows its own track's heading
    assert shift0 @ u > 3.0
    assert shift1 @ u < -3.0
    iso = IsotropicPredictor(PredictionConfig(kind="isotropic"), SCEN).predict(
        p, KNOW, Tracks.empty(2, 2)
    )
    assert abs((centroid_x_y(iso[0], centre) - centre) @ u) < 1e-6


def test_cells_outside_every_disc_diffuse_isotropically() -> None:
    p = np.stack([bump(), bump((900.0, 5100.0))])
    q = DirectionalPredictor(PredictionConfig(), SCEN).predict(p, KNOW, tracks_with([0.3, 0.3]))
    iso = diffuse(p, GRID, 0.1)
    d = np.hypot(*(GRID.centers - np.array([3030.0, 3030.0])).T)
    far = d > 600.0 + 2 * 60.0
    assert np.allclose(q[:, far], iso[:, far])


def test_stretching_fields_follow_eq_19_21() -> None:
    t = tracks_with([math.pi / 4, math.pi / 4], peak=(3030.0, 3030.0))
    f = directional_fields(
        GRID, t.position, t.heading, t.speed, t.valid, 600.0, math.pi / 18, 2.0, 0.5, 5.0
    )
    vbar = 8.0 * 5.0 / 60.0
    ahead = GRID.cell_at([3030.0 + 300.0, 3030.0 + 300.0])
    side = GRID.cell_at([3030.0 + 300.0, 3030.0 - 300.0])
    outside = GRID.cell_at([3030.0 + 700.0, 3030.0])
    flat0 = f.gain[0].ravel()
    assert flat0[ahead] == pytest.approx(0.5 * 2.0 * vbar)
    assert flat0[side] == pytest.approx(0.5 * vbar)
    assert flat0[outside] == 0.0 and np.isnan(f.heading[0].ravel()[outside])
    assert f.heading[0].ravel()[side] == pytest.approx(math.pi / 4)
    # the sector is 3 sigma_theta each side of the heading
    assert f.sector[0].sum() < 0.25 * np.isfinite(f.heading[0]).sum()
    q = stretch(np.stack([bump(), bump()]).reshape(2, *GRID.shape), f.gain, GRID)
    assert q.min() >= 0.0 and q.max() <= 1.0


def test_overlapping_discs_take_the_nearest_peak() -> None:
    t = Tracks.empty(1, 2)
    t.position[0] = [(3000.0, 3000.0), (3400.0, 3000.0)]
    t.heading[0] = [0.0, math.pi / 2]
    t.speed[0] = 8.0
    t.valid[0] = True
    f = directional_fields(
        GRID, t.position, t.heading, t.speed, t.valid, 600.0, math.pi / 6, 2.0, 0.5, 5.0
    )
    h = f.heading[0].ravel()
    assert h[GRID.cell_at([3150.0, 3000.0])] == pytest.approx(0.0)
    assert h[GRID.cell_at([3250.0, 3000.0])] == pytest.approx(math.pi / 2)


def test_tracker_and_predictor_work_together() -> None:
    cfg = PredictionConfig()
    tr = Tracker(GRID, cfg, SCEN)
    pred = make_predictor(cfg, SCEN)
    p = np.stack([bump(), bump()])
    for _ in range(3):
        p = pred.predict(p, KNOW, tr.update(p, KNOW))
    assert tr.tracks.valid[:, 0].all()  # started from the report in the knowledge
    assert p.min() >= 0.0 and p.max() <= 1.0


def test_compact_stretch_matches_eq_21_everywhere() -> None:
    rng = np.random.default_rng(5)
    p = rng.random((2, *GRID.shape))
    gain = np.where(rng.random(p.shape) < 0.3, rng.uniform(0.0, 1.0, p.shape), 0.0)
    gain[:, 0, :] = 0.7  # borders: mean over the existing neighbours
    ref = np.clip(p + gain * (neighbour_mean(p, GRID) - p), 0.0, 1.0)
    assert np.allclose(stretch(p, gain, GRID), ref)


@pytest.mark.parametrize("kernels", [True, False])
def test_stretch_in_place_gives_the_stretched_cells_and_restores_the_maps(
    kernels: bool, threads: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(stencil, "KERNEL_MIN_CELLS", 0 if kernels else 2**62)
    rng = np.random.default_rng(11)
    p = rng.uniform(-0.5, 1.5, (3, *GRID.shape))  # outside [0, 1]: the clip acts
    p[0, :3] = -0.0  # zero neighbourhoods: with a negative gain, -0.0 (which np.clip keeps)
    p[1, 5, 5] = np.nan
    idx = np.union1d(np.flatnonzero(rng.random(p.size) < 0.4), [0, 1, p.size - 1])
    gain = rng.uniform(-1.0, 2.0, idx.size)
    gain[rng.random(idx.size) < 0.2] = 0.0  # cells without a gain stay as they are
    gain[idx < 2 * GRID.shape[1]] = -0.5
    before = p.copy()
    cells, values = stretched_cells(before, idx, gain, GRID)
    want = before.copy()
    want.reshape(-1)[cells] = values
    assert np.signbit(want[0, 1, 1]) and np.isnan(want).any()  # the cases above happen
    with stretched_in_place(p, idx, gain, GRID):
        assert np.array_equal(p.view(np.uint64), want.view(np.uint64))
    assert np.array_equal(p.view(np.uint64), before.view(np.uint64))
    with (
        pytest.raises(ValueError, match="in place"),
        stretched_in_place(before[:, ::2], idx[:0], gain[:0], GRID),
    ):
        pass
