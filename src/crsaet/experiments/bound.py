"""Perfect-information references for any scenario: how fast could the fleet possibly be?

Two numbers, with different claims (docs/bound.md says which assumption does what):

**The routing reference** (``bound_steps``): the time for the fleet to confirm every
target when the targets' positions and routine motion are known. Each UAV flies a
sequence of targets; each leg is the earliest intercept of the target's known motion (its
straight course at its speed, reflected at the borders, no random walk, no evasion) by a
shortest Dubins path (:mod:`crsaet.geometry.dubins`) to a point within R_s of it; the
target is confirmed ``k - 1`` steps after it first enters the footprint, ``k`` being the
fewest positive readings the Bayes update needs from the prior to cross delta_p (see
:func:`confirm_readings`); a UAV that fails before that step cannot serve it. The fleet's
time is the latest confirmation; the assignment minimises it (min-max multi-vehicle
routing): exactly by branch and bound for few targets, by a greedy construction plus local
search otherwise, and the relaxation "every target by its best single UAV, flown directly"
bounds the routing optimum from below. It is a reference, **not** a lower bound: a UAV can
see several targets in one footprint, a target's random walk or evasion can bring it
closer, and the Dubins-to-disc length is the minimum over sampled aim points. Its causal
variant (``causal_bound_steps``) knows a late target only from its appearance step.

**The lower bound** (``lower_bound_steps``): a time no method can beat in this simulator.
After ``n`` steps a UAV is within ``n d`` of its start (Dubins paths are never shorter
than the straight line), a target within ``(n - a_j) v_j T_s`` of where it appeared
(evasion, the random walk and the border all keep it at its speed or slower), and a target
is seen only from within R_s plus half a cell's diagonal (the footprint takes whole
cells). Confirmation needs ``k`` positive readings of the target's cell; readings of
several UAVs in the same step are all counted, and the readings of UAVs that fail stop at
their failure. No-fly zones are ignored, which can only lower it. It assumes only that a
cell is confirmed by readings of that cell (a prediction that raises an unobserved cell to
delta_p, or several intel bumps stacked on one cell, are outside it).

Example:
    >>> from crsaet.scenarios import resolve
    >>> b = compute_bound(resolve("prediction"))
    >>> b.lower_bound_steps <= b.relaxation_steps <= b.bound_steps
    True
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.config import PriorKind, Scenario
from crsaet.geometry.dubins import shortest_paths
from crsaet.world.targets import reflect

__all__ = [
    "BoundResult",
    "LegModel",
    "brute_force_routing",
    "compute_bound",
    "confirm_readings",
    "lower_bound",
    "solve_routing",
]

Pose = tuple[float, float, float]

EXACT_TARGETS = 8
"""Scenarios with at most this many targets are routed exactly (branch and bound)."""
NODE_LIMIT = 200_000
"""Branch-and-bound nodes before the search gives up and keeps its best solution."""


def confirm_readings(scenario: Scenario) -> int:
    """Fewest positive readings of one cell that take the prior over delta_p.

    Each positive reading multiplies the odds of a cell by p_d / p_f (Eq. 7). The most
    favourable prior of a target's cell is the peak of one intel bump,
    ``1 - (1 - p0)(1 - a)``, with reports, and the background ``p0`` without them. With
    the defaults (0.5, bump 0.5, p_d / p_f = 4, delta_p = 0.9) that is 1 reading with
    reports (odds 3 -> 12 >= 9) and 2 without (odds 1 -> 4 -> 16).

    Example:
        >>> from crsaet.scenarios import resolve
        >>> confirm_readings(resolve("scenario1"))
        1
    """
    fleet, prior = scenario.uav, scenario.prior
    p0 = prior.background
    if prior.kind is PriorKind.REPORTS:
        p0 = 1.0 - (1.0 - p0) * (1.0 - prior.amplitude)
    odds = p0 / (1.0 - p0)
    goal = fleet.confirm_threshold / (1.0 - fleet.confirm_threshold)
    ratio = fleet.detection_prob / fleet.false_alarm_prob
    k = 0
    while odds < goal * (1.0 - 1e-12):
        odds *= ratio
        k += 1
    return k


# --------------------------------------------------------------------------- legs
@dataclass(frozen=True)
class Leg:
    """One UAV's flight to one target: the entry step, confirmation step and end pose."""

    entry: int
    """Observation number (= step count) at which the target is first in the footprint."""
    confirm: int
    """Step at which the target is confirmed (entry + readings - 1)."""
    end: Pose
    """Pose at the entry point [m, m, rad]."""


class LegModel:
    """Earliest Dubins intercepts of the targets' known motion (the routing reference).

    Args:
        scenario: the mission.
        aim_points: points sampled on the half of the R_s circle that faces the UAV.
        headings: arrival headings sampled per aim point (plus the bearing from the UAV
            to the aim point and the one towards the target).
        window: steps evaluated per vectorised batch of the intercept search.
        causal: a UAV learns of a target only when it appears (as from its intel report):
            a leg to a late target leaves no earlier than its appearance step, the UAV
            waiting where it is until then. False: late targets are known from the start.
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        aim_points: int = 13,
        headings: int = 8,
        window: int = 8,
        causal: bool = False,
    ) -> None:
        self.scenario = scenario
        self.causal = causal
        self.d = scenario.step_distance
        self.radius = scenario.uav.min_turn_radius
        self.sensor = scenario.uav.sensor_radius
        self.readings = confirm_readings(scenario)
        self.window = window
        self.horizon = 3 * scenario.max_steps
        self.appears = np.array([t.appears_at for t in scenario.targets], dtype=int)
        self._track = self._tracks(self.horizon)
        self._offsets = np.linspace(-0.5 * math.pi, 0.5 * math.pi, aim_points)
        self._headings = np.linspace(-math.pi, math.pi, headings, endpoint=False)
        self.fails = [u.fails_at if u.fails_at is not None else math.inf for u in scenario.uavs]
        self.starts: list[Pose] = [(u.position[0], u.position[1], u.heading) for u in scenario.uavs]
        self._cache: dict[tuple[Pose, int, int], Leg | None] = {}

    def _tracks(self, moves: int) -> NDArray[np.float64]:
        """``(targets, moves + 1, 2)`` positions after 0..moves routine moves (no noise)."""
        sc = self.scenario
        pos = np.array([t.position for t in sc.targets], dtype=np.float64)
        head = np.array([t.heading for t in sc.targets], dtype=np.float64)
        step = np.array([t.speed for t in sc.targets], dtype=np.float64) * sc.step_seconds
        out = np.empty((pos.shape[0], moves + 1, 2))
        out[:, 0] = pos
        for m in range(moves):
            moved = pos + step[:, None] * np.stack([np.cos(head), np.sin(head)], axis=1)
            pos, head = reflect(moved, head, sc.area.size)
            out[:, m + 1] = pos
        return out

    def target_at(self, j: int, n: NDArray[np.int_]) -> NDArray[np.float64]:
        """Target ``j``'s position at the observation of step count ``n`` [m]."""
        moves = np.clip(n - self.appears[j], 0, self.horizon)
        return self._track[j, moves]

    def leg(self, pose: Pose, n0: int, j: int, uav: int) -> Leg | None:
        """Earliest intercept of target ``j`` by a UAV at ``pose`` after ``n0`` steps.

        Returns None when the UAV fails before the target would be confirmed, or no
        intercept exists within three times ``max_steps``.
        """
        key = (pose, n0, j)
        if key not in self._cache:
            self._cache[key] = self._solve(pose, n0, j)
        leg = self._cache[key]
        if leg is None or leg.confirm > self.fails[uav]:
            return None
        return leg

    def _solve(self, pose: Pose, n0: int, j: int) -> Leg | None:
        p = np.array(pose[:2])
        if self.causal:
            n0 = max(n0, int(self.appears[j]))
        first = max(n0 + 1, int(self.appears[j]) + 1)
        ns = np.arange(first, self.horizon + 1)
        if ns.size == 0:  # the target appears after the horizon
            return None
        q = self.target_at(j, ns)
        gap = np.linalg.norm(q - p, axis=1) - self.sensor
        if gap[0] <= 0.0:
            return Leg(first, first + self.readings - 1, pose)
        reach = gap <= (ns - n0) * self.d  # the straight line: necessary for a Dubins path
        if not reach.any():
            return None
        i = int(np.argmax(reach))
        while i < ns.size:
            batch = ns[i : i + self.window]
            lengths, ends = self._disc_lengths(pose, q[i : i + self.window])
            ok = lengths <= (batch - n0) * self.d
            if ok.any():
                k = int(np.argmax(ok))
                n = int(batch[k])
                e = ends[k]
                return Leg(n, n + self.readings - 1, (float(e[0]), float(e[1]), float(e[2])))
            i += self.window
        return None

    def _disc_lengths(
        self, pose: Pose, centres: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Shortest sampled Dubins length from ``pose`` into each disc of radius R_s.

        Returns:
            ``(b,)`` lengths [m] and ``(b, 3)`` end poses of the best path per disc.
        """
        p = np.array(pose[:2])
        rel = p - centres  # (b, 2): from the disc centre towards the UAV
        base = np.arctan2(rel[:, 1], rel[:, 0])
        ang = base[:, None] + self._offsets[None, :]  # (b, a)
        aim = centres[:, None, :] + self.sensor * np.stack([np.cos(ang), np.sin(ang)], -1)
        bearing = np.arctan2(aim[..., 1] - p[1], aim[..., 0] - p[0])  # straight in
        inward = ang + math.pi  # towards the target
        heads = np.concatenate(
            [
                np.broadcast_to(self._headings, (*ang.shape, self._headings.size)),
                bearing[..., None],
                inward[..., None],
            ],
            axis=-1,
        )  # (b, a, h)
        goals = np.concatenate(
            [np.broadcast_to(aim[..., None, :], (*heads.shape, 2)), heads[..., None]], axis=-1
        )
        paths = shortest_paths(np.asarray(pose, dtype=np.float64), goals, self.radius)
        lengths = paths.lengths.reshape(goals.shape[0], -1)
        best = np.argmin(lengths, axis=1)
        flat = goals.reshape(goals.shape[0], -1, 3)
        rows = np.arange(goals.shape[0])
        return lengths[rows, best], flat[rows, best]

    def direct(self, uav: int, j: int) -> Leg | None:
        """The leg from UAV ``uav``'s start to target ``j``."""
        return self.leg(self.starts[uav], 0, j, uav)


# --------------------------------------------------------------------------- routing
@dataclass
class RoutingResult:
    """An assignment of target sequences to UAVs and its min-max time."""

    steps: float
    """Latest confirmation step (inf when some target cannot be served)."""
    sequences: list[list[int]]
    target_steps: list[int | None]
    optimal: bool
    solver: str
    nodes: int = 0


def _evaluate(
    model: LegModel, sequences: Sequence[Sequence[int]]
) -> tuple[float, list[int | None]]:
    """Min-max time of fixed sequences and the confirmation step of every target."""
    steps: list[int | None] = [None] * model.scenario.n_targets
    worst = 0.0
    for i, seq in enumerate(sequences):
        pose, n = model.starts[i], 0
        for j in seq:
            leg = model.leg(pose, n, j, i)
            if leg is None:
                return math.inf, steps
            steps[j] = leg.confirm
            worst = max(worst, leg.confirm)
            pose, n = leg.end, leg.confirm
    return worst, steps


def _greedy(model: LegModel, order: str) -> list[list[int]]:
    """Earliest-completion list scheduling (``order="earliest"``) or max-regret first."""
    n_u, n_t = model.scenario.n_uavs, model.scenario.n_targets
    state: list[tuple[Pose, int]] = [(model.starts[i], 0) for i in range(n_u)]
    seqs: list[list[int]] = [[] for _ in range(n_u)]
    left = set(range(n_t))
    while left:
        best: tuple[float, float, int, int] | None = None
        for j in sorted(left):
            times = []
            for i in range(n_u):
                leg = model.leg(state[i][0], state[i][1], j, i)
                times.append((leg.confirm if leg else math.inf, i))
            times.sort()
            t1, i1 = times[0]
            t2 = times[1][0] if len(times) > 1 else math.inf
            regret = (t2 - t1) if math.isfinite(t2) else 1e9
            score = (t1, 0.0) if order == "earliest" else (-regret, t1)
            cand = (score[0], score[1], j, i1)
            if best is None or cand < best:
                best = cand
        assert best is not None
        _, _, j, i = best
        leg = model.leg(state[i][0], state[i][1], j, i)
        if leg is None:  # no UAV can serve j: leave it to the evaluation (inf)
            seqs[i].append(j)
            left.discard(j)
            continue
        seqs[i].append(j)
        state[i] = (leg.end, leg.confirm)
        left.discard(j)
    return seqs


def _key(model: LegModel, seqs: Sequence[Sequence[int]]) -> tuple[float, float]:
    """(min-max time, sum of confirmation steps): the second breaks ties sensibly."""
    worst, steps = _evaluate(model, seqs)
    return worst, float(sum(s for s in steps if s is not None))


def _improve(model: LegModel, seqs: list[list[int]], rounds: int = 50) -> list[list[int]]:
    """Relocate moves that lower (min-max time, total time), first improvement."""
    best = _key(model, seqs)
    for _ in range(rounds):
        improved = False
        for a, sa in enumerate(seqs):
            for pa in range(len(sa)):
                for b in range(len(seqs)):
                    for pb in range(len(seqs[b]) + (0 if a == b else 1)):
                        trial = [list(s) for s in seqs]
                        trial[b].insert(pb, trial[a].pop(pa))
                        value = _key(model, trial)
                        if value < best:
                            best, seqs, improved = value, trial, True
                            break
                    if improved:
                        break
                if improved:
                    break
            if improved:
                break
        if not improved:
            break
    return seqs


def _heuristic(model: LegModel) -> RoutingResult:
    cands = [_improve(model, _greedy(model, order)) for order in ("earliest", "regret")]
    scored = [(_key(model, s), k) for k, s in enumerate(cands)]
    (value, _), k = min(scored)
    steps = _evaluate(model, cands[k])[1]
    return RoutingResult(value, cands[k], steps, optimal=False, solver="heuristic")


def _branch_and_bound(model: LegModel, incumbent: RoutingResult) -> RoutingResult:
    """Exact min-max routing: UAVs in turn either take one more target or are closed.

    Every assignment of ordered target sequences is generated exactly once; a node is
    pruned when its lower bound (the latest of: its own time, and for every target left
    the best direct leg from the current UAV's pose or a later UAV's start) is not below
    the incumbent.
    """
    n_u, n_t = model.scenario.n_uavs, model.scenario.n_targets
    direct = np.full((n_u, n_t), math.inf)
    for i in range(n_u):
        for j in range(n_t):
            leg = model.direct(i, j)
            if leg is not None:
                direct[i, j] = leg.confirm
    # best direct time of target j over UAVs u..end (suffix minima)
    suffix = np.minimum.accumulate(direct[::-1], axis=0)[::-1]
    best = _Incumbent(incumbent.steps, incumbent.sequences)
    seqs: list[list[int]] = [[] for _ in range(n_u)]

    def done(j: int, legs: dict[int, Leg | None]) -> float:
        leg = legs[j]
        return leg.confirm if leg is not None else math.inf

    def search(u: int, pose: Pose, n: int, left: frozenset[int], worst: float) -> None:
        if not left:
            if worst < best.value:
                best.value, best.sequences = worst, [list(s) for s in seqs]
            return
        if u >= n_u or best.limit_hit:
            return
        best.nodes += 1
        if best.nodes > NODE_LIMIT:
            best.limit_hit = True
            return
        later = suffix[u + 1] if u + 1 < n_u else np.full(n_t, math.inf)
        legs = {j: model.leg(pose, n, j, u) for j in left}
        bound = max([worst, *(min(done(j, legs), float(later[j])) for j in left)])
        if bound >= best.value:
            return
        for j in sorted(left, key=lambda j: done(j, legs)):
            leg = legs[j]
            if leg is None or max(worst, leg.confirm) >= best.value:
                continue
            seqs[u].append(j)
            search(u, leg.end, leg.confirm, left - {j}, max(worst, leg.confirm))
            seqs[u].pop()
        if u + 1 < n_u:
            search(u + 1, model.starts[u + 1], 0, left, worst)

    search(0, model.starts[0], 0, frozenset(range(n_t)), 0.0)
    steps: list[int | None] = (
        _evaluate(model, best.sequences)[1] if math.isfinite(best.value) else [None] * n_t
    )
    return RoutingResult(
        best.value,
        best.sequences,
        steps,
        optimal=not best.limit_hit,
        solver="exact" if not best.limit_hit else "heuristic (search limit)",
        nodes=best.nodes,
    )


@dataclass
class _Incumbent:
    """The best complete assignment found so far by the branch and bound."""

    value: float
    sequences: list[list[int]]
    nodes: int = 0
    limit_hit: bool = False


def solve_routing(model: LegModel, *, exact_targets: int = EXACT_TARGETS) -> RoutingResult:
    """Min-max routing: exact for at most ``exact_targets`` targets, heuristic otherwise."""
    heur = _heuristic(model)
    if heur.steps <= relaxation(model):  # the relaxation is reached: nothing can beat it
        heur.optimal, heur.solver = True, "heuristic (equals the relaxation: optimal)"
        return heur
    if model.scenario.n_targets > exact_targets:
        return heur
    exact = _branch_and_bound(model, heur)
    if exact.optimal:  # polish: fewer total steps at the same min-max time
        exact.sequences = _improve(model, exact.sequences)
        exact.target_steps = _evaluate(model, exact.sequences)[1]
    return exact


def brute_force_routing(model: LegModel) -> float:
    """Min-max time over every assignment and every order (tiny instances, for tests)."""
    n_u, n_t = model.scenario.n_uavs, model.scenario.n_targets
    best = math.inf
    for owners in itertools.product(range(n_u), repeat=n_t):
        groups = [[j for j in range(n_t) if owners[j] == i] for i in range(n_u)]
        for orders in itertools.product(*(itertools.permutations(g) for g in groups)):
            best = min(best, _evaluate(model, [list(o) for o in orders])[0])
    return best


def relaxation(model: LegModel) -> float:
    """Every target by its best single UAV flown directly: a lower bound of the routing."""
    worst = 0.0
    for j in range(model.scenario.n_targets):
        times = [model.direct(i, j) for i in range(model.scenario.n_uavs)]
        best = min((leg.confirm for leg in times if leg is not None), default=math.inf)
        worst = max(worst, best)
    return worst


# --------------------------------------------------------------------------- lower bound
def lower_bound(scenario: Scenario) -> tuple[float, list[float]]:
    """The bound no method beats (module docstring): fleet time and per-target times."""
    sc = scenario
    d = sc.step_distance
    reach = sc.uav.sensor_radius + 0.5 * math.hypot(sc.grid.dx, sc.grid.dy)
    k = max(confirm_readings(sc), 1)
    per_target = []
    for t in sc.targets:
        v = t.speed * sc.step_seconds
        first = []
        for u in sc.uavs:
            gap = math.dist(u.position, t.position) - reach
            e = max(t.appears_at + 1, math.ceil((gap + t.appears_at * v) / (d + v) - 1e-9), 1)
            last = u.fails_at if u.fails_at is not None else math.inf
            if e <= last:
                first.append((e, last))
        best = math.inf
        if first:
            # the first step by which the UAVs in range have given k readings in total
            horizon = max(e for e, _ in first) + k
            for n in range(min(e for e, _ in first), horizon + 1):
                total = sum(max(0.0, min(n, last) - e + 1) for e, last in first)
                if total >= k:
                    best = float(n)
                    break
        per_target.append(best)
    return max(per_target), per_target


# --------------------------------------------------------------------------- result
@dataclass
class BoundResult:
    """What ``crsaet bound`` reports (``to_dict`` is its ``--json`` form)."""

    scenario: str
    bound_steps: int | None
    """The routing reference [steps]: not a lower bound (``is_lower_bound`` is False)."""
    lower_bound_steps: int | None
    """No method can confirm every target before this step."""
    relaxation_steps: int | None
    """Lower bound of the routing problem: every target by its best UAV, directly."""
    routing_solver: str
    routing_optimal: bool
    confirm_readings: int
    target_steps: list[int | None]
    sequences: list[list[int]]
    lower_bound_target_steps: list[int | None]
    nodes: int
    causal_bound_steps: int | None = None
    """The routing reference when a target becomes known only at its appearance step."""
    is_lower_bound: bool = False
    bound_kind: str = "perfect-information routing reference"
    assumptions: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain data, ``bound_steps`` first."""
        data = asdict(self)
        return {"bound_steps": data.pop("bound_steps"), **data}


def _steps(x: float) -> int | None:
    return int(x) if math.isfinite(x) else None


ASSUMPTIONS = {
    "targets (reference)": "known start and routine course: straight at the target's "
    "speed, reflected at the borders; no random walk, no evasion",
    "targets (lower bound)": "any motion at most the target's speed (evasion, random walk "
    "and border included)",
    "travel (reference)": "shortest Dubins path to a point within R_s of the intercept "
    "position, minimum over sampled aim points and arrival headings",
    "travel (lower bound)": "straight line at v_u (never longer than a Dubins path); "
    "footprint reach R_s plus half a cell diagonal",
    "confirmation": "k positive readings of the target's cell from the most favourable "
    "prior (one bump peak with reports, the background without); the reference adds k - 1 "
    "steps of one UAV after first entry, the lower bound counts the readings of every UAV "
    "in range, several per step",
    "failures": "a UAV serves a target only if it is confirmed by its failure step",
    "no-fly zones": "ignored by both: the lower bound stays valid, the reference is "
    "optimistic around zones",
    "assignment": "min-max over UAV target sequences, one target per leg (a footprint "
    "that covers two targets at once is not exploited)",
    "communication": "ignored (readings of UAVs out of radio range are counted together)",
    "late targets": "known from the start in bound_steps (a UAV may be waiting where one "
    "appears); in causal_bound_steps a leg to a target leaves no earlier than its "
    "appearance step, the UAV waiting where it is until then",
}


def compute_bound(
    scenario: Scenario, *, exact_targets: int = EXACT_TARGETS, model: LegModel | None = None
) -> BoundResult:
    """Routing reference, its relaxation and the lower bound of one scenario."""
    legs = model or LegModel(scenario)
    routing = solve_routing(legs, exact_targets=exact_targets)
    if any(t.appears_at > 0 for t in scenario.targets):
        causal = solve_routing(LegModel(scenario, causal=True), exact_targets=exact_targets)
    else:
        causal = routing
    lb, lb_targets = lower_bound(scenario)
    return BoundResult(
        scenario=scenario.name,
        bound_steps=_steps(routing.steps),
        lower_bound_steps=_steps(lb),
        relaxation_steps=_steps(relaxation(legs)),
        routing_solver=routing.solver,
        routing_optimal=routing.optimal,
        confirm_readings=confirm_readings(scenario),
        target_steps=routing.target_steps,
        sequences=routing.sequences,
        lower_bound_target_steps=[_steps(x) for x in lb_targets],
        nodes=routing.nodes,
        causal_bound_steps=_steps(causal.steps),
        assumptions=dict(ASSUMPTIONS),
    )
