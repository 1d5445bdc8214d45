"""The mission loop (SPEC §8, Algorithm 3).

Per step k:
events due (failures, appearances and their reports) -> prediction -> allocation ->
planning -> UAVs move -> targets move (routine or evasion, from the UAVs' new positions) ->
sensing -> observation exchange, Bayes and uncertainty updates -> detection check.

The ground truth (:class:`~crsaet.world.world.World`) and the beliefs
(:class:`~crsaet.belief.maps.BeliefMaps`) never share state: the only path from truth to
belief is :func:`~crsaet.world.sensor.observe`. The stages receive a
:class:`~crsaet.sim.knowledge.Knowledge`, never the world.

Randomness: one seed per run; ``SeedSequence(seed).spawn`` gives independent streams for
target motion, sensing, intelligence noise, communication and planning.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

import crsaet
from crsaet.allocation.base import Assignment
from crsaet.allocation.conflicts import count_conflicts
from crsaet.allocation.oracle import truth_tracks
from crsaet.belief.comms import Exchange, neighbour_graph
from crsaet.belief.maps import BeliefMaps
from crsaet.belief.reports import Report, apply_report, make_report, report_bump
from crsaet.config import AllocatorKind, MethodConfig, PriorKind, Scenario
from crsaet.planning.base import Plan, PlanningContext
from crsaet.sim.knowledge import Knowledge
from crsaet.sim.methods import Stages, build_stages
from crsaet.sim.metrics import MissionResult, separation_stats, time_summary
from crsaet.sim.recorder import Recorder
from crsaet.world.events import events_at, last_appearance
from crsaet.world.sensor import observe
from crsaet.world.world import World

STREAMS = ("targets", "sensing", "intel", "comms", "planner")


def rng_streams(seed: int) -> dict[str, np.random.Generator]:
    """Independent generators for one run, derived with ``SeedSequence.spawn``."""
    children = np.random.SeedSequence(seed).spawn(len(STREAMS))
    return {name: np.random.default_rng(s) for name, s in zip(STREAMS, children, strict=True)}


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
    ) -> None:
        self.scenario = scenario
        self.method = method.with_overrides(scenario.method)
        self.seed = int(seed)
        self.max_steps = int(max_steps if max_steps is not None else scenario.max_steps)
        self.rng = rng_streams(self.seed)
        self.world = World(scenario)
        grid = scenario.grid
        background = scenario.prior.background
        self.beliefs = BeliefMaps.uniform(scenario.n_uavs, grid.n_cells, background)
        self.stages: Stages = build_stages(self.method, scenario)
        self.exchange = Exchange(scenario.n_uavs, scenario.comms)
        self.reports: list[Report] = []
        self.recorder = Recorder(snapshot_steps) if record else None
        self.covered = np.zeros(grid.n_cells, dtype=bool)
        self.detection_steps: list[int | None] = [None] * scenario.n_targets

    # ------------------------------------------------------------------ helpers
    def knowledge(self, step: int) -> Knowledge:
        """What the fleet knows now (built from its own poses, never from the targets)."""
        w = self.world
        nbrs = neighbour_graph(w.uav_poses[:, :2], w.uav_active, self.scenario.uav.comm_radius)
        return Knowledge(
            step=step,
            poses=w.uav_poses.copy(),
            active=w.uav_active.copy(),
            neighbours=nbrs,
            reports=tuple(self.reports),
            found=w.detected.copy(),
        )

    def _issue_reports(self, step: int, targets: tuple[int, ...]) -> None:
        sc, w = self.scenario, self.world
        for j in targets:
            rep = make_report(
                j,
                step,
                w.targets.position[j],
                float(w.targets.heading[j]),
                float(w.targets.speed[j]),
                sc.prior.position_sigma,
                sc.prior.heading_sigma,
                sc.grid,
                self.rng["intel"],
            )
            self.reports.append(rep)
            self.stages.tracker.start(rep)
            bump = report_bump(rep, sc.grid, sc.prior.spread, sc.prior.amplitude)
            act = w.uav_active
            self.beliefs.prob[act] = apply_report(self.beliefs.prob[act], bump)

    def _allocate(self, knowledge: Knowledge, tracks_est: object) -> Assignment:
        if self.method.allocation.kind is AllocatorKind.ORACLE:
            t = self.world.targets
            tracks_est = truth_tracks(
                t.position,
                t.heading,
                t.speed,
                t.active & ~self.world.detected,
                self.scenario.n_uavs,
            )
        return self.stages.allocator.allocate(knowledge, tracks_est)  # type: ignore[arg-type]

    def _decide(self, know: Knowledge) -> tuple[NDArray[np.float64], Assignment, Plan]:
        """The decision phase: tracks, prediction, allocation, planning (timed)."""
        st = self.stages
        tracks = st.tracker.update(self.beliefs.prob, know)
        prior = st.predictor.predict(self.beliefs.prob, know, tracks)
        assignment = self._allocate(know, tracks)
        plan = st.planner.plan(
            PlanningContext(know, prior, self.beliefs.unc, assignment), self.rng["planner"]
        )
        return prior, assignment, plan

    # ------------------------------------------------------------------ loop
    def run(self, on_step: Callable[[StepInfo], None] | None = None) -> MissionResult:
        """Simulate until every target is found or ``max_steps``; return the metrics."""
        sc, w = self.scenario, self.world
        fleet = sc.uav
        times: list[float] = []
        coverage_curve: list[float] = []
        detected_curve: list[int] = []
        coverage_at: dict[str, float] = {}
        nfz_entries = unsafe = conflicts = 0
        violations = sep_unsafe = gave_way = 0
        min_sep = float("inf")
        path_length = np.zeros(sc.n_uavs)
        all_appeared_at = last_appearance(sc)
        failure_steps = {u.fails_at for u in sc.uavs if u.fails_at is not None}
        if self.recorder is not None:
            self.recorder.start(w.uav_poses, w.uav_active, w.targets.position, w.targets.active)
        steps = 0
        for k in range(self.max_steps):
            ev = events_at(sc, k)
            w.apply_events(ev)
            if k in failure_steps:
                coverage_at[str(k)] = float(self.covered.mean())
            if sc.prior.kind is PriorKind.REPORTS:
                self._issue_reports(k, ev.appearances)
            if not w.uav_active.any():
                break  # nothing left to search with
            know = self.knowledge(k)

            t0 = time.perf_counter()
            prior, assignment, plan = self._decide(know)
            times.append((time.perf_counter() - t0) * 1e3)
            self.beliefs.prob[w.uav_active] = prior[w.uav_active]
            conflicts += count_conflicts(assignment, know, self.method.allocation.n_max)
            if plan.unsafe is not None:
                unsafe += int(np.sum(plan.unsafe & w.uav_active))
            if plan.separation_unsafe is not None:
                sep_unsafe += int(np.sum(plan.separation_unsafe & w.uav_active))
            if plan.gave_way is not None:
                gave_way += int(np.sum(plan.gave_way & w.uav_active))

            active_before = w.uav_active.copy()
            paths, entries = w.move_uavs(plan.commands)
            nfz_entries += entries
            path_length[active_before] += sc.step_distance
            if active_before.sum() >= 2:
                d_min, below = separation_stats(paths[active_before][:, :, :2], fleet.safe_distance)
                min_sep = min(min_sep, d_min)
                violations += below
            w.move_targets(self.rng["targets"])

            ids = np.flatnonzero(w.uav_active)
            obs = observe(
                sc.grid,
                w.uav_poses[ids, :2],
                ids,
                w.target_cells(),
                fleet.sensor_radius,
                fleet.detection_prob,
                fleet.false_alarm_prob,
                k,
                self.rng["sensing"],
            )
            for o in obs:
                self.covered[o.cells] = True
            nbrs = neighbour_graph(w.uav_poses[:, :2], w.uav_active, fleet.comm_radius)
            received = self.exchange.deliver(obs, nbrs, w.uav_active, k, self.rng["comms"])
            self.beliefs.fuse(
                received,
                w.uav_active,
                fleet.detection_prob,
                fleet.false_alarm_prob,
                fleet.uncertainty_decay,
            )

            newly = self._detection_check()
            for j in np.flatnonzero(newly):
                self.detection_steps[j] = k + 1
            w.mark_detected(newly)
            steps = k + 1
            coverage_curve.append(float(self.covered.mean()))
            detected_curve.append(int(w.detected.sum()))
            if self.recorder is not None:
                self.recorder.step(
                    k,
                    w.uav_poses,
                    w.uav_active,
                    paths,
                    w.targets.position,
                    w.targets.active,
                    assignment.target,
                    w.detected,
                    self.beliefs.prob,
                )
            if on_step is not None:
                on_step(StepInfo(k, times[-1], detected_curve[-1], coverage_curve[-1]))
            if k >= all_appeared_at and w.detected.all():
                break

        found_all = bool(w.detected.all())
        return MissionResult(
            scenario=sc.name,
            method=self.method.name,
            seed=self.seed,
            steps=steps,
            steps_to_all=max(s for s in self.detection_steps if s is not None)
            if found_all
            else None,
            found_all=found_all,
            detection_steps=list(self.detection_steps),
            coverage_final=coverage_curve[-1] if coverage_curve else 0.0,
            coverage_curve=coverage_curve,
            detected_curve=detected_curve,
            step_time_ms=time_summary(times),
            min_separation_m=None if not np.isfinite(min_sep) else float(min_sep),
            nfz_entries=nfz_entries,
            unsafe_steps=unsafe,
            path_length_m=[float(x) for x in path_length],
            assignment_conflicts=conflicts,
            reference=self.method.reference,
            version=crsaet.__version__,
            config_hash=sc.config_hash(),
            method_config=self.method.model_dump(mode="json"),
            coverage_at=coverage_at,
            separation_violations=violations,
            separation_unsafe_steps=sep_unsafe,
            separation_interventions=gave_way,
        )

    def _detection_check(self) -> NDArray[np.bool_]:
        """Targets newly detected: some active UAV's map holds p >= delta_p in their cell."""
        w, sc = self.world, self.scenario
        candidates = w.targets.active & ~w.detected
        newly = np.zeros(sc.n_targets, dtype=bool)
        if not candidates.any() or not w.uav_active.any():
            return newly
        cells = sc.grid.cell_at(w.targets.position)
        prob = self.beliefs.prob[w.uav_active][:, cells]
        newly = candidates & np.any(prob >= sc.uav.confirm_threshold, axis=0)
        return newly


def run_mission(
    scenario: Scenario, method: MethodConfig, seed: int, *, record: bool = False
) -> MissionResult:
    """Convenience: run one mission and return its result."""
    return Mission(scenario, method, seed, record=record).run()
