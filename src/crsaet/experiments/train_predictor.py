"""Training of the learned predictor (``prediction.kind = "learned"``), with PyTorch Geometric.

Training data (docs/prediction.md, "The learned predictor"): chases of the prediction study,
kept apart from its evaluation chases:

* simulated evasive targets, chase seeds 1000 and up (the study evaluates seeds 0-29);
* replayed SDD tracks, segments 50 and up of the study's shuffle (it evaluates 0-49), so no
  track of the evaluation is trained on.

In each chase the UAVs run the mission's loop with DG-Prediction (directional, the default),
and every UAV's posterior at every scored step becomes one sample: a window of
``WINDOW x WINDOW`` cells around the target with the node features of
:mod:`crsaet.prediction.learned`, the target's position then and one step later. The loss is
the squared distance [cells] between the target's next position and the centroid of the
predicted prior's excess over the gate R_gate around its position (the 1-step error of
Table 10). Adam, full determinism (seeds, ``torch.use_deterministic_algorithms``, one thread),
so ``crsaet train-predictor`` reproduces the shipped weights and their data hash.

torch and torch-geometric come with the extra ``[learn]``; nothing else in crs-aet imports
them.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.errors import CrsAetError

WINDOW = 21
"""Side [cells] of a training window (the gate, 4 cells, plus the receptive field, 3 hops)."""


@dataclass(frozen=True)
class TrainConfig:
    """What a training run uses; stored with the weights and hashed with the data."""

    sim_chases: int = 24
    sdd_chases: int = 24
    sim_first_seed: int = 1000
    sdd_first_segment: int = 50
    epochs: int = 12
    batch: int = 64
    lr: float = 0.01
    hidden: int = 16
    seed: int = 0
    max_samples_per_chase: int = 60


@dataclass
class TrainingData:
    """Windows ``features (N, W, W, 4)``, ``prob (N, W, W)``, gate masks, truth [cells]."""

    features: NDArray[np.float64]
    prob: NDArray[np.float64]
    gate: NDArray[np.bool_]
    here: NDArray[np.float64]
    target: NDArray[np.float64]
    sources: dict[str, int]

    def digest(self) -> str:
        h = hashlib.sha256()
        for a in (self.features, self.prob, self.gate, self.here, self.target):
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()


def _windows_of_chase(chase: Any, settings: Any, cap: int, rng: np.random.Generator) -> list[Any]:
    from crsaet.belief.knowledge import Knowledge
    from crsaet.belief.maps import BeliefMaps
    from crsaet.belief.reports import apply_reports, report_bump
    from crsaet.config import PredictionConfig
    from crsaet.prediction import Tracker, make_predictor
    from crsaet.prediction.learned import ChiTracker, geometry_features, node_features

    sc = chase.scenario
    grid = sc.grid
    fleet = sc.uav
    cfg = PredictionConfig()
    n, k_steps = chase.uavs.shape[1], chase.uavs.shape[0] - 1
    tracker = Tracker(grid, cfg, sc)
    tracker.start(chase.report)
    pred = make_predictor(cfg, sc)
    chi = ChiTracker(grid, n, fleet.sensor_radius, fleet.uncertainty_decay)
    geo = geometry_features(sc)
    maps = BeliefMaps.uniform(n, grid.n_cells, sc.prior.background)
    apply_reports(maps.prob, [report_bump(chase.report, grid, sc.prior.spread, sc.prior.amplitude)])
    active = np.ones(n, dtype=bool)
    radius = float(sc.targets[0].speed * sc.step_seconds * cfg.gate_steps + 2 * grid.dx)
    ny, nx = grid.shape
    out = []
    for k in range(1, k_steps + 1):
        know = Knowledge(
            k,
            chase.uavs[k - 1],
            active,
            chase.neighbours[k - 1],
            (chase.report,),
            np.zeros(1, bool),
        )
        c = chi.update(know)
        p = maps.prob
        tracks = tracker.update(p, know)
        if settings.burn_in <= k:
            here = chase.target[k - 1]
            col, row = int(here[0] // grid.dx), int(here[1] // grid.dy)
            r0 = min(max(row - WINDOW // 2, 0), ny - WINDOW)
            c0 = min(max(col - WINDOW // 2, 0), nx - WINDOW)
            feats = node_features(p, c, geo).reshape(n, ny, nx, -1)
            rr, cc = np.meshgrid(
                np.arange(r0, r0 + WINDOW), np.arange(c0, c0 + WINDOW), indexing="ij"
            )
            centres = np.stack([(cc + 0.5) * grid.dx, (rr + 0.5) * grid.dy], -1)
            gate = np.hypot(*(centres - here).transpose(2, 0, 1)) <= radius
            origin = np.array([c0 * grid.dx, r0 * grid.dy])
            for i in range(n):
                out.append(
                    (
                        feats[i, r0 : r0 + WINDOW, c0 : c0 + WINDOW],
                        p[i].reshape(ny, nx)[r0 : r0 + WINDOW, c0 : c0 + WINDOW],
                        gate,
                        (here - origin) / grid.dx,
                        (chase.target[k] - origin) / grid.dx,
                    )
                )
        prior = pred.predict(p, know, tracks)
        maps.prob = prior
        maps.fuse(
            chase.received[k],
            active,
            fleet.detection_prob,
            fleet.false_alarm_prob,
            fleet.uncertainty_decay,
        )
    if len(out) > cap:
        keep = np.sort(rng.choice(len(out), cap, replace=False))
        out = [out[int(j)] for j in keep]
    return out


def training_data(
    config: TrainConfig, sdd_source: str | None, on_chase: Callable[[str], None] | None = None
) -> TrainingData:
    """Simulate the training chases and cut their windows (module doc)."""
    from crsaet.config import ReplayConfig
    from crsaet.experiments.prediction_chase import (
        StudySettings,
        chase_scenario,
        sdd_settings,
        simulate_chase,
    )
    from crsaet.world.recorded import load_tracks
    from crsaet.world.replay import MIN_SEGMENT_STEPS

    rng = np.random.default_rng(config.seed)
    jobs: list[tuple[str, Any, int]] = []
    sim = StudySettings()
    jobs += [("sim", sim, config.sim_first_seed + s) for s in range(config.sim_chases)]
    if config.sdd_chases:
        if sdd_source is None:
            raise CrsAetError(
                "training uses SDD tracks: give --sdd-root DIR or set CRSAET_SDD_ROOT "
                "(or --sdd-chases 0)"
            )
        sdd = sdd_settings(sdd_source)
        rp: ReplayConfig = sdd.replay  # type: ignore[assignment]
        dt = rp.time_scale * chase_scenario(0, sdd).step_seconds
        tracks = load_tracks(rp.source, rp.format, rp.pixel_scale)
        need = min(sdd.steps, MIN_SEGMENT_STEPS)
        eligible = sum(
            1 for t in tracks if t.duration / dt + 1e-9 >= need and t.mean_speed >= rp.min_speed
        )
        last = config.sdd_first_segment + config.sdd_chases
        if last > eligible:
            raise CrsAetError(
                f"the SDD source has {eligible} usable tracks; training on segments "
                f"{config.sdd_first_segment}-{last - 1} would reuse evaluation tracks; "
                "lower --sdd-chases"
            )
        jobs += [("sdd", sdd, config.sdd_first_segment + s) for s in range(config.sdd_chases)]
    rows: list[Any] = []
    for kind, st, seed in jobs:
        chase = simulate_chase(seed, st)
        rows += _windows_of_chase(chase, st, config.max_samples_per_chase, rng)
        if on_chase is not None:
            on_chase(f"{kind} {seed}")
    return TrainingData(
        np.stack([r[0] for r in rows]),
        np.stack([r[1] for r in rows]),
        np.stack([r[2] for r in rows]),
        np.stack([r[3] for r in rows]),
        np.stack([r[4] for r in rows]),
        {"sim": config.sim_chases, "sdd": config.sdd_chases},
    )


# --------------------------------------------------------------------------- torch
def _torch() -> Any:
    try:
        import torch
        import torch_geometric  # noqa: F401
    except ImportError:
        raise CrsAetError(
            "training the learned predictor needs torch and torch-geometric: "
            "pip install 'crs-aet[learn]'"
        ) from None
    return torch


def grid_edges(ny: int, nx: int) -> tuple[Any, Any]:
    """Edges (source n -> target m) of the 8-connected grid with self loops, and their
    offset index into :data:`~crsaet.prediction.learned.OFFSETS`."""
    torch = _torch()
    from crsaet.prediction.learned import OFFSETS

    src, dst, oid = [], [], []
    for r in range(ny):
        for c in range(nx):
            for o, (dr, dc) in enumerate(OFFSETS):
                rr, cc = r + dr, c + dc
                if 0 <= rr < ny and 0 <= cc < nx:
                    src.append(rr * nx + cc)
                    dst.append(r * nx + c)
                    oid.append(o)
    return torch.tensor([src, dst], dtype=torch.long), torch.tensor(oid, dtype=torch.long)


def build_model(hidden: int, n_features: int = 4) -> Any:
    """The network of :mod:`crsaet.prediction.learned` as a torch module."""
    torch = _torch()
    from torch_geometric.nn import MessagePassing
    from torch_geometric.utils import softmax

    passing: Any = MessagePassing
    module: Any = torch.nn.Module

    class Layer(passing):
        def __init__(self, fin: int, fout: int) -> None:
            super().__init__(aggr="mean")
            self.ws = torch.nn.Linear(fin, fout)
            self.wm = torch.nn.Linear(2 * fin, fout, bias=False)

        def forward(self, x: Any, edge_index: Any) -> Any:
            return torch.relu(self.ws(x) + self.propagate(edge_index, x=x))

        def message(self, x_i: Any, x_j: Any) -> Any:
            return self.wm(torch.cat([x_j, x_j - x_i], dim=-1))

    class Net(module):
        def __init__(self) -> None:
            super().__init__()
            self.layers = torch.nn.ModuleList([Layer(n_features, hidden), Layer(hidden, hidden)])
            self.head = torch.nn.Linear(hidden, 9)

        def forward(self, x: Any, p: Any, edge_index: Any, oid: Any) -> Any:
            nbr = edge_index[:, oid != 0]
            h = x
            for layer in self.layers:
                h = layer(h, nbr)
            logits = self.head(h)[edge_index[1], oid]
            a = softmax(logits, edge_index[1], num_nodes=x.shape[0])
            out = torch.zeros_like(p)
            return out.index_add(0, edge_index[1], a * p[edge_index[0]])

    return Net()


def to_weights(model: Any, meta: dict[str, Any]) -> Any:
    """The torch module's parameters as :class:`~crsaet.prediction.learned.LearnedWeights`."""
    from crsaet.prediction.learned import LearnedWeights

    def np_(t: Any) -> NDArray[np.float64]:
        return np.asarray(t.detach().cpu().numpy(), dtype=np.float64)

    return LearnedWeights(
        tuple(np_(layer.ws.weight.T) for layer in model.layers),
        tuple(np_(layer.wm.weight.T) for layer in model.layers),
        tuple(np_(layer.ws.bias) for layer in model.layers),
        np_(model.head.weight.T),
        np_(model.head.bias),
        meta,
    )


def _batched_edges(edges: Any, oid: Any, batch: int, n_nodes: int) -> tuple[Any, Any]:
    torch = _torch()
    shift = torch.arange(batch, dtype=torch.long).repeat_interleave(edges.shape[1]) * n_nodes
    return edges.repeat(1, batch) + shift, oid.repeat(batch)


def train(
    data: TrainingData, config: TrainConfig, log: Callable[[str], None] | None = None
) -> tuple[Any, list[float]]:
    """Fit the network on ``data`` (deterministic); returns the module and per-epoch loss."""
    torch = _torch()
    torch.manual_seed(config.seed)
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(1)
    model = build_model(config.hidden).double()
    opt = torch.optim.Adam(model.parameters(), lr=config.lr)
    w = WINDOW
    edges, oid = grid_edges(w, w)
    rr, cc = np.meshgrid(np.arange(w), np.arange(w), indexing="ij")
    centres = torch.tensor(np.stack([cc + 0.5, rr + 0.5], -1).reshape(-1, 2))
    feats = torch.tensor(data.features.reshape(len(data.prob), w * w, -1))
    prob = torch.tensor(data.prob.reshape(len(data.prob), w * w))
    gate = torch.tensor(data.gate.reshape(len(data.prob), w * w))
    here = torch.tensor(data.here)
    target = torch.tensor(data.target)
    gen = torch.Generator().manual_seed(config.seed)
    losses = []
    for epoch in range(config.epochs):
        order = torch.randperm(len(prob), generator=gen)
        total = 0.0
        for s in range(0, len(order), config.batch):
            idx = order[s : s + config.batch]
            b = len(idx)
            e, o = _batched_edges(edges, oid, b, w * w)
            out = model(feats[idx].reshape(b * w * w, -1), prob[idx].reshape(-1), e, o)
            loss = centroid_loss(out.reshape(b, w * w), gate[idx], centres, here[idx], target[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * b
        losses.append(total / len(prob))
        if log is not None:
            log(f"epoch {epoch + 1}/{config.epochs}: loss {losses[-1]:.4f} cells^2")
    return model, losses


def centroid_loss(out: Any, gate: Any, centres: Any, here: Any, target: Any) -> Any:
    """Mean squared distance [cells^2] from the gate centroid of ``out`` to ``target``."""
    torch = _torch()
    big = torch.where(gate, out, torch.full_like(out, 2.0))
    low = big.min(dim=1, keepdim=True).values
    wgt = torch.where(gate, out - low, torch.zeros_like(out))
    tot = wgt.sum(dim=1, keepdim=True)
    cen = (wgt[..., None] * centres[None]).sum(dim=1) / tot.clamp_min(1e-12)
    cen = torch.where(tot > 1e-12, cen, here)
    return ((cen - target) ** 2).sum(dim=1).mean()


def run_training(
    config: TrainConfig,
    out: Path,
    sdd_source: str | None,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Simulate the data, train, write ``out`` (.npz + .json); returns the metadata."""
    torch = _torch()
    import torch_geometric

    t0 = time.perf_counter()
    data = training_data(config, sdd_source)
    if log is not None:
        log(f"{len(data.prob)} training windows in {time.perf_counter() - t0:.0f} s")
    model, losses = train(data, config, log)
    cfg = asdict(config)
    digest = hashlib.sha256((data.digest() + json.dumps(cfg, sort_keys=True)).encode()).hexdigest()
    meta = {
        "version": out.stem,
        "training_hash": digest,
        "data_sha256": data.digest(),
        "samples": len(data.prob),
        "chases": data.sources,
        "config": cfg,
        "loss_per_epoch": [round(x, 6) for x in losses],
        "torch": torch.__version__,
        "torch_geometric": torch_geometric.__version__,
        "seconds": round(time.perf_counter() - t0, 1),
        "evaluation_kept_apart": "simulated chase seeds < 1000 and SDD segments < 50 are not used",
    }
    to_weights(model, meta).save(out)
    return meta


__all__ = [
    "WINDOW",
    "TrainConfig",
    "TrainingData",
    "build_model",
    "centroid_loss",
    "grid_edges",
    "run_training",
    "to_weights",
    "train",
    "training_data",
]
