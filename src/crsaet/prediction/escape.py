"""Escape-field advection: evidence carried the way a fleeing target goes (beyond the paper).

SPEC §4 asks the prediction to carry probability along with the targets' motion. Near the
UAVs a target does not drift: it flees them along Eq. 6's escape direction, at up to its
speed. DG-Prediction's diffusion spreads a fleeing target's evidence over many cells at one
cell a step, so the cell the target reaches holds only part of it (docs/prediction.md).

:class:`EscapeAdvection` wraps any predictor. Each cell within R_t of a UAV the map's owner
knows (itself and the UAVs it hears) takes, if larger than its prediction, the largest
posterior found upstream of it along the escape field at that cell (Eq. 4-6 from those
UAVs), up to ``v T_s`` back and nearer than the cell's nearest UAV (a target fleeing a UAV
did not come from its far side): the probability that a target fleeing them arrives there. Every
value it writes is a posterior the map already holds, so no evidence is created; cells
beyond R_t of every known UAV keep the inner predictor's value.

Example:
    A target's evidence 530 m east of the only UAV is carried one cell (60 m) further east,
    the way it flees (15 m/s for 5 s), and stays where it was:

    >>> import numpy as np
    >>> from crsaet.belief.knowledge import Knowledge
    >>> from crsaet.belief.tracks import Tracks
    >>> from crsaet.config import PredictionConfig, Scenario
    >>> from crsaet.prediction import make_predictor
    >>> s = Scenario.model_validate({"uavs": [{"position": [1000, 1000]}],
    ...                              "targets": [{"position": [3000, 1500]}]})
    >>> p = make_predictor(PredictionConfig(kind="none", flee_speed=15.0), s.redacted())
    >>> p.name
    'none+escape'
    >>> prob = np.full((1, s.grid.n_cells), 0.1)
    >>> prob[0, s.grid.cell_at([1550.0, 1050.0])] = 0.9
    >>> k = Knowledge(0, np.array([[1000.0, 1000.0, 0.0]]), np.array([True]),
    ...               np.zeros((1, 1), dtype=bool))
    >>> out = p.predict(prob, k, Tracks.empty(1, 1))
    >>> [s.grid.centers[c].tolist() for c in np.flatnonzero(out[0] > 0.5)]
    [[1530.0, 1050.0], [1590.0, 1050.0]]
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.tracks import Tracks
from crsaet.config import Scenario
from crsaet.prediction.base import Predictor

F64 = NDArray[np.float64]


class EscapeAdvection:
    """Wraps a predictor: near the known UAVs, a cell also takes the largest posterior up to
    ``speed * T_s`` upstream along the escape field, short of its nearest UAV (``max`` with
    the inner prediction).

    Args:
        inner: the predictor whose output is raised.
        scenario: the (redacted) scenario: its grid, step and the targets' R_t (the largest
            is used: any target may be the one in a cell).
        speed: [m/s] the fastest a target is assumed to flee.
    """

    def __init__(self, inner: Predictor, scenario: Scenario, speed: float) -> None:
        self.inner = inner
        self.name = f"{inner.name}+escape"
        self.grid = scenario.grid
        self.sense_radius = max((t.sense_radius for t in scenario.targets), default=0.0)
        reach = speed * float(scenario.step_seconds)
        # sample the upstream segment at half a cell, so no cell along it is skipped
        n = max(1, int(np.ceil(reach / (0.5 * min(self.grid.dx, self.grid.dy)))))
        self.offsets = np.linspace(reach / n, reach, n)

    def field(self, uav_xy: F64) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
        """The cells within R_t of ``uav_xy`` ``(K, 2)`` where the escape field is defined,
        for each the cells upstream of it ``(cells, n_offsets)``, and which of those samples
        count: only those nearer to the cell than its nearest UAV (a target fleeing a UAV
        did not come from the UAV's far side).

        The field at a cell centre c is Eq. 6: ``normalise(sum r / |r|^2)``, ``r = c - p_u``
        over the UAVs u with ``0 < |r| <= R_t``, summed in the order of ``uav_xy``.
        """
        g = self.grid
        cells, counts = g.footprint_cells(uav_xy, self.sense_radius)
        if not cells.size:
            none = np.empty((0, self.offsets.size))
            return cells, none.astype(np.int64), none.astype(bool)
        owner = np.repeat(np.arange(uav_xy.shape[0]), counts)
        r = g.centers[cells] - uav_xy[owner]
        d2 = np.sum(r * r, axis=-1)
        far = d2 > 0.0
        cells, r, d2 = cells[far], r[far], d2[far]
        u, inverse = np.unique(cells, return_inverse=True)
        vx = np.bincount(inverse, weights=r[:, 0] / d2, minlength=u.size)
        vy = np.bincount(inverse, weights=r[:, 1] / d2, minlength=u.size)
        nearest = np.full(u.size, np.inf)
        np.minimum.at(nearest, inverse, d2)
        norm = np.hypot(vx, vy)
        ok = norm > 0.0
        u, vx, vy, norm, nearest = u[ok], vx[ok], vy[ok], norm[ok], nearest[ok]
        d = np.stack([vx / norm, vy / norm], axis=-1)
        src = g.centers[u][:, None, :] - self.offsets[None, :, None] * d[:, None, :]
        valid = self.offsets[None, :] ** 2 < nearest[:, None]
        return u, g.cell_at(src), valid

    def predict(self, prob: F64, knowledge: Knowledge, tracks: Tracks) -> F64:
        out = self.inner.predict(prob, knowledge, tracks)
        if not out.flags.writeable or np.shares_memory(out, prob):
            out = out.copy()
        groups: dict[bytes, list[int]] = {}
        for row in np.flatnonzero(knowledge.active).tolist():
            known = np.sort(knowledge.known_uavs(row))
            known = known[knowledge.active[known]]  # a failed UAV is nobody's neighbour
            groups.setdefault(known.tobytes(), []).append(row)
        for key, rows in groups.items():
            known = np.frombuffer(key, dtype=np.int64)
            cells, upstream, valid = self.field(knowledge.poses[known, :2])
            if not cells.size:
                continue
            for row in rows:
                up = np.where(valid, prob[row][upstream], -np.inf).max(axis=1)
                out[row, cells] = np.maximum(out[row, cells], up)
        return out
