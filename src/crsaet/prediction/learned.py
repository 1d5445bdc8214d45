"""The learned predictor (``prediction.kind = "learned"``): message passing on the grid graph.

Role (docs/prediction.md, "The learned predictor"): like the analytical predictors it maps
each UAV's posterior to its one-step prior. Each cell's prior is a **convex combination** of
its own and its 8 neighbours' posterior values,

    p_s(m) = sum_{o in {0} + N8(m)} a_{m,o} p(m + o),   a_{m,.} = softmax(head(h_m)),

with weights from a small message-passing network over the 8-connected grid graph. So the
prior stays in [0, 1], a map with no information (constant) stays as it is, and the network
only learns where probability flows. Node features h_m = [p_m, chi_m, f_geo]:

* ``p_m``: the UAV's posterior;
* ``chi_m``: its uncertainty (SPEC Eq. 8-9), rebuilt by the predictor from what the UAV
  knows: every step the cells within R_s of its own and its neighbours' poses (where the
  observations it fused were taken) decay by eta, the others by 1 - eta. This equals the
  mission's ``BeliefMaps.unc`` under loss-free one-hop exchange;
* ``f_geo``: the distance to the area's border (in R_s, capped at 1) and the nearness of the
  no-fly zones, ``exp(-clearance / R_s)`` (1 inside a zone, 0 without zones).

Layers (the same in :mod:`crsaet.experiments.train_predictor`, written with PyTorch Geometric):

    h' = relu(W_s h_m + mean_{n in N8(m)} W_m [h_n, h_n - h_m] + b)    (twice, 4 -> 16 -> 16)

Inference is one numba kernel (:func:`forward`; no linear algebra library, no torch) from
the stored weights (``prediction/weights/learned-v1.npz``), cell by cell in a fixed order
(:data:`ARITHMETIC`) and tile by tile, filling the tiles of uniform ground with one value;
torch is needed only to train the weights (``crsaet train-predictor``, extra ``[learn]``).
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.config import PredictionConfig, Scenario
from crsaet.errors import MethodError
from crsaet.geometry.grid import Grid
from crsaet.outputs import replaced
from crsaet.prediction import buffers
from crsaet.prediction.base import map_active_rows
from crsaet.prediction.stencil import tile_edges

WEIGHTS_VERSION = "learned-v1"
"""The shipped weights."""
OFFSETS: tuple[tuple[int, int], ...] = (
    (0, 0),
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (0, -1),
    (0, 1),
    (1, -1),
    (1, 0),
    (1, 1),
)
"""(row, column) offsets of the head's 9 weights: the cell itself, then its 8 neighbours."""
_DR = np.array([o[0] for o in OFFSETS], dtype=np.int64)
_DC = np.array([o[1] for o in OFFSETS], dtype=np.int64)
N_FEATURES = 4
"""p, chi, border distance, zone nearness."""
TILE = (16, 32)
"""Rows and columns of the kernel's tiles (:func:`forward`): a uniform tile costs one cell's
arithmetic; a tile that is not pays its cells and the first layer again on a halo of one cell
(the cheap layer: 4 inputs)."""
ARITHMETIC = """\
Per cell m, in this order, in float64 without reassociation or fused multiply-add:
1. per layer, mean_k = (sum over the in-grid neighbours n in the order of OFFSETS, from +0.0,
   of h_n[k]) / (their count); z_j = b_j, then + h_m[k] (W_s - B)[k, j] for k = 0, 1, ...,
   then + mean_k (A + B)[k, j] for k = 0, 1, ... (W_m = [A; B], so that
   W_m [h_n, h_n - h_m] averaged is mean (A + B) - h_m B); h'_j = z_j if z_j > 0 or NaN, else 0;
2. logits l_t = c_t, then + h_m[k] W_h[k, t] for k = 0, 1, ...;
3. over the in-grid offsets t (the cell itself always): the maximum M (NaN wins), e_t =
   exp(l_t - M) (the C library's exp), total = e_0 + e_1 + ... in the order of OFFSETS;
4. prior = sum over the in-grid t, from +0.0, in the order of OFFSETS, of (e_t / total) p(m + o_t).
So a cell's prior depends on the features within L cells (L layers) and the probabilities
within one cell, and on nothing else: not on the grid's size, the tile or the machine's BLAS.
"""
"""The floating-point operations of :func:`forward`, which ``tests/prediction/test_pred_learned.py``
writes again in whole-array numpy as the reference."""


def _shape_problem(w: LearnedWeights) -> str | None:
    """What is wrong with the shapes of ``w``'s parameters, or None."""
    n = len(w.w_self)
    if n < 1 or len(w.w_msg) != n or len(w.bias) != n:
        return f"{n} self, {len(w.w_msg)} message and {len(w.bias)} bias layers"
    width = w.w_self[0].shape[0] if w.w_self[0].ndim == 2 else -1
    for i, (ws, wm, b) in enumerate(zip(w.w_self, w.w_msg, w.bias, strict=True)):
        if ws.ndim != 2 or ws.shape[0] != width:
            return f"layer {i}: W_s {ws.shape} does not take {width} inputs"
        if wm.shape != (2 * width, ws.shape[1]) or b.shape != (ws.shape[1],):
            return f"layer {i}: W_m {wm.shape} or bias {b.shape} do not fit W_s {ws.shape}"
        width = ws.shape[1]
    k = len(OFFSETS)
    if w.head_w.shape != (width, k) or w.head_b.shape != (k,):
        return f"head {w.head_w.shape} and {w.head_b.shape}, expected ({width}, {k}) and ({k},)"
    return None


@dataclass(frozen=True)
class LearnedWeights:
    """The network's parameters (numpy) and the metadata they were stored with."""

    w_self: tuple[NDArray[np.float64], ...]
    w_msg: tuple[NDArray[np.float64], ...]
    bias: tuple[NDArray[np.float64], ...]
    head_w: NDArray[np.float64]
    head_b: NDArray[np.float64]
    meta: dict[str, object]

    def __post_init__(self) -> None:
        """Refuse parameters whose shapes do not chain (the kernel reads them unchecked)."""
        problem = _shape_problem(self)
        if problem:
            raise MethodError(f"learned predictor weights: {problem}")

    @classmethod
    def load(cls, path: str | Path | None = None) -> LearnedWeights:
        """Read weights from ``path`` (.npz, with a .json beside it); None: the shipped ones."""
        if path is None:
            base = resources.files("crsaet.prediction") / "weights"
            npz = Path(str(base / f"{WEIGHTS_VERSION}.npz"))
        else:
            npz = Path(path)
        if not npz.is_file():
            raise MethodError(
                f"prediction.learned_weights {npz}: no such weights file; train one with "
                "`crsaet train-predictor` or leave the key out for the shipped weights"
            )
        meta_path = npz.with_suffix(".json")
        meta = json.loads(meta_path.read_text(encoding="utf-8")) if meta_path.is_file() else {}
        try:
            with np.load(npz) as z:
                layers = int(z["layers"])
                return cls(
                    tuple(np.asarray(z[f"w_self{i}"], dtype=np.float64) for i in range(layers)),
                    tuple(np.asarray(z[f"w_msg{i}"], dtype=np.float64) for i in range(layers)),
                    tuple(np.asarray(z[f"bias{i}"], dtype=np.float64) for i in range(layers)),
                    np.asarray(z["head_w"], dtype=np.float64),
                    np.asarray(z["head_b"], dtype=np.float64),
                    meta,
                )
        except (KeyError, ValueError, OSError, MethodError) as exc:
            raise MethodError(
                f"prediction.learned_weights {npz}: not a weights file ({exc})"
            ) from None

    @property
    def n_features(self) -> int:
        """The node features the first layer reads."""
        return int(self.w_self[0].shape[0])

    @functools.cached_property
    def packed(
        self,
    ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """What the kernel multiplies by, built once per weights: the layer widths ``dims``
        ``(L + 1,)``, and per layer, zero-padded to the widest, ``W_s - B`` and ``A + B``
        ``(L, F, F)`` and the bias ``(L, F)``, with ``W_m = [A; B]`` (:data:`ARITHMETIC`)."""
        dims = np.array(
            [self.w_self[0].shape[0], *(w.shape[1] for w in self.w_self)], dtype=np.int64
        )
        f = int(dims.max())
        n = len(self.w_self)
        wd, wc, bias = np.zeros((n, f, f)), np.zeros((n, f, f)), np.zeros((n, f))
        for i, (ws, wm, b) in enumerate(zip(self.w_self, self.w_msg, self.bias, strict=True)):
            fin, fout = ws.shape
            wd[i, :fin, :fout] = ws - wm[fin:]
            wc[i, :fin, :fout] = wm[:fin] + wm[fin:]
            bias[i, :fout] = b
        return dims, wd, wc, bias

    def save(self, path: Path) -> None:
        """Write ``path`` (.npz) and the metadata as JSON beside it."""
        arrays: dict[str, NDArray[np.float64] | int] = {"layers": len(self.w_self)}
        for i in range(len(self.w_self)):
            arrays[f"w_self{i}"] = self.w_self[i]
            arrays[f"w_msg{i}"] = self.w_msg[i]
            arrays[f"bias{i}"] = self.bias[i]
        arrays["head_w"] = self.head_w
        arrays["head_b"] = self.head_b
        path.parent.mkdir(parents=True, exist_ok=True)
        npz = path if path.suffix == ".npz" else Path(f"{path}.npz")  # as np.savez names it
        with replaced(npz) as part:  # a stopped write leaves no half a file
            np.savez(part, **arrays)  # type: ignore[arg-type]
        with replaced(path.with_suffix(".json")) as part:
            part.write_text(
                json.dumps(self.meta, indent=2, sort_keys=True) + "\n", encoding="utf-8"
            )


def forward(
    weights: LearnedWeights,
    features: NDArray[np.float64],
    prob: NDArray[np.float64],
    tile: tuple[int, int] = TILE,
) -> NDArray[np.float64]:
    """The network on maps: ``features (B, ny, nx, 4)``, ``prob (B, ny, nx)`` -> prior.

    One compiled kernel (:func:`_kernel`) walks each map tile by tile and does, for every
    cell, the floating-point operations of :data:`ARITHMETIC` in that order, so a cell's
    value depends only on the values around it, not on the grid's size or on a linear algebra
    library. A tile whose neighbourhood of ``layers`` cells lies inside the grid and holds one
    feature vector in every cell (bit for bit; so does the probability one cell around it)
    gets in every cell the value that arithmetic gives for that vector, computed once and
    filled: the ground no UAV has seen and no report touched costs one read and one write.
    ``tile`` (rows, columns) changes no value. The prior returned is a new array.
    """
    if min(tile) < 1:
        raise ValueError(f"tile sides must be >= 1, got {tile}")
    x = np.ascontiguousarray(features, dtype=np.float64)
    p = np.ascontiguousarray(prob, dtype=np.float64)
    if x.shape[:-1] != p.shape or x.shape[-1] != weights.n_features:
        raise ValueError(
            f"features {x.shape} and prob {p.shape} do not match "
            f"(B, ny, nx, {weights.n_features}) and (B, ny, nx)"
        )
    out = buffers.empty(p.shape)  # recycled memory in a mission; the kernel writes every cell
    if out.size == 0:
        return out
    dims, wd, wc, bias = weights.packed
    _, ny, nx = p.shape
    band = len(weights.w_self)  # the border bands no uniform tile can reach
    ey, ex = tile_edges(ny, int(tile[0]), band), tile_edges(nx, int(tile[1]), band)
    _kernel()(
        x, x.view(np.uint64), p, p.view(np.uint64), _DR, _DC, dims, wd, wc, bias,
        weights.head_w, weights.head_b, ey, ex, out,
    )  # fmt: skip
    return out


@functools.cache
def _kernel() -> Any:
    """The compiled kernel of :func:`forward` (:mod:`crsaet.prediction.learned_kernels`:
    numba is imported, and the kernel loaded or compiled, on first use)."""
    from crsaet.prediction import learned_kernels

    return learned_kernels.run


def geometry_features(scenario: Scenario) -> NDArray[np.float64]:
    """``(M, 2)``: distance to the border / R_s (capped at 1) and zone nearness (module doc)."""
    grid = scenario.grid
    xy = grid.centers
    lx, ly = scenario.area.size
    r_s = scenario.uav.sensor_radius
    border = np.minimum.reduce([xy[:, 0], lx - xy[:, 0], xy[:, 1], ly - xy[:, 1]]) / r_s
    near = np.zeros(grid.n_cells)
    for z in scenario.no_fly_zones:
        clear = np.hypot(xy[:, 0] - z.center[0], xy[:, 1] - z.center[1]) - z.radius
        near = np.maximum(near, np.exp(-np.maximum(clear, 0.0) / r_s))
    return np.stack([np.minimum(border, 1.0), near], axis=1)


class ChiTracker:
    """Each UAV's uncertainty map chi rebuilt from the poses it knows (module doc)."""

    def __init__(self, grid: Grid, n_uavs: int, sensor_radius: float, eta: float) -> None:
        self.grid = grid
        self.sensor_radius = sensor_radius
        self.eta = eta
        self.chi = np.ones((n_uavs, grid.n_cells))
        self.step: int | None = None

    def update(self, knowledge: Knowledge) -> NDArray[np.float64]:
        """Advance to ``knowledge.step`` (once per step; step 0 has no observation yet)."""
        if knowledge.step == self.step:
            return self.chi
        self.step = knowledge.step
        if knowledge.step == 0:
            return self.chi
        cells = self.grid.footprint_indices(knowledge.poses[:, :2], self.sensor_radius)
        for i in np.flatnonzero(knowledge.active).tolist():
            js = [i, *np.flatnonzero(knowledge.neighbours[i]).tolist()]
            seen = np.concatenate([cells[j] for j in js])  # repeats write the same value
            row = self.chi[i]
            kept = row[seen] * self.eta
            row *= 1.0 - self.eta
            row[seen] = kept
        return self.chi


def node_features(
    prob: NDArray[np.float64],
    chi: NDArray[np.float64],
    geo: NDArray[np.float64],
    out: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """``(B, M, 4)`` features h_m = [p, chi, border, zone] of ``(B, M)`` maps (into ``out``
    if given)."""
    x = np.empty((*prob.shape, N_FEATURES)) if out is None else out
    x[..., 0] = prob
    x[..., 1] = chi
    x[..., 2:] = geo
    return x


class LearnedPredictor:
    """``learned``: the message-passing predictor, inference by one numba kernel (module doc)."""

    name = "learned"

    def __init__(self, config: PredictionConfig, scenario: Scenario) -> None:
        self.weights = LearnedWeights.load(config.learned_weights)
        self.grid = scenario.grid
        self.geo = geometry_features(scenario)
        self.chi = ChiTracker(
            self.grid, scenario.n_uavs, scenario.uav.sensor_radius, scenario.uav.uncertainty_decay
        )
        self._x: NDArray[np.float64] | None = None  # the features' buffer, kept between steps

    def predict(
        self, prob: NDArray[np.float64], knowledge: Knowledge, tracks: Tracks
    ) -> NDArray[np.float64]:
        chi = self.chi.update(knowledge)
        rows = np.flatnonzero(knowledge.active)
        shape = self.grid.shape

        def fn(p: NDArray[np.float64]) -> NDArray[np.float64]:
            n = p.shape[0]
            c = chi if n == chi.shape[0] else chi[rows]
            if self._x is None or self._x.shape != (*p.shape, N_FEATURES):
                self._x = np.empty((*p.shape, N_FEATURES))
            x = node_features(p, c, self.geo, self._x).reshape(n, *shape, N_FEATURES)
            return forward(self.weights, x, p.reshape(n, *shape)).reshape(p.shape)

        return map_active_rows(prob, knowledge.active, fn)


__all__ = [
    "ARITHMETIC",
    "N_FEATURES",
    "OFFSETS",
    "TILE",
    "WEIGHTS_VERSION",
    "ChiTracker",
    "LearnedPredictor",
    "LearnedWeights",
    "forward",
    "geometry_features",
    "node_features",
]
