"""The numba diffusion kernel and the sparse DG-Prediction fields equal their numpy references
bit for bit (the fast path changes no result)."""

from __future__ import annotations

import functools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crsaet import parallel
from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.config import DiffusionForm, PredictionConfig, Scenario
from crsaet.geometry.grid import Grid
from crsaet.prediction import DirectionalPredictor, stencil
from crsaet.prediction.directional import stretch
from crsaet.prediction.graph import (
    HeadingField,
    diffuse,
    edge_angles,
    edge_weights,
    kernel,
    offsets,
)
from crsaet.prediction.isotropic import diffuse_substeps
from crsaet.prediction.stencil import uniform_stencil, uniform_stencil_reference

GRID = Grid(size=(6000.0, 4200.0), cells=(100, 70))
SCEN = Scenario.model_validate(
    {
        "uavs": [{"position": [100.0, 100.0]}, {"position": [5900.0, 100.0]}],
        "targets": [{"position": [3000.0, 3000.0]}],
    }
)
KNOW = Knowledge(
    step=1,
    poses=np.array([[100.0, 100.0, 0.0], [5900.0, 100.0, 0.0]]),
    active=np.array([True, True]),
    neighbours=np.zeros((2, 2), dtype=bool),
)


def bump(centre: tuple[float, float] = (3030.0, 3030.0), sigma: float = 150.0) -> np.ndarray:
    d2 = np.sum((SCEN.grid.centers - np.asarray(centre)) ** 2, axis=1)
    return 0.05 + 0.9 * np.exp(-d2 / (2 * sigma**2))


def maps(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Random maps with a uniform part (where the stencil must reproduce itself exactly)."""
    p = rng.random(shape) ** rng.uniform(0.3, 4.0)
    p[..., : max(shape[-2] // 2, 1), :] = 0.5
    return p


@pytest.mark.parametrize("connectivity", [4, 8])
@pytest.mark.parametrize("form", list(DiffusionForm))
@pytest.mark.parametrize("shape", [(3, 70, 100), (1, 1, 1), (2, 1, 7), (1, 6, 1), (2, 2, 3)])
def test_kernel_equals_ndimage_reference(
    connectivity: int, form: DiffusionForm, shape: tuple[int, int, int]
) -> None:
    rng = np.random.default_rng(sum(shape) + connectivity)
    o = offsets(connectivity)
    w = edge_weights(GRID, connectivity, 100.0)
    ang = edge_angles(GRID, connectivity)
    # isotropic weights, and one heading with a narrow kernel: weights below DBL_EPSILON,
    # which ndimage drops from the correlation
    for wk in (w, w * kernel(ang, 0.3, math.pi / 36), w * kernel(ang, 2.0, math.pi / 6)):
        p = maps(rng, shape)
        a = uniform_stencil(p, 0.1, o, wk, form)
        b = uniform_stencil_reference(p, 0.1, o, wk, form)
        assert np.array_equal(a, b)


def patchy(rng: np.random.Generator, shape: tuple[int, ...], tile: tuple[int, int]) -> np.ndarray:
    """Maps uniform but for a few rectangles, some at tile edges and grid borders, some
    uniform at another value (so tiles of several backgrounds are filled)."""
    b, ny, nx = shape
    p = np.full(shape, 0.5)
    p[:, : ny // 3] = 0.25  # a second background
    for _ in range(int(rng.integers(0, 6))):
        y = int(rng.choice([0, tile[0], tile[0] + 1, int(rng.integers(0, ny))])) % ny
        x = int(rng.choice([0, tile[1] - 1, tile[1] + 1, nx - 1, int(rng.integers(0, nx))])) % nx
        h, w = rng.integers(1, 12, 2)
        patch = rng.random((h, w))[: ny - y, : nx - x]
        p[int(rng.integers(0, b)), y : y + h, x : x + w] = patch
    return p


TILES = [(1, 1), (2, 3), (3, 7), (8, 64), (16, 16), (64, 5), (10**6, 10**6)]


@pytest.mark.parametrize("tile", TILES)
@pytest.mark.parametrize("connectivity", [4, 8])
@pytest.mark.parametrize("form", list(DiffusionForm))
def test_tiled_kernel_equals_reference_bit_for_bit(
    tile: tuple[int, int], connectivity: int, form: DiffusionForm
) -> None:
    """Uniform tiles are filled, the others computed: every cell has the reference's bits."""
    rng = np.random.default_rng(tile[0] * 7 + tile[1] + connectivity)
    o = offsets(connectivity)
    w = edge_weights(GRID, connectivity, 100.0)
    ang = edge_angles(GRID, connectivity)
    for wk in (w, w * kernel(ang, 0.3, math.pi / 36)):
        for shape in [(3, 70, 100), (2, 17, 130), (1, 3, 3), (2, 40, 2)]:
            p = patchy(rng, shape, tile)
            for c in (0.1, 0.03, -0.2):
                a = uniform_stencil(p, c, o, wk, form, tile=tile)
                b = uniform_stencil_reference(p, c, o, wk, form)
                assert np.array_equal(a.view(np.uint64), b.view(np.uint64))


def test_tiled_kernel_on_signed_zeros_and_non_finite_values() -> None:
    """Tiles of -0.0 next to +0.0, of NaN and of infinities: compared bit for bit (NaN
    anywhere in the neighbourhood makes the cell NaN both ways)."""
    o = offsets(8)
    w = edge_weights(GRID, 8, 100.0)
    p = np.zeros((4, 40, 140))
    p[0, :, 70:] = -0.0
    p[1, 10:30, 20:90] = np.nan
    p[2, 5:25, 30:100] = np.inf
    p[3] = -0.0
    for c in (0.1, -0.1):
        for tile in [(8, 64), (4, 4)]:
            a = uniform_stencil(p, c, o, w, DiffusionForm.ROW_SUM, tile=tile)
            with np.errstate(invalid="ignore"):  # inf - inf in the reference's numpy passes
                b = uniform_stencil_reference(p, c, o, w, DiffusionForm.ROW_SUM)
            assert np.array_equal(a, b, equal_nan=True)
            fin = np.isfinite(b)
            assert np.array_equal(a[fin].view(np.uint64), b[fin].view(np.uint64))
    with pytest.raises(ValueError, match="tile"):
        uniform_stencil(p, 0.1, o, w, DiffusionForm.ROW_SUM, tile=(0, 4))


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    frac=st.floats(0.0, 1.0),
    form=st.sampled_from(list(DiffusionForm)),
    per_cell_sigma=st.booleans(),
    threads=st.integers(1, 3),
)
def test_diffusion_fast_path_equals_reference(
    seed: int, frac: float, form: DiffusionForm, per_cell_sigma: bool, threads: int
) -> None:
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(stencil, "KERNEL_MIN_CELLS", 0)  # the kernels on these small maps too
        mp.setattr(parallel, "MIN_CELLS", 0)  # and the maps split over the threads
        parallel.set_threads(threads)
        try:
            check_fast_path(seed, frac, form, per_cell_sigma)
        finally:
            parallel.set_threads(None)


def check_fast_path(seed: int, frac: float, form: DiffusionForm, per_cell_sigma: bool) -> None:
    rng = np.random.default_rng(seed)
    p = maps(rng, (3, *GRID.shape))
    heading = np.where(rng.random(p.shape) < frac, rng.uniform(-4.0, 4.0, p.shape), np.nan)
    sig = rng.uniform(0.2, 0.8, p.shape) if per_cell_sigma else math.pi / 6
    kw = {"sigma_theta": sig, "form": form}
    ref = diffuse(p, GRID, 0.1, heading=heading, method="numpy", **kw)  # type: ignore[arg-type]
    assert np.array_equal(diffuse(p, GRID, 0.1, heading=heading, **kw), ref)  # type: ignore[arg-type]
    cells = np.flatnonzero(np.isfinite(heading))
    field = HeadingField(cells, heading.reshape(-1)[cells])
    assert np.array_equal(diffuse(p, GRID, 0.1, heading=field, **kw), ref)  # type: ignore[arg-type]
    # and the discretisation itself: the sparse matrix, to rounding
    sparse = diffuse(p, GRID, 0.1, heading=field, method="sparse", **kw)  # type: ignore[arg-type]
    np.testing.assert_allclose(sparse, ref, rtol=0.0, atol=1e-12)


def test_heading_field_outside_the_batch_is_refused() -> None:
    p = np.full((1, *GRID.shape), 0.5)
    with pytest.raises(ValueError, match="outside"):
        diffuse(p, GRID, 0.1, heading=HeadingField(np.array([p.size]), np.array([0.0])))


def test_dg_prediction_equals_the_dense_numpy_pipeline() -> None:
    """The predictor (sparse fields, kernel) against Eq. 19-30 on dense fields in numpy."""
    cfg = PredictionConfig()
    pred = DirectionalPredictor(cfg, SCEN)
    # two peaks close enough for their discs to overlap, one on the border
    p = np.stack([np.maximum(bump(), bump((3500.0, 3100.0))), bump((30.0, 3000.0))])
    tracks = Tracks.empty(2, 2)
    tracks.position[:, 0] = [(3030.0, 3030.0), (30.0, 3000.0)]
    tracks.position[0, 1] = (3500.0, 3100.0)
    tracks.heading[:, 0] = [0.3, -2.0]
    tracks.heading[0, 1] = 1.2
    tracks.speed[:] = 8.0
    tracks.valid[:, 0] = True
    tracks.valid[0, 1] = True
    before = p.copy()
    out = pred.predict(p, KNOW, tracks)
    assert np.array_equal(p, before)  # the posteriors are left as they were
    f = pred.fields(tracks, np.arange(2))
    q = stretch(p.reshape(2, *SCEN.grid.shape), f.gain, SCEN.grid)
    ref = np.clip(diffuse_substeps_numpy(q, cfg, pred.substeps, f.heading), 0.0, 1.0)
    assert np.array_equal(out, ref.reshape(out.shape))
    assert f.cells.size < 0.2 * p.size  # the fields are sparse


def diffuse_substeps_numpy(
    q: np.ndarray, cfg: PredictionConfig, substeps: int, heading: np.ndarray
) -> np.ndarray:
    for _ in range(substeps):
        q = diffuse(
            q,
            SCEN.grid,
            cfg.gamma,
            heading=heading,
            sigma_theta=cfg.sigma_theta,
            connectivity=cfg.connectivity,
            sigma_s=cfg.sigma_s,
            dt=cfg.dt / substeps,
            form=cfg.diffusion_form,
            method="numpy",
        )
    return q


def test_substeps_accept_a_heading_field() -> None:
    cfg = PredictionConfig(gamma=0.2)
    p = np.stack([bump()]).reshape(1, *SCEN.grid.shape)
    cells = np.arange(0, p.size, 7)
    field = HeadingField(cells, np.full(cells.size, 1.0))
    a = diffuse_substeps(p, SCEN.grid, cfg, 2, heading=field)
    b = diffuse_substeps(p, SCEN.grid, cfg, 2, heading=field.dense(p.shape))
    assert np.array_equal(a, b)


def test_cli_run_equals_a_run_on_the_reference_implementations(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`crsaet run` (numba kernels, bumps on their support) against an in-process mission on
    the engine's numpy forms (``kernels=False``), the ndimage stencil, the numpy correction
    and whole-map report bumps: the same result.json."""
    import crsaet.prediction.graph as graph
    import crsaet.prediction.isotropic as isotropic
    import crsaet.sim.engine as engine
    from crsaet.belief.reports import Bump
    from crsaet.config import dump_scenario
    from crsaet.scenarios import resolve
    from crsaet.sim.methods import get_method

    # the prediction scenario on 30 m cells: a batch of maps large enough for the kernels,
    # with large uniform regions (filled tiles)
    data = resolve("prediction").model_dump(mode="json")
    data["area"]["cells"] = [200, 200]
    big = Scenario.model_validate(data)
    assert stencil.compiled_pays(big.n_uavs * big.grid.n_cells)
    path = tmp_path / "big.toml"
    path.write_text(dump_scenario(big))
    out = tmp_path / "run"
    args = ["run", str(path), "--method", "crs-aet+", "--seed", "1", "--max-steps", "12"]
    r = subprocess.run(
        [sys.executable, "-m", "crsaet", *args, "--no-plot", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    cli = json.loads((out / "result.json").read_text())

    def whole_map_reports(
        prob: np.ndarray, bumps: list[Bump], rows: np.ndarray | None = None, **_: object
    ) -> None:
        sel = np.arange(prob.shape[0]) if rows is None else rows
        for b in bumps:
            prob[sel] = 1.0 - (1.0 - prob[sel]) * (1.0 - b.dense())

    # diffusion by the ndimage stencil and the numpy correction
    monkeypatch.setattr(isotropic, "diffuse", functools.partial(graph.diffuse, method="numpy"))
    monkeypatch.setattr(engine, "apply_reports", whole_map_reports)
    ref = engine.Mission(
        resolve(path), get_method("crs-aet+"), 1, record=False, max_steps=12, kernels=False
    ).run()
    want = json.loads(json.dumps(ref.to_dict()))
    for key in ("step_time_ms", *ref.TIMING_FIELDS):
        cli.pop(key, None)
        want.pop(key, None)
    assert cli == want
