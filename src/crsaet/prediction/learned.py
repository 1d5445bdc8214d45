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

Inference is numpy (matrix products, ``exp``) and numba (the neighbour sums, the softmax's
masking and the 9-term prior, in the operation order of the plain numpy form, so the floats
are the same), from the stored weights (``prediction/weights/learned-v1.npz``); torch is
needed only to train them (``crsaet train-predictor``, extra ``[learn]``).
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from types import SimpleNamespace
from typing import Any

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

    @functools.cached_property
    def layer_matrices(
        self,
    ) -> tuple[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]], ...]:
        """Per layer ``(W_s, A + B, B)`` with ``W_m = [A; B]``: what :func:`forward` multiplies
        by, built once per weights."""
        out = []
        for ws, wm in zip(self.w_self, self.w_msg, strict=True):
            f = ws.shape[0]
            out.append((ws, wm[:f] + wm[f:], wm[f:]))
        return tuple(out)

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


@dataclass(frozen=True)
class _GridPlan:
    """What :func:`forward` needs of an ``(ny, nx)`` grid, built once per grid size."""

    dr: NDArray[np.int64]
    """``(9,)`` row offsets of :data:`OFFSETS`."""
    dc: NDArray[np.int64]
    """``(9,)`` column offsets of :data:`OFFSETS`."""
    deg: NDArray[np.float64]
    """``(ny, nx)``: the number of neighbours inside the grid (read-only)."""


@functools.lru_cache(maxsize=16)
def _grid_plan(ny: int, nx: int) -> _GridPlan:
    dr = np.array([o[0] for o in OFFSETS], dtype=np.int64)
    dc = np.array([o[1] for o in OFFSETS], dtype=np.int64)
    deg = np.zeros((ny, nx))
    for r, c in OFFSETS[1:]:
        deg[max(0, -r) : ny - max(0, r), max(0, -c) : nx - max(0, c)] += 1.0
    for a in (dr, dc, deg):
        a.setflags(write=False)
    return _GridPlan(dr, dc, deg)


class Workspace:
    """Reusable buffers of :func:`forward` (and the predictor's features), by name and shape.

    A mission calls the network on maps of one shape every step; writing the intermediate
    arrays into the same buffers saves allocating and first touching them on every call.
    """

    def __init__(self) -> None:
        self._arrays: dict[str, NDArray[np.float64]] = {}

    def get(self, name: str, shape: tuple[int, ...]) -> NDArray[np.float64]:
        """An uninitialised float64 buffer ``name`` of ``shape`` (kept while the shape is)."""
        a = self._arrays.get(name)
        if a is None or a.shape != shape:
            a = np.empty(shape)
            self._arrays[name] = a
        return a


def forward(
    weights: LearnedWeights,
    features: NDArray[np.float64],
    prob: NDArray[np.float64],
    work: Workspace | None = None,
) -> NDArray[np.float64]:
    """The network on maps: ``features (B, ny, nx, 4)``, ``prob (B, ny, nx)`` -> prior.

    Matrix products and ``exp`` are numpy's; the neighbour means, the softmax's masking and
    shift and the 9-term prior are numba kernels (:func:`_kernels`) that do the operations
    of the plain numpy form in the same order, so the result is the same bit for bit
    (``tests/prediction/test_pred_learned.py`` keeps that form as the reference). The maps
    go through one at a time (the products are the same numpy calls on each map's rows), so
    the buffers, held by ``work`` between calls (a fresh one if None), are those of one map.
    The prior returned is a new array.
    """
    k = _kernels()
    n, ny, nx = prob.shape
    plan = _grid_plan(ny, nx)
    w = work if work is not None else Workspace()
    cells = (1, ny, nx)
    x = np.ascontiguousarray(features, dtype=np.float64)
    p = np.ascontiguousarray(prob, dtype=np.float64)
    out = np.empty(prob.shape)
    for m in range(n):
        h = x[m : m + 1]
        for i, ((ws, wc, wb), bias) in enumerate(
            zip(weights.layer_matrices, weights.bias, strict=True)
        ):
            # mean_n W_m [h_n, h_n - h_m] = (mean_n h_n) (A + B) - h_m B, with W_m = [A; B]
            f = h.shape[-1]
            mean = w.get(f"mean{i}", h.shape)
            rows = (1, ny, nx * f)
            k.neighbour_mean(h.reshape(rows), f, plan.dr, plan.dc, plan.deg, mean.reshape(rows))
            z = w.get(f"h{i % 2}", (*cells, ws.shape[1]))
            t = w.get("t", z.shape)
            np.matmul(h, ws, out=z)
            z += np.matmul(mean, wc, out=t)
            z -= np.matmul(h, wb, out=t)
            z += bias
            h = np.maximum(z, 0.0, out=z)
        logits = w.get("logits", (*cells, len(OFFSETS)))
        np.matmul(h, weights.head_w, out=logits)
        logits += weights.head_b
        k.mask_and_shift(logits, plan.dr, plan.dc)  # -inf outside the grid, minus the row max
        e = np.exp(logits, out=logits)
        total = np.sum(e, axis=-1, out=w.get("total", cells))
        k.combine(e, total, p[m : m + 1], plan.dr, plan.dc, out[m : m + 1])
    return out


@functools.cache
def _kernels() -> Any:
    """The compiled kernels (numba is imported, and the kernels loaded or compiled, on first
    use; ``cache=True`` keeps them on disk). No ``fastmath``: no reassociation, no fused
    multiply-add.

    * Each sum starts from +0.0 and adds the in-grid terms in the order of :data:`OFFSETS`;
      the numpy form adds a zero for a neighbour outside instead, which changes nothing, as
      ``x + 0.0 == x`` for every x except -0.0 and a sum started from +0.0 is never -0.0.
    * The prior's terms are ``(e_o / total) p``: the numpy form's ``a = e / total`` then
      ``a * p``; an outside term there is ``0 * 0``.
    * A maximum is exact whatever the order; a row maximum that differs only in the sign of
      a zero leaves every ``exp(l - max)`` as it is.
    """
    import numba

    jit = numba.njit(cache=True, nogil=True, error_model="numpy")

    @jit
    def neighbour_mean(h, f, dr, dc, deg, out):  # pragma: no cover
        # h, out: (B, ny, nx * f); out = (sum of the in-grid neighbours of offsets 1..8) / deg
        n, ny, w = h.shape
        nx = w // f
        for b in range(n):
            for y in range(ny):
                acc = out[b, y]
                for j in range(w):
                    acc[j] = 0.0
                for t in range(1, dr.shape[0]):
                    yy = y + dr[t]
                    if yy < 0 or yy >= ny:
                        continue
                    x0 = max(0, -dc[t]) * f
                    x1 = min(nx, nx - dc[t]) * f
                    sh = dc[t] * f
                    src = h[b, yy, x0 + sh : x1 + sh]
                    dst = acc[x0:x1]
                    for j in range(x1 - x0):  # slices, so the loop vectorises across cells
                        dst[j] += src[j]
                d = deg[y]
                for x in range(nx):
                    dv = d[x]
                    for j in range(x * f, (x + 1) * f):
                        acc[j] /= dv

    @jit
    def mask_and_shift(logits, dr, dc):  # pragma: no cover
        # logits (B, ny, nx, 9): -inf where the neighbour is outside, then minus the row max
        n, ny, nx, k = logits.shape
        for b in range(n):
            for y in range(ny):
                for x in range(nx):
                    row = logits[b, y, x]
                    for t in range(1, k):
                        yy = y + dr[t]
                        xx = x + dc[t]
                        if yy < 0 or yy >= ny or xx < 0 or xx >= nx:
                            row[t] = -np.inf
                    m = row[0]
                    for t in range(1, k):
                        v = row[t]
                        if v > m or v != v:  # numpy's max: NaN wins
                            m = v
                        if m != m:
                            break
                    for t in range(k):
                        row[t] -= m

    @jit
    def combine(e, total, p, dr, dc, out):  # pragma: no cover
        # out = sum over in-grid offsets of (e_o / total) p(m + o), in the order of OFFSETS
        n, ny, nx = p.shape
        for b in range(n):
            for y in range(ny):
                acc = out[b, y]
                acc[:] = 0.0
                for t in range(dr.shape[0]):
                    yy = y + dr[t]
                    if yy < 0 or yy >= ny:
                        continue
                    x0 = max(0, -dc[t])
                    x1 = min(nx, nx - dc[t])
                    src = p[b, yy]
                    et = e[b, y]
                    s = total[b, y]
                    for x in range(x0, x1):
                        acc[x] += (et[x, t] / s[x]) * src[x + dc[t]]

    return SimpleNamespace(
        neighbour_mean=neighbour_mean,
        mask_and_shift=mask_and_shift,
        combine=combine,
    )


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
    """``learned``: the message-passing predictor, inference in numpy and numba (module doc)."""

    name = "learned"

    def __init__(self, config: PredictionConfig, scenario: Scenario) -> None:
        self.weights = LearnedWeights.load(config.learned_weights)
        self.grid = scenario.grid
        self.geo = geometry_features(scenario)
        self.chi = ChiTracker(
            self.grid, scenario.n_uavs, scenario.uav.sensor_radius, scenario.uav.uncertainty_decay
        )
        self.work = Workspace()

    def predict(
        self, prob: NDArray[np.float64], knowledge: Knowledge, tracks: Tracks
    ) -> NDArray[np.float64]:
        chi = self.chi.update(knowledge)
        rows = np.flatnonzero(knowledge.active)
        shape = self.grid.shape

        def fn(p: NDArray[np.float64]) -> NDArray[np.float64]:
            n = p.shape[0]
            c = chi if n == chi.shape[0] else chi[rows]
            x = node_features(p, c, self.geo, self.work.get("x", (*p.shape, N_FEATURES)))
            x = x.reshape(n, *shape, N_FEATURES)
            return forward(self.weights, x, p.reshape(n, *shape), self.work).reshape(p.shape)

        return map_active_rows(prob, knowledge.active, fn)


__all__ = [
    "N_FEATURES",
    "OFFSETS",
    "WEIGHTS_VERSION",
    "ChiTracker",
    "LearnedPredictor",
    "LearnedWeights",
    "Workspace",
    "forward",
    "geometry_features",
    "node_features",
]
