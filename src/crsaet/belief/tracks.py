"""Track estimates of the targets, one set per UAV (SPEC §5.1).

A track is what UAV i believes of target j: a position estimate (the peak of its own map
near the last estimate), an escape heading and a speed. Tracks start from the intelligence
report and are the targets that allocation works on (SPEC §6): allocation never sees the
ground truth (the ``oracle`` reference allocates on a truth-fed tracker instead,
:mod:`crsaet.sim.truth`). :class:`Tracker` keeps them up to date.
"""

from __future__ import annotations

import copy
import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crsaet.belief.knowledge import Knowledge
from crsaet.belief.reports import Report
from crsaet.geometry.angles import wrap
from crsaet.geometry.grid import Grid

if TYPE_CHECKING:
    from crsaet.config import PredictionConfig, Scenario


@dataclass
class Tracks:
    """Per-UAV target estimates.

    Attributes:
        position: ``(n_uav, n_targets, 2)`` estimated positions [m].
        heading: ``(n_uav, n_targets)`` estimated headings [rad].
        speed: ``(n_uav, n_targets)`` estimated speeds [m/s].
        valid: ``(n_uav, n_targets)`` bool: a report exists and the target is not yet
            declared found. Invalid entries hold NaN positions and must be ignored.
    """

    position: NDArray[np.float64]
    heading: NDArray[np.float64]
    speed: NDArray[np.float64]
    valid: NDArray[np.bool_]

    @classmethod
    def empty(cls, n_uavs: int, n_targets: int) -> Tracks:
        return cls(
            position=np.full((n_uavs, n_targets, 2), np.nan),
            heading=np.zeros((n_uavs, n_targets)),
            speed=np.zeros((n_uavs, n_targets)),
            valid=np.zeros((n_uavs, n_targets), dtype=bool),
        )

    @property
    def n_targets(self) -> int:
        return int(self.valid.shape[1])

    def copy(self) -> Tracks:
        return Tracks(
            self.position.copy(), self.heading.copy(), self.speed.copy(), self.valid.copy()
        )


# --------------------------------------------------------------------------- functional core
def gate_radius(
    speed: ArrayLike, step_seconds: float, gate_steps: int, cell: float
) -> NDArray[np.float64]:
    """R_gate = v T_s P + 2 dx [m] (SPEC §5.1).

    Example:
        >>> float(gate_radius(8.0, 5.0, 3, 60.0))
        240.0
    """
    return np.asarray(speed, dtype=np.float64) * step_seconds * gate_steps + 2.0 * cell


def gate_peaks(
    prob: NDArray[np.float64],
    centres: NDArray[np.float64],
    radius: ArrayLike,
    grid: Grid,
    prefer: NDArray[np.float64] | None = None,
    rows: NDArray[np.int64] | None = None,
) -> NDArray[np.int64]:
    """Flat index of the most probable cell of each map inside a disc gate.

    Ties (a flat map) go to the cell nearest ``prefer`` (default: the gate's centre). A
    gate that contains no cell centre falls back to the cell containing its centre.

    Args:
        prob: ``(n, M)`` maps.
        centres: ``(n, 2)`` gate centres [m], one per map.
        radius: gate radius [m], scalar or ``(n,)``.
        grid: the grid.
        prefer: ``(n, 2)`` points [m] that break ties, or None.
        rows: if given, gate ``g`` reads map ``prob[rows[g]]`` (no copy of the maps) and
            ``n = len(rows)``.

    Returns:
        ``(n,)`` flat indices.

    The numba kernel (:mod:`crsaet.belief.kernels`) computes it; gates with a centre or
    preference that is not finite take :func:`gate_peaks_reference` (the same cells).
    """
    n = prob.shape[0] if rows is None else len(rows)
    centres = np.asarray(centres, dtype=np.float64)
    finite = np.isfinite(centres).all() and (prefer is None or np.isfinite(prefer).all())
    if n == 0 or not finite or prob.dtype != np.float64:
        return gate_peaks_reference(prob, centres, radius, grid, prefer, rows)
    rad, rx, ry, scale = _gate_extent(radius, n, grid)
    use = np.arange(n) if rows is None else np.asarray(rows, dtype=np.int64)
    out = np.empty(n, dtype=np.int64)
    pref = centres if prefer is None else np.ascontiguousarray(prefer, dtype=np.float64)
    _kernels().gate_peaks(
        prob, use, np.ascontiguousarray(centres), np.ascontiguousarray(rad * rad), pref,
        prefer is not None, grid.nx, grid.ny, float(grid.dx), float(grid.dy), rx, ry, scale, out,
    )  # fmt: skip
    return out


def gate_peaks_reference(
    prob: NDArray[np.float64],
    centres: NDArray[np.float64],
    radius: ArrayLike,
    grid: Grid,
    prefer: NDArray[np.float64] | None = None,
    rows: NDArray[np.int64] | None = None,
) -> NDArray[np.int64]:
    """:func:`gate_peaks` in numpy: the reference the kernel is held to."""
    n = prob.shape[0] if rows is None else len(rows)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    rad, rx, ry, scale = _gate_extent(radius, n, grid)
    mx, my = np.meshgrid(np.arange(-rx, rx + 1), np.arange(-ry, ry + 1))
    ox, oy = mx.ravel(), my.ravel()
    cx = np.clip(np.floor(centres[:, 0] / grid.dx).astype(np.int64), 0, grid.nx - 1)
    cy = np.clip(np.floor(centres[:, 1] / grid.dy).astype(np.int64), 0, grid.ny - 1)
    gx = cx[:, None] + ox[None, :]
    gy = cy[:, None] + oy[None, :]
    inside = (gx >= 0) & (gx < grid.nx) & (gy >= 0) & (gy < grid.ny)
    px = (gx + 0.5) * grid.dx
    py = (gy + 0.5) * grid.dy
    d2 = (px - centres[:, :1]) ** 2 + (py - centres[:, 1:]) ** 2
    ok = inside & (d2 <= (rad * rad)[:, None])
    # the cell containing the centre is always a candidate
    ok |= (ox[None, :] == 0) & (oy[None, :] == 0)
    if prefer is not None:
        d2 = (px - prefer[:, :1]) ** 2 + (py - prefer[:, 1:]) ** 2
    idx = np.clip(gy, 0, grid.ny - 1) * grid.nx + np.clip(gx, 0, grid.nx - 1)
    if rows is None:
        vals = np.take_along_axis(prob, idx, axis=1)
    else:
        vals = prob[np.asarray(rows)[:, None], idx]
    score = np.where(ok, vals - 1e-9 * d2 / scale, -np.inf)
    best = np.argmax(score, axis=1)
    return idx[np.arange(n), best]


def _gate_extent(
    radius: ArrayLike, n: int, grid: Grid
) -> tuple[NDArray[np.float64], int, int, float]:
    """Per-gate radii ``(n,)``, the half-widths in cells of the offsets searched (from the
    largest radius) and the tie-break scale (the squared map diagonal)."""
    rad = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n,))
    rmax = float(rad.max())
    rx = min(int(np.ceil(rmax / grid.dx)) + 1, grid.nx)
    ry = min(int(np.ceil(rmax / grid.dy)) + 1, grid.ny)
    scale = max(float(grid.size[0]) ** 2 + float(grid.size[1]) ** 2, 1e-12)
    return rad, rx, ry, scale


@functools.cache
def _kernels() -> Any:
    """:mod:`crsaet.belief.kernels` (numba is imported, and the kernel loaded, on first use)."""
    from crsaet.belief import kernels

    return kernels


def escape_direction(
    peaks: NDArray[np.float64],
    uav_xy: NDArray[np.float64],
    sense_radius: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Evasion direction of Eq. 4-6 seen from estimated target positions.

    ``d = normalise(sum_{i in U} r / |r|^2)``, ``r = peak - p_i``, over the UAVs within the
    target's sense radius R_t (``dist <= R_t``, SPEC §3 Decision).

    Args:
        peaks: ``(T, 2)`` estimated target positions [m].
        uav_xy: ``(K, 2)`` positions [m] of the UAVs the predicting UAV knows.
        sense_radius: ``(T,)`` R_t of each target [m].

    Returns:
        ``(T,)`` headings [rad] (NaN where no UAV is in range or the sum vanishes) and the
        ``(T,)`` bool mask of targets with a UAV in range.

    Example:
        >>> h, ok = escape_direction(np.array([[1000.0, 0.0]]), np.array([[500.0, 0.0]]),
        ...                          np.array([900.0]))
        >>> float(h[0]), bool(ok[0])
        (0.0, True)
    """
    r = peaks[:, None, :] - uav_xy[None, :, :]
    d2 = np.sum(r * r, axis=-1)
    near = (d2 <= sense_radius[:, None] ** 2) & (d2 > 0.0)
    contrib = np.where(near[..., None], r / np.where(d2 > 0.0, d2, 1.0)[..., None], 0.0)
    v = contrib.sum(axis=1)
    norm = np.hypot(v[:, 0], v[:, 1])
    anyin = near.any(axis=1)
    good = anyin & (norm > 0.0)
    head = np.where(good, np.arctan2(v[:, 1], v[:, 0]), np.nan)
    return head, anyin


def slide_along_border(
    position: NDArray[np.float64],
    heading: NDArray[np.float64],
    step: NDArray[np.float64],
    size: tuple[float, float],
) -> NDArray[np.float64]:
    """Heading after an evading target slides along the border (SPEC §3).

    The component of the move that would leave ``[0, L_x] x [0, L_y]`` is dropped; when
    nothing is left (a corner) the heading is kept.
    """
    dx = step * np.cos(heading)
    dy = step * np.sin(heading)
    x2 = position[..., 0] + dx
    y2 = position[..., 1] + dy
    dx = np.where((x2 < 0.0) | (x2 > size[0]), 0.0, dx)
    dy = np.where((y2 < 0.0) | (y2 > size[1]), 0.0, dy)
    moved = (dx != 0.0) | (dy != 0.0)
    return np.where(moved, np.arctan2(dy, dx), heading)


# --------------------------------------------------------------------------- the tracker
class Tracker:
    """Keeps every UAV's track of every target (SPEC §5.1) from its own map.

    Each step, for every valid track of UAV i: the gate is centred on the last estimate
    advanced one step along its heading; the new estimate is the most probable cell of
    UAV i's map inside the gate; the heading is the escape direction of Eq. 6 from the UAVs
    that UAV i knows (itself and its neighbours) within R_t of the estimate, sliding along
    the border like the targets do; with none in range the last heading is kept (or, with
    ``config.adaptive``, the direction of the track's own smoothed motion when it moves);
    the speed is the report's. With ``config.reacquire``, a track whose gate holds no fix
    jumps to a fix in the disc the target can have reached since the last one; with
    ``config.reacquire_search`` as well, a lost track with no fix in that disc moves to its
    most probable cell (the likeliest place the motion model allows), not the gate's.

    Args:
        grid: the search grid.
        config: the prediction parameters.
        scenario: the scenario (fleet size, targets' sense radii R_t, step length).

    Example:
        >>> from crsaet.config import PredictionConfig, Scenario
        >>> from crsaet.belief.reports import Report
        >>> s = Scenario.model_validate({"uavs": [{"position": [100, 100]}],
        ...                              "targets": [{"position": [3000, 1500]}]})
        >>> tr = Tracker(s.grid, PredictionConfig(), s)
        >>> tr.start(Report(0, 0, (3000.0, 1500.0), 0.0, 8.0))
        >>> bool(tr.tracks.valid[0, 0]), tr.tracks.position[0, 0].tolist()
        (True, [3000.0, 1500.0])
    """

    def __init__(self, grid: Grid, config: PredictionConfig, scenario: Scenario) -> None:
        self.grid = grid
        self.config = config
        self.n_uavs = scenario.n_uavs
        self.n_targets = scenario.n_targets
        self.step_seconds = float(scenario.step_seconds)
        self.size = (float(grid.size[0]), float(grid.size[1]))
        self.sense_radius = np.array([t.sense_radius for t in scenario.targets], dtype=float)
        self._tracks = Tracks.empty(self.n_uavs, self.n_targets)
        self._started = np.zeros(self.n_targets, dtype=bool)
        self._report_heading = np.zeros(self.n_targets)
        self._failed = np.zeros(self.n_uavs, dtype=bool)
        self._closed = np.zeros(self.n_targets, dtype=bool)
        self._velocity = np.zeros((self.n_uavs, self.n_targets, 2))
        b, pd, pf = (
            scenario.prior.background,
            scenario.uav.detection_prob,
            scenario.uav.false_alarm_prob,
        )
        # a fix: a cell holding at least one detection's worth of evidence over the background
        self.fix_threshold = pd * b / (pd * b + pf * (1.0 - b)) - 1e-9
        self._fix = np.full((self.n_uavs, self.n_targets, 2), np.nan)
        self._since = np.zeros((self.n_uavs, self.n_targets), dtype=np.int64)

    @property
    def tracks(self) -> Tracks:
        """The current tracks (a copy)."""
        return self._tracks.copy()

    def copy(self) -> Tracker:
        """An independent copy (to roll predictions forward without touching this one)."""
        new = copy.copy(self)  # shares the grid, config and constants
        for name, value in vars(self).items():
            if isinstance(value, np.ndarray):
                setattr(new, name, value.copy())
        new._tracks = self._tracks.copy()
        return new

    def start(self, report: Report) -> None:
        """Every (non-failed) UAV starts a track of ``report.target`` from the report."""
        j = int(report.target)
        if not 0 <= j < self.n_targets:
            raise ValueError(f"report for target {j}, but the scenario has {self.n_targets}")
        self._started[j] = True
        self._report_heading[j] = report.heading
        if self._closed[j]:
            return
        live = ~self._failed
        t = self._tracks
        t.position[live, j] = np.asarray(report.position, dtype=np.float64)
        t.heading[live, j] = float(wrap(report.heading))
        t.speed[live, j] = float(report.speed)
        t.valid[live, j] = True
        self._velocity[live, j] = 0.0
        self._fix[live, j] = t.position[live, j]
        self._since[live, j] = 0

    def update(self, prob: NDArray[np.float64], knowledge: Knowledge) -> Tracks:
        """Advance every valid track with the UAVs' maps ``prob`` ``(n_uav, M)``.

        Reports in ``knowledge.reports`` not yet started are started first. Tracks of
        targets declared found and of failed UAVs become (and stay) invalid.

        Returns:
            The updated tracks (a copy).
        """
        for rep in knowledge.reports:
            if not self._started[rep.target]:
                self.start(rep)
        t = self._tracks
        inactive = ~np.asarray(knowledge.active, dtype=bool)
        self._failed |= inactive
        t.valid[self._failed, :] = False
        found = np.asarray(knowledge.found, dtype=bool)
        if found.size:
            self._closed[: found.size] |= found[: self.n_targets]
        t.valid[:, self._closed] = False
        t.position[~t.valid] = np.nan
        if not t.valid.any():
            return self.tracks
        prob = np.asarray(prob, dtype=np.float64)
        step = t.speed * self.step_seconds  # (n_uav, T) [m]
        old = t.position.copy()
        # 1. gate peaks, vectorised over UAVs for each target
        cell = max(self.grid.dx, self.grid.dy)
        for j in np.flatnonzero(t.valid.any(axis=0)):
            rows = np.flatnonzero(t.valid[:, j])
            ahead = old[rows, j] + step[rows, j, None] * np.stack(
                [np.cos(t.heading[rows, j]), np.sin(t.heading[rows, j])], axis=-1
            )
            ahead = np.clip(ahead, 0.0, np.asarray(self.size))
            speed = float(t.speed[rows, j].max())
            radius = float(gate_radius(speed, self.step_seconds, self.config.gate_steps, cell))
            cells = gate_peaks(prob, ahead, radius, self.grid, rows=rows)
            fixed = prob[rows, cells] >= self.fix_threshold
            if self.config.reacquire and not fixed.all():
                lost = rows[~fixed]
                self._since[lost, j] += 1
                reach = radius + speed * self.step_seconds * self._since[lost, j]
                alt = gate_peaks(
                    prob, self._fix[lost, j], reach, self.grid, prefer=ahead[~fixed], rows=lost
                )
                found_again = prob[lost, alt] >= self.fix_threshold
                sub = cells[~fixed]
                take = found_again | self.config.reacquire_search
                sub[take] = alt[take]
                cells[~fixed] = sub
                fixed[~fixed] = found_again
            t.position[rows, j] = self.grid.center(cells)
            self._fix[rows[fixed], j] = t.position[rows[fixed], j]
            self._since[rows[fixed], j] = 0
        # 2. smoothed own motion (used by the adaptive variant)
        moved = np.where(t.valid[..., None], t.position - old, 0.0)
        a = self.config.adaptive_gain
        self._velocity = np.where(t.valid[..., None], (1 - a) * self._velocity + a * moved, 0.0)
        # 3. escape direction from the UAVs each UAV knows
        xy = np.asarray(knowledge.poses, dtype=np.float64)[:, :2]
        active = np.asarray(knowledge.active, dtype=bool)
        for i in np.flatnonzero(t.valid.any(axis=1)):
            known = knowledge.known_uavs(int(i))
            known = known[active[known]]
            js = np.flatnonzero(t.valid[i])
            head, _ = escape_direction(t.position[i, js], xy[known], self.sense_radius[js])
            evading = np.isfinite(head)
            if evading.any():
                head[evading] = slide_along_border(
                    t.position[i, js[evading]], head[evading], step[i, js[evading]], self.size
                )
            if self.config.adaptive:
                v = self._velocity[i, js]
                speed = np.hypot(v[:, 0], v[:, 1])
                moving = ~evading & (speed >= 0.5 * step[i, js])
                head[moving] = np.arctan2(v[moving, 1], v[moving, 0])
            keep = np.isnan(head)
            head[keep] = t.heading[i, js[keep]]
            t.heading[i, js] = wrap(head)
        return self.tracks
