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

Inference is numpy only, from the stored weights (``prediction/weights/learned-v1.npz``); torch
is needed only to train them (``crsaet train-predictor``, extra ``[learn]``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.config import PredictionConfig, Scenario
from crsaet.errors import MethodError
from crsaet.geometry.grid import Grid
from crsaet.prediction.base import map_active_rows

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
N_FEATURES = 4
"""p, chi, border distance, zone nearness."""


@dataclass(frozen=True)
class LearnedWeights:
    """The network's parameters (numpy) and the metadata they were stored with."""

    w_self: tuple[NDArray[np.float64], ...]
    w_msg: tuple[NDArray[np.float64], ...]
    bias: tuple[NDArray[np.float64], ...]
    head_w: NDArray[np.float64]
    head_b: NDArray[np.float64]
    meta: dict[str, object]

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
        except (KeyError, ValueError, OSError) as exc:
            raise MethodError(
                f"prediction.learned_weights {npz}: not a weights file ({exc})"
            ) from None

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
        np.savez(path, **arrays)  # type: ignore[arg-type]
        path.with_suffix(".json").write_text(
            json.dumps(self.meta, indent=2, sort_keys=True) + "\n", encoding="utf-8"
        )


def _shift(a: NDArray[np.float64], dr: int, dc: int) -> NDArray[np.float64]:
    """``out[..., r, c, :] = a[..., r + dr, c + dc, :]`` (zero outside)."""
    out = np.zeros_like(a)
    ny, nx = a.shape[-3], a.shape[-2]
    rs = slice(max(0, -dr), ny - max(0, dr))
    cs = slice(max(0, -dc), nx - max(0, dc))
    rd = slice(max(0, dr), ny - max(0, -dr) if dr < 0 else ny)
    cd = slice(max(0, dc), nx - max(0, -dc) if dc < 0 else nx)
    out[..., rs, cs, :] = a[..., rd, cd, :]
    return out


def valid_offsets(ny: int, nx: int) -> NDArray[np.bool_]:
    """``(ny, nx, 9)``: offset o of cell (r, c) lies inside the grid."""
    ones = np.ones((ny, nx, 1))
    return np.concatenate([_shift(ones, dr, dc) for dr, dc in OFFSETS], axis=-1) > 0.5


def forward(
    weights: LearnedWeights, features: NDArray[np.float64], prob: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The network on maps: ``features (B, ny, nx, 4)``, ``prob (B, ny, nx)`` -> prior."""
    ny, nx = prob.shape[-2], prob.shape[-1]
    valid = valid_offsets(ny, nx)
    deg = valid[..., 1:].sum(axis=-1, keepdims=True).astype(np.float64)
    h = features
    for ws, wm, b in zip(weights.w_self, weights.w_msg, weights.bias, strict=True):
        f = h.shape[-1]
        # mean_n W_m [h_n, h_n - h_m] = (mean_n h_n) (A + B) - h_m B, with W_m = [A; B]
        total = np.zeros_like(h)
        for dr, dc in OFFSETS[1:]:
            total += _shift(h, dr, dc)  # zero where the neighbour is outside the grid
        mean = total / deg
        h = np.maximum(h @ ws + mean @ (wm[:f] + wm[f:]) - h @ wm[f:] + b, 0.0)
    logits = h @ weights.head_w + weights.head_b
    logits = np.where(valid, logits, -np.inf)
    logits -= logits.max(axis=-1, keepdims=True)
    a = np.exp(logits)
    a /= a.sum(axis=-1, keepdims=True)
    p = prob[..., None]
    out = np.zeros(prob.shape)
    for o, (dr, dc) in enumerate(OFFSETS):
        out += a[..., o] * _shift(p, dr, dc)[..., 0]
    return out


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
            seen = np.zeros(self.grid.n_cells, dtype=bool)
            for j in [i, *np.flatnonzero(knowledge.neighbours[i]).tolist()]:
                seen[cells[j]] = True
            self.chi[i] *= np.where(seen, self.eta, 1.0 - self.eta)
        return self.chi


def node_features(
    prob: NDArray[np.float64], chi: NDArray[np.float64], geo: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``(B, M, 4)`` features h_m = [p, chi, border, zone] of ``(B, M)`` maps."""
    b = prob.shape[0]
    return np.concatenate(
        [prob[..., None], chi[..., None], np.broadcast_to(geo, (b, *geo.shape))], axis=-1
    )


class LearnedPredictor:
    """``learned``: the message-passing predictor with numpy inference (module doc)."""

    name = "learned"

    def __init__(self, config: PredictionConfig, scenario: Scenario) -> None:
        self.weights = LearnedWeights.load(config.learned_weights)
        self.grid = scenario.grid
        self.geo = geometry_features(scenario)
        self.chi = ChiTracker(
            self.grid, scenario.n_uavs, scenario.uav.sensor_radius, scenario.uav.uncertainty_decay
        )

    def predict(
        self, prob: NDArray[np.float64], knowledge: Knowledge, tracks: Tracks
    ) -> NDArray[np.float64]:
        chi = self.chi.update(knowledge)
        rows = np.flatnonzero(knowledge.active)
        shape = self.grid.shape

        def fn(p: NDArray[np.float64]) -> NDArray[np.float64]:
            c = chi if p.shape[0] == chi.shape[0] else chi[rows]
            x = node_features(p, c, self.geo).reshape(p.shape[0], *shape, N_FEATURES)
            return forward(self.weights, x, p.reshape(p.shape[0], *shape)).reshape(p.shape)

        return map_active_rows(prob, knowledge.active, fn)


__all__ = [
    "N_FEATURES",
    "OFFSETS",
    "WEIGHTS_VERSION",
    "ChiTracker",
    "LearnedPredictor",
    "LearnedWeights",
    "forward",
    "geometry_features",
    "node_features",
    "valid_offsets",
]
