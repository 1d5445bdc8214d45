"""The mission loop (SPEC §8, Algorithm 3).

Per step k:
events due (failures, appearances and their reports) -> tracks and prediction ->
allocation -> planning -> :meth:`World.step <crsaet.world.world.World.step>` (UAVs move,
targets move from the UAVs' new positions, sensing) -> observation exchange -> Bayes and
uncertainty fusion -> detection check -> metrics.

The ground truth (:class:`~crsaet.world.world.World`) and the beliefs
(:class:`~crsaet.belief.maps.BeliefMaps`) never share state: the only path from truth to
belief is :func:`~crsaet.world.sensor.sense`. The stages receive a
:class:`~crsaet.belief.knowledge.Knowledge`, never the world.

Randomness: one seed per run; ``SeedSequence(seed).spawn`` gives independent streams for
target motion, sensing, intelligence noise, communication and planning.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np
from numpy.typing import NDArray

import crsaet
from crsaet.allocation.conflicts import count_conflicts
from crsaet.belief.assignment import Assignment
from crsaet.belief.comms import Exchange, delivery_matrix, neighbour_graph
from crsaet.belief.knowledge import Knowledge
from crsaet.belief.maps import BeliefMaps
from crsaet.belief.reports import Bump, Report, apply_reports, make_report, report_bump
from crsaet.belief.tracks import Tracks
from crsaet.config import (
    AllocatorKind,
    MethodConfig,
    PredictorKind,
    PriorKind,
    Scenario,
    TrackSource,
)
from crsaet.errors import InvariantError
from crsaet.planning.problem import PlanningContext, PlanningResult
from crsaet.prediction.buffers import BufferPool
from crsaet.sim import kernels as compiled
from crsaet.sim.methods import Stages, build_stages, check_stages
from crsaet.sim.metrics import (
    MetricsAccumulator,
    MissionResult,
    separation_stats,
    time_summary,
)
from crsaet.sim.recorder import Recorder
from crsaet.sim.streams import rng_streams
from crsaet.world.events import events_at, last_appearance
from crsaet.world.sensor import Observation, Readings
from crsaet.world.world import World


@dataclass(frozen=True)
class Decision:
    """A method's decision at one step: what it knew, its assignment and its plan.

    ``decision_ms`` is the wall time of tracks, prediction, allocation and planning [ms].
    """

    knowledge: Knowledge
    assignment: Assignment
    plan: PlanningResult
    decision_ms: float


@dataclass(frozen=True)
class StepOutcome:
    """What :meth:`Mission.advance` did at step ``step`` (0-based)."""

    step: int
    paths: NDArray[np.float64]
    """``(n_uav, PATH_SAMPLES + 1, 3)`` sampled executed paths."""
    nfz_entries: int
    """Number of UAVs whose path entered a zone's radius R_w at this step."""
    entered: NDArray[np.bool_]
    """``(n_uav,)`` which UAVs' paths entered a zone's radius R_w at this step."""
    observations: list[Observation]
    """The sensor readings of this step (one per active UAV)."""
    sensed: Readings
    """The same readings as one batch (the observations are views of its arrays)."""
    newly_detected: NDArray[np.bool_]
    """``(n_targets,)`` targets confirmed at this step."""
    all_found: bool
    """Every target has appeared and been found."""
    closest: NDArray[np.float64]
    """``(n_uav,)`` each UAV's smallest distance [m] to another UAV that flew, over the
    samples of this step's paths (0..S); ``inf`` for a UAV that did not fly or flew alone."""


@dataclass
class StepInfo:
    """What one step produced, handed to an optional per-step callback."""

    step: int
    decision_ms: float
    detected: int
    coverage: float


class Mission:
    """One seeded mission of a method on a scenario.

    Example:
        >>> from crsaet.scenarios import resolve
        >>> from crsaet.sim.methods import get_method
        >>> m = Mission(resolve("prediction"), get_method("sweep"), seed=0, max_steps=3)
        >>> m.run().steps
        3
    """

    def __init__(
        self,
        scenario: Scenario,
        method: MethodConfig,
        seed: int,
        *,
        record: bool = True,
        max_steps: int | None = None,
        snapshot_steps: tuple[int, ...] = (10, 30, 50),
        kernels: bool = True,
        reuse_maps: BeliefMaps | None = None,
        decides: bool = True,
    ) -> None:
        """``reuse_maps``: the maps of a finished mission of the same fleet and grid, whose
        memory this mission takes over (refilled with the prior; their owner must not read
        them again): a new episode without paging in fresh maps (the envs' resets).
        ``decides=False``: the commands come from elsewhere (an env without a method), so
        the method's stages are built only if something reads them (:attr:`stages`)."""
        self.scenario = scenario
        self.kernels = kernels
        """Sensing, fusion, the separation metric and the detection check by their compiled
        kernels (:mod:`crsaet.sim.kernels`, the default), or by their numpy references
        (``kernels=False``): the same values, bit for bit (tests/sim/test_kernels.py)."""
        if kernels:
            compiled.load()
        self.method = method.with_overrides(scenario.method)
        self.seed = int(seed)
        self.max_steps = int(max_steps if max_steps is not None else scenario.max_steps)
        self.rng = rng_streams(self.seed)
        self.world = World(scenario, kernels=kernels)
        self.grid = grid = scenario.grid
        background = scenario.prior.background
        self.beliefs = BeliefMaps.uniform(scenario.n_uavs, grid.n_cells, background, reuse_maps)
        self._buffers = BufferPool()  # output memory of the prediction, reused across steps
        self._stages: Stages | None = None
        if decides:
            self._stages = build_stages(self.method, scenario, self.world)
        else:
            check_stages(self.method)  # a method naming an unknown stage fails here still
        self.exchange = Exchange(scenario.n_uavs, scenario.comms)
        self.reports: list[Report] = []
        self.recorder = Recorder(snapshot_steps) if record else None
        self.covered = np.zeros(grid.n_cells, dtype=bool)
        self._read_now = np.zeros(grid.n_cells, dtype=bool)
        """Scratch: the cells read this step, for the first-read metric (all False between)."""
        self.detection_steps: list[int | None] = [None] * scenario.n_targets
        self.first_read_steps: list[int | None] = [None] * scenario.n_targets
        self.step = 0
        """Steps flown so far; the open (or next) step is ``step``."""
        self.finished = False
        """True once every target is found, ``max_steps`` is reached or no UAV is left."""
        self.metrics: MetricsAccumulator | None = None
        self._open: tuple[Knowledge, Tracks, NDArray[np.float64]] | None = None
        self._links: NDArray[np.bool_] | None = None
        """The communication graph of the last exchange, at the UAVs' current poses: the
        next step's graph is it without the UAVs failed since (poses move only in
        ``advance``), so it is computed once per step."""
        self._predict_ms = 0.0
        self._all_appeared_at = last_appearance(scenario)
        self._failure_steps = {u.fails_at for u in scenario.uavs if u.fails_at is not None}
        # The UAVs' tracks feed prediction and allocation only; without either, or when
        # allocation works on the truth, nothing reads them.
        self._uses_tracks = self.method.prediction.kind is not PredictorKind.NONE or (
            self.method.allocation.kind is not AllocatorKind.NONE
            and self.method.allocation.tracks is TrackSource.BELIEF
        )

    @property
    def stages(self) -> Stages:
        """The method's stages (built here on first read when the mission does not decide)."""
        if self._stages is None:
            self._stages = build_stages(self.method, self.scenario, self.world)
        return self._stages

    # ------------------------------------------------------------------ helpers
    def knowledge(self, step: int) -> Knowledge:
        """What the fleet knows now (built from its own poses, never from the targets)."""
        w = self.world
        if self._links is None:
            xy, radius = w.uav_poses[:, :2], self.scenario.uav.comm_radius
            nbrs = neighbour_graph(xy, w.uav_active, radius, kernel=self.kernels)
        else:  # the graph of the last exchange (same poses), without the UAVs failed since
            act = w.uav_active
            nbrs = self._links & act[:, None] & act[None, :]
        return Knowledge(
            step=step,
            poses=w.uav_poses.copy(),
            active=w.uav_active.copy(),
            neighbours=nbrs,
            reports=tuple(self.reports),
            found=w.detected.copy(),
        )

    def _issue_reports(self, step: int, targets: tuple[int, ...]) -> None:
        sc, w, prior, kernel = self.scenario, self.world, self.scenario.prior, self.kernels
        bumps: list[Bump] = []
        for j in targets:
            t = w.targets
            rep = make_report(
                j, step, t.position[j], float(t.heading[j]), float(t.speed[j]),
                prior.position_sigma, prior.heading_sigma, sc.grid, self.rng["intel"],
            )  # fmt: skip
            self.reports.append(rep)
            bumps.append(report_bump(rep, sc.grid, prior.spread, prior.amplitude, kernel=kernel))
        if bumps:
            self.beliefs.prob = np.ascontiguousarray(self.beliefs.prob)
            rows = np.flatnonzero(w.uav_active)
            apply_reports(self.beliefs.prob, bumps, rows, kernel=kernel)

    def _predict(self, know: Knowledge) -> tuple[Tracks, NDArray[np.float64]]:
        """The belief phase of the decision: track update and prediction (the prior)."""
        if self._uses_tracks:
            tracks = self.stages.tracker.update(self.beliefs.prob, know)
        else:
            tracks = Tracks.empty(self.scenario.n_uavs, self.scenario.n_targets)
        if self.method.prediction.kind is PredictorKind.NONE:
            # the identity (with or without peak hold): a read-only view, no copy
            prior = self.beliefs.prob.view()
            prior.flags.writeable = False
            return tracks, prior
        with self._buffers.active():  # the stencil writes into the maps dropped last step
            prior = self.stages.predictor.predict(self.beliefs.prob, know, tracks)
        return tracks, prior

    def _adopt_prior(self, prior: NDArray[np.float64]) -> None:
        """The active UAVs' maps become their priors.

        With every UAV active, a fresh float64 prior array replaces the maps (no copy of
        ``n_uav x M`` values), and the maps it replaces, when nothing else holds them, are
        kept for the next prediction's output (:mod:`crsaet.prediction.buffers`); otherwise
        the active rows are copied.
        """
        act = self.world.uav_active
        if (
            act.all()
            and prior.shape == self.beliefs.prob.shape
            and prior.dtype == np.float64
            and prior.flags.c_contiguous
            and prior.flags.writeable
            and not np.shares_memory(prior, self.beliefs.prob)
        ):
            old, self.beliefs.prob = self.beliefs.prob, prior
            self._buffers.reclaim(old, held=1)
        else:
            self.beliefs.prob[act] = prior[act]

    def _decide(
        self, know: Knowledge, tracks: Tracks, prior: NDArray[np.float64]
    ) -> tuple[Assignment, PlanningResult]:
        """The choice phase of the decision: allocation and planning."""
        st = self.stages
        assignment = st.allocator.allocate(know, st.allocation_tracks.tracks(tracks, know))
        if st.coverage is not None:
            assignment = st.coverage.assign(assignment, know, prior, self.beliefs.unc)
        plan = self.stages.planner.plan(
            PlanningContext(know, prior, self.beliefs.unc, assignment), self.rng["planner"]
        )
        return assignment, plan

    # ------------------------------------------------------------------ step-wise API
    def begin(self) -> None:
        """Start the mission: record the initial state. Call once, before the first step."""
        if self.metrics is not None:
            raise InvariantError("Mission.begin() called twice; build a new Mission instead")
        w = self.world
        self.metrics = MetricsAccumulator.start(self.scenario.n_uavs)
        if self.recorder is not None:
            self.recorder.start(w.uav_poses, w.uav_active, w.targets.position, w.targets.active)

    def start_step(self) -> Knowledge | None:
        """Open step ``self.step``: events due, reports, track update and prediction.

        The prediction replaces the active UAVs' probability maps by their priors. Returns
        what the fleet knows for the decision, or None when the mission is over (every
        target found, ``max_steps`` reached, or no UAV left).
        """
        if self.metrics is None:
            self.begin()
        if self.finished:
            return None
        if self.step >= self.max_steps:
            self.finished = True
            return None
        sc, w, k = self.scenario, self.world, self.step
        ev = events_at(sc, k)
        w.apply_events(ev)
        if k in self._failure_steps:
            self._acc.coverage_at[str(k)] = self.covered_fraction()
        if sc.prior.kind is PriorKind.REPORTS:
            self._issue_reports(k, ev.appearances)
        if not w.uav_active.any():
            self.finished = True  # nothing left to search with
            return None
        know = self.knowledge(k)
        t0 = time.perf_counter()
        tracks, prior = self._predict(know)
        self._predict_ms = (time.perf_counter() - t0) * 1e3
        if self.method.prediction.kind is not PredictorKind.NONE:  # else prior == prob
            self._adopt_prior(prior)
        self._open = (know, tracks, prior)
        return know

    def decide(self) -> Decision:
        """Allocation and planning by the method's own stages, for the open step."""
        if self._open is None:
            raise InvariantError("Mission.decide() needs an open step (call start_step())")
        know, tracks, prior = self._open
        t0 = time.perf_counter()
        assignment, plan = self._decide(know, tracks, prior)
        ms = self._predict_ms + (time.perf_counter() - t0) * 1e3
        return Decision(know, assignment, plan, ms)

    def advance(
        self,
        commands: NDArray[np.float64],
        decision: Decision | None = None,
        *,
        unsafe: NDArray[np.bool_] | None = None,
    ) -> StepOutcome:
        """Close the open step: the UAVs fly ``commands``, then targets, sensing, fusion.

        Args:
            commands: ``(n_uav,)`` heading changes [rad] (clamped by the step model).
            decision: the method's decision for this step, when it chose the commands
                (its assignment conflicts, unsafe flags and time enter the metrics).
            unsafe: ``(n_uav,)`` UAVs for which no safe command existed, when the
                commands did not come from ``decision``.
        """
        if self._open is None:
            raise InvariantError("Mission.advance() needs an open step (call start_step())")
        know = self._open[0]
        self._open = None
        sc, w, k, acc = self.scenario, self.world, self.step, self._acc
        fleet = sc.uav
        if decision is not None:
            acc.times.append(decision.decision_ms)
            acc.conflicts += count_conflicts(
                decision.assignment, know, self.method.allocation.n_max
            )
            if unsafe is None:
                unsafe = decision.plan.unsafe
            assigned = decision.assignment.target
        else:
            acc.times.append(self._predict_ms)
            assigned = np.full(sc.n_uavs, -1, dtype=np.int64)
        act = w.uav_active
        if unsafe is not None:
            acc.unsafe += int(np.count_nonzero(unsafe & act))
        if decision is not None:
            plan = decision.plan
            if plan.separation_unsafe is not None:
                acc.separation_unsafe += int(np.count_nonzero(plan.separation_unsafe & act))
            if plan.gave_way is not None:
                acc.gave_way += int(np.count_nonzero(plan.gave_way & act))

        ws = w.step(commands, k, self.rng["targets"], self.rng["sensing"])
        paths, entries, obs = ws.paths, ws.nfz_entries, ws.observations
        acc.nfz_entries += entries
        acc.path_length[ws.flew] += sc.step_distance
        closest = np.full(sc.n_uavs, np.inf)
        if np.count_nonzero(ws.flew) >= 2:
            if self.kernels:
                sep = compiled.separation_stats(paths, np.flatnonzero(ws.flew), fleet.safe_distance)
            else:
                sep = separation_stats(paths[ws.flew][:, :, :2], fleet.safe_distance)
            acc.min_sep = min(acc.min_sep, sep.min_distance)
            acc.separation_violations += sep.below
            closest[ws.flew] = sep.closest
        if obs:
            read = ws.sensed.cells  # the observations' cells, one after the other
            self.covered[read] = True
            self._note_first_reads(read, k)
        nbrs = neighbour_graph(w.uav_poses[:, :2], act, fleet.comm_radius, kernel=self.kernels)
        self._links = nbrs
        rates = (fleet.detection_prob, fleet.false_alarm_prob, fleet.uncertainty_decay)
        received: list[list[Observation]] | None = None
        if self.kernels and self.exchange.config.latency == 0:
            # no message waits: fusion reads the pairs off the delivery matrix
            reach = delivery_matrix(nbrs, act, self.exchange.config, self.rng["comms"])
            compiled.fuse_sensed(self.beliefs, ws.sensed, reach, act, *rates)
            if fleet.confirm_by_reading:
                received = self.exchange.route(obs, reach, act, k)
        else:
            received = self.exchange.deliver(obs, nbrs, act, k, self.rng["comms"])
            fuse = partial(compiled.fuse, self.beliefs) if self.kernels else self.beliefs.fuse
            fuse(received, act, *rates)

        newly = self._detection_check(received if fleet.confirm_by_reading else None)
        if newly.any():
            acc.unread_detections += unread_count(self.grid.cell_at(w.targets.position[newly]), obs)
        for j in np.flatnonzero(newly):
            self.detection_steps[j] = k + 1
        w.mark_detected(newly)
        self.step = k + 1
        acc.coverage_curve.append(self.covered_fraction())
        acc.detected_curve.append(int(np.count_nonzero(w.detected)))
        if self.recorder is not None:
            self.recorder.step(
                k,
                w.uav_poses,
                w.uav_active,
                paths,
                w.targets.position,
                w.targets.active,
                assigned,
                w.detected,
                self.beliefs.prob,
            )
        all_found = k >= self._all_appeared_at and bool(w.detected.all())
        if all_found or self.step >= self.max_steps:
            self.finished = True
        return StepOutcome(
            step=k,
            paths=paths,
            nfz_entries=entries,
            entered=w.entered.copy(),
            observations=obs,
            sensed=ws.sensed,
            newly_detected=newly,
            all_found=all_found,
            closest=closest,
        )

    def _note_first_reads(self, read: NDArray[np.int64], k: int) -> None:
        """Record step ``k + 1`` for the active targets whose cell ``read`` holds for the first
        time (ground truth, for the metric only: nothing here reaches a belief)."""
        w, steps = self.world, self.first_read_steps
        todo = [j for j in np.flatnonzero(w.targets.active).tolist() if steps[j] is None]
        if not todo:
            return
        mark = self._read_now
        if self.kernels:
            hit = compiled.first_reads(read, w.targets.position, todo, self.grid, mark)
        else:
            # membership by a scratch mask of the read cells (np.isin's answer, without
            # its sort), cleared again after
            cells = self.grid.cell_at(w.targets.position[todo])
            mark[read] = True
            hit = mark[cells]
            mark[read] = False
        for j, h in zip(todo, hit.tolist(), strict=True):
            if h:
                steps[j] = k + 1

    def covered_fraction(self) -> float:
        """Fraction of cells covered so far (``covered.mean()``, by a count: the same value)."""
        return np.count_nonzero(self.covered) / self.covered.size

    @property
    def _acc(self) -> MetricsAccumulator:
        if self.metrics is None:
            raise InvariantError("the mission has not begun (call Mission.begin())")
        return self.metrics

    def result(self) -> MissionResult:
        """The metrics of the mission so far (complete once ``finished``)."""
        sc, w, acc = self.scenario, self.world, self._acc
        found_all = bool(w.detected.all())
        return MissionResult(
            scenario=sc.name,
            method=self.method.name,
            seed=self.seed,
            steps=self.step,
            steps_to_all=max(s for s in self.detection_steps if s is not None)
            if found_all
            else None,
            found_all=found_all,
            detection_steps=list(self.detection_steps),
            coverage_final=acc.coverage_curve[-1] if acc.coverage_curve else 0.0,
            coverage_curve=list(acc.coverage_curve),
            detected_curve=list(acc.detected_curve),
            step_time_ms=time_summary(acc.times),
            min_separation_m=None if not np.isfinite(acc.min_sep) else float(acc.min_sep),
            nfz_entries=acc.nfz_entries,
            unsafe_steps=acc.unsafe,
            path_length_m=[float(x) for x in acc.path_length],
            assignment_conflicts=acc.conflicts,
            reference=self.method.reference,
            version=crsaet.__version__,
            config_hash=sc.config_hash(),
            method_config=self.method.model_dump(mode="json"),
            coverage_at=dict(acc.coverage_at),
            separation_violations=acc.separation_violations,
            separation_unsafe_steps=acc.separation_unsafe,
            separation_interventions=acc.gave_way,
            unread_detections=acc.unread_detections,
            first_read_steps=list(self.first_read_steps),
        )

    # ------------------------------------------------------------------ loop
    def run(self, on_step: Callable[[StepInfo], None] | None = None) -> MissionResult:
        """Simulate until every target is found or ``max_steps``; return the metrics.

        The loop of the step-wise API: ``start_step``, ``decide``, ``advance``.
        """
        self.begin()
        while self.start_step() is not None:
            decision = self.decide()
            self.advance(decision.plan.commands, decision)
            if on_step is not None:
                acc = self._acc
                on_step(
                    StepInfo(
                        self.step - 1,
                        acc.times[-1],
                        acc.detected_curve[-1],
                        acc.coverage_curve[-1],
                    )
                )
        return self.result()

    def _detection_check(
        self, received: Sequence[Sequence[Observation]] | None = None
    ) -> NDArray[np.bool_]:
        """Targets newly detected: some active UAV's map holds p >= delta_p in their cell;
        with ``received`` (``uav.confirm_by_reading``), a UAV that applied a positive reading
        of the cell taken at this step (its own or a neighbour's; a delayed one is older)."""
        newly = self._map_confirmed()
        if received is None or not newly.any():
            return newly
        w, k = self.world, self.step
        cells = self.grid.cell_at(w.targets.position)
        threshold = self.scenario.uav.confirm_threshold
        active = np.flatnonzero(w.uav_active).tolist()
        for j in np.flatnonzero(newly).tolist():
            c = int(cells[j])
            newly[j] = any(
                self.beliefs.prob[i, c] >= threshold
                and any(o.step == k and bool(np.any(o.readings[o.cells == c])) for o in received[i])
                for i in active
            )
        return newly

    def _map_confirmed(self) -> NDArray[np.bool_]:
        """Targets newly detected by SPEC §8's rule: some active UAV's map holds p >= delta_p
        in their cell."""
        w, sc = self.world, self.scenario
        if self.kernels:
            return compiled.confirmed(
                self.beliefs.prob,
                w.uav_active,
                w.targets.active,
                w.detected,
                w.targets.position,
                self.grid,
                sc.uav.confirm_threshold,
            )
        candidates = w.targets.active & ~w.detected
        newly = np.zeros(sc.n_targets, dtype=bool)
        if not candidates.any() or not w.uav_active.any():
            return newly
        cells = self.grid.cell_at(w.targets.position)
        prob = self.beliefs.prob[np.ix_(np.flatnonzero(w.uav_active), cells)]
        newly = candidates & np.any(prob >= sc.uav.confirm_threshold, axis=0)
        return newly


def unread_count(cells: NDArray[np.intp], observations: Sequence[Observation]) -> int:
    """How many of the detected targets' ``cells`` no observation of the step read.

    Example:
        >>> obs = [Observation(0, 5, np.array([3, 4]), np.array([True, False]))]
        >>> unread_count(np.array([4, 7]), obs)
        1
    """
    if not observations:
        return int(cells.size)
    read = np.concatenate([o.cells for o in observations])
    return int(np.count_nonzero(~np.isin(cells, read)))


def run_mission(
    scenario: Scenario, method: MethodConfig, seed: int, *, record: bool = False
) -> MissionResult:
    """Convenience: run one mission and return its result."""
    return Mission(scenario, method, seed, record=record).run()
