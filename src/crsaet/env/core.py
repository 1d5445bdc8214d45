"""The simulator behind both environments: one :class:`~crsaet.sim.engine.Mission`, stepped.

:class:`SearchCore` owns a mission of the real engine (the same world, sensing, Bayes
fusion, communication and belief pipeline as ``crsaet run``, with the same random streams).
A step: the agents' turn commands pass the safety guards (no-fly zones and separation), the
mission advances (UAVs fly, targets move and evade, sensing, exchange, fusion, detection),
the next step opens (events, intelligence reports, the belief pipeline's tracks and
prediction), and the observations are built from what the UAVs know.
"""

from __future__ import annotations

import math
import numbers
import sys
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.knowledge import Knowledge
from crsaet.config import (
    AllocationConfig,
    AllocatorKind,
    MethodConfig,
    PlannerConfig,
    PlannerKind,
    PredictionConfig,
    PredictorKind,
    Scenario,
)
from crsaet.env.config import ActionKind, EnvConfig
from crsaet.env.observations import WindowSampler, fleet_observations, observation_kernel
from crsaet.env.safety import GuardOutcome, SafetyLayer
from crsaet.errors import ActionError, MethodError
from crsaet.planning.separation import SeparationGuard
from crsaet.scenarios import resolve
from crsaet.sim import kernels
from crsaet.sim.engine import Decision, Mission, StepOutcome
from crsaet.sim.methods import get_method
from crsaet.sim.metrics import MissionResult

F64 = NDArray[np.float64]

SENSING_ONLY = MethodConfig(
    name="env",
    description="Environment belief pipeline: sensing and fusion only, no prediction",
    prediction=PredictionConfig(kind=PredictorKind.NONE),
    allocation=AllocationConfig(kind=AllocatorKind.NONE),
    planner=PlannerConfig(kind=PlannerKind.SWEEP),
)
"""The default belief pipeline: no prediction (the planner it names is never called)."""


def holds_bool(value: Any) -> bool:
    """A boolean anywhere in nested sequences and arrays (text holds none)."""
    if isinstance(value, bool | np.bool_):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype.kind == "b" or (
            value.dtype.kind == "O" and any(holds_bool(x) for x in value.flat)
        )
    if isinstance(value, Iterable) and not isinstance(value, str | bytes):
        return any(holds_bool(x) for x in value)
    return False


def saturated(x: Any) -> float:
    """``float(x)``, or the largest float of ``x``'s sign when ``x`` is finite but too large
    for one (a huge int or ``Fraction``, a long double beyond the float range)."""
    try:
        v = float(x)
    except OverflowError:
        v = math.inf if x > 0 else -math.inf
    if math.isinf(v) and x != v:
        return math.copysign(sys.float_info.max, v)
    return v


def load_scenario_arg(scenario: str | Path | Scenario) -> Scenario:
    """A built-in name, a path to a TOML file, or a :class:`Scenario`."""
    return scenario if isinstance(scenario, Scenario) else resolve(scenario)


@dataclass
class StepRecord:
    """What the last step did, per UAV (``(n_uav,)`` arrays) and for the fleet."""

    confirmed: int = 0
    information: F64 = field(default_factory=lambda: np.zeros(0))
    zone_guard: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    separation_guard: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    zone_unsafe: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    separation_unsafe: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    zone_entry: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    separation: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    requested: F64 = field(default_factory=lambda: np.zeros(0))
    applied: F64 = field(default_factory=lambda: np.zeros(0))


class SearchCore:
    """One episode's state and step function, shared by the PettingZoo and Gymnasium envs.

    Args:
        scenario: a built-in name, a path or a :class:`Scenario`.
        config: the env options.
    """

    def __init__(self, scenario: str | Path | Scenario, config: EnvConfig) -> None:
        self.scenario = load_scenario_arg(scenario)
        self.config = config
        if config.method is None:
            if config.method_overrides:
                raise MethodError(
                    "env options: method_overrides needs a method; give method= the preset "
                    "they override (e.g. method='crs-aet+')"
                )
            self.method = SENSING_ONLY
        else:
            self.method = get_method(config.method, config.method_overrides)
        self.max_steps = int(config.max_steps or self.scenario.max_steps)
        sc = self.scenario
        self.n_uavs = sc.n_uavs
        self.n_targets = sc.n_targets
        self.grid = sc.grid
        self.sampler = WindowSampler(self.grid, config.window, config.rotate)
        self.safety = SafetyLayer(
            sc, enabled=config.safety, config=self.method.with_overrides(sc.method).planner
        )
        self.max_turn = self.safety.max_turn
        self.turns = np.linspace(-self.max_turn, self.max_turn, config.n_turns)
        r = sc.uav.sensor_radius
        self.footprint_cells = max(np.pi * r * r / (self.grid.dx * self.grid.dy), 1.0)
        # the compiled kernels (the engine's, the observations'), loaded or compiled now, not in
        # the first steps
        kernels.load()
        observation_kernel()
        self.mission: Mission | None = None
        self.know: Knowledge | None = None
        self.last = StepRecord()
        self.found_all = False
        self.pending: Decision | None = None
        """A method's decision for the open step (set by MethodPolicy), used for metrics."""

    # ------------------------------------------------------------------ episode
    def reset(self, seed: int, *, record: bool = False) -> Knowledge:
        """Start an episode with ``seed`` (the seed of ``crsaet run``)."""
        # the last episode's maps are taken over: nothing reads them after a reset. The
        # episode is gone first, so a reset that fails leaves no half-wiped episode behind
        old = self.mission.beliefs if self.mission is not None else None
        self.mission = self.know = None
        mission = Mission(
            self.scenario,
            self.method,
            seed,
            record=record,
            max_steps=self.max_steps,
            reuse_maps=old,
            decides=self.config.method is not None,
        )
        del old  # so that the prediction's buffer pool may keep the memory it replaces
        mission.begin()
        # without a method nothing plans: the layer keeps its own guard (the same guard the
        # method's planner would hold, built from the same planner options)
        planner = mission.stages.planner if self.config.method is not None else None
        planner_guard = getattr(planner, "separation", None)
        self.safety.reset(
            seed, planner_guard if isinstance(planner_guard, SeparationGuard) else None
        )
        know = mission.start_step()
        if know is None:  # a scenario without any active UAV at step 0
            raise ValueError("the scenario has no active UAV at step 0")
        self.mission = mission  # the episode exists once its first step is open
        self.safety.open_step()
        self.know = know
        self.last = StepRecord()
        self.pending = None
        self.found_all = False
        return know

    @property
    def live(self) -> Mission:
        if self.mission is None:
            raise RuntimeError("reset() the environment before stepping it")
        return self.mission

    @staticmethod
    def action_values(value: Any, label: str) -> NDArray[Any]:
        """``value`` as an array of numbers (integers or floats), or an
        :class:`ActionError` that names ``label`` (an agent's action, or the fleet's).

        A boolean anywhere in it is refused (also in a list of numbers, which numpy would
        turn into integers); a real number too large for a float (a huge int or
        ``Fraction``) becomes the largest float of its sign, so that it is clamped as any
        command beyond ``max_turn``.
        """
        try:
            a = np.asarray(value)
        except (TypeError, ValueError) as err:  # ragged nesting
            raise ActionError(f"{label}: {value!r} is not an array of numbers ({err})") from None
        if a.dtype.kind == "b" or (
            not isinstance(value, np.generic | numbers.Number) and holds_bool(value)
        ):
            raise ActionError(f"{label}: {value!r} is a boolean, not a turn command")
        if a.dtype.kind == "O":  # Python objects: real numbers (Fraction, a huge int) convert
            items = list(a.flat)
            if not all(isinstance(x, numbers.Real) for x in items):
                raise ActionError(f"{label}: {value!r} holds a value that is not a number")
            a = np.array([saturated(x) for x in items], dtype=np.float64).reshape(a.shape)
        if a.dtype.kind not in "iuf":
            raise ActionError(f"{label}: {value!r} is not a number ({a.dtype} values)")
        return a

    def commands(self, actions: NDArray[Any], labels: list[str]) -> F64:
        """Turn commands [rad] from per-UAV actions (numbers, :meth:`action_values`): turn
        indices (whole numbers, also as floats), or radians clamped to ``[-max_turn,
        max_turn]``; ``labels[i]`` names the action of entry ``i`` in errors.

        Raises:
            ActionError: a value that is not finite, or (discrete) not a whole turn index in
                ``[0, n_turns)``; nothing is changed.
        """
        a = np.asarray(actions)
        if self.config.action is ActionKind.DISCRETE:
            n = self.turns.size
            ok = (a >= 0) & (a < n)
            if a.dtype.kind == "f":
                ok &= a == np.floor(a)
            if not ok.all():
                bad = int(np.flatnonzero(~ok)[0])
                raise ActionError(
                    f"{labels[bad]}: {a[bad].item()!r} is not a turn index; "
                    f"give a whole number in [0, {n - 1}] (n_turns = {n})"
                )
            return np.asarray(self.turns[a.astype(np.int64)], dtype=np.float64)
        if not np.isfinite(a).all():
            bad = int(np.flatnonzero(~np.isfinite(a))[0])
            raise ActionError(
                f"{labels[bad]}: {a[bad].item()!r} is not a finite turn command; "
                f"give radians in [{-self.max_turn:.4g}, {self.max_turn:.4g}]"
            )
        return np.minimum(np.maximum(a.astype(np.float64), -self.max_turn), self.max_turn)

    def step(self, commands: F64) -> StepOutcome:
        """Fly ``commands`` (guarded), advance the mission and open the next step."""
        m = self.live
        know = self.know
        if know is None:
            raise RuntimeError("the episode is over: reset() the environment to start another")
        active = know.active
        requested = np.where(active, commands, 0.0)
        decision = self.pending
        self.pending = None
        guarded = self.safety.apply(know, requested, None if decision is None else decision.plan)
        applied = guarded.commands
        if decision is not None:
            if not np.array_equal(decision.plan.commands[active], applied[active]):
                decision = None  # the commands are not the method's: do not book its metrics
            elif not guarded.adopted:  # the method's commands, guarded by the layer's round
                plan = replace(
                    decision.plan,
                    unsafe=guarded.zone_unsafe,
                    separation_unsafe=guarded.separation_unsafe,
                    gave_way=guarded.separation_intervened,
                )
                decision = replace(decision, plan=plan)
        out = m.advance(applied, decision, unsafe=guarded.zone_unsafe)
        if decision is None and m.metrics is not None:
            # the engine books a decision's separation flags from its plan; the layer's here
            m.metrics.separation_unsafe += int(np.count_nonzero(guarded.separation_unsafe & active))
            m.metrics.gave_way += int(np.count_nonzero(guarded.separation_intervened & active))
        self.last = self._record(out, requested, guarded, active)
        self.found_all = out.all_found
        self.know = m.start_step()
        if self.know is not None:
            self.safety.open_step()
        return out

    def _record(
        self,
        out: StepOutcome,
        requested: F64,
        guarded: GuardOutcome,
        active: NDArray[np.bool_],
    ) -> StepRecord:
        m = self.live
        sc = self.scenario
        n = self.n_uavs
        eta = sc.uav.uncertainty_decay
        info = np.zeros(n)
        sensed = out.sensed
        if sensed.cells.size:
            # after fusion, an observed cell holds eta * chi_before; the sums of the
            # observations with cells (an empty one has no segment of its own to reduce)
            m_cells = m.beliefs.unc.shape[1]
            keys = sensed.cells + np.repeat(sensed.uavs * m_cells, sensed.counts)
            some = sensed.counts > 0
            sums = np.add.reduceat(m.beliefs.unc.reshape(-1).take(keys), sensed.starts[some])
            info[sensed.uavs[some]] = sums / eta / self.footprint_cells
        zone_entry = out.entered & active
        sep = (out.closest < sc.uav.safe_distance) & active
        return StepRecord(
            confirmed=int(np.count_nonzero(out.newly_detected)),
            information=info,
            zone_guard=guarded.zone_intervened & active,
            separation_guard=guarded.separation_intervened & active,
            zone_unsafe=guarded.zone_unsafe & active,
            separation_unsafe=guarded.separation_unsafe & active,
            zone_entry=zone_entry,
            separation=sep,
            requested=requested,
            applied=guarded.commands,
        )

    # ------------------------------------------------------------------ status
    @property
    def terminated(self) -> bool:
        """Every target found (after all appearances), or no UAV left."""
        return self.found_all or not self.live.world.uav_active.any()

    @property
    def truncated(self) -> bool:
        """``max_steps`` flown without the episode terminating."""
        return self.live.step >= self.max_steps and not self.terminated

    @property
    def active(self) -> NDArray[np.bool_]:
        return self.live.world.uav_active.copy()

    def rewards(self) -> F64:
        """``(n_uav,)`` reward of each UAV for the last step: an inactive UAV's own terms are
        zero, the team's (``confirm``, ``step_cost``) apply to it as to every UAV."""
        w = self.config.reward
        r = self.last
        if r.information.size == 0:
            return np.zeros(self.n_uavs)
        out = (
            w.confirm * r.confirmed
            + w.information * r.information
            - w.guard * r.zone_guard
            - w.give_way * r.separation_guard
            - w.zone_entry * r.zone_entry
            - w.separation * r.separation
            - w.step_cost
        )
        return np.asarray(out, dtype=np.float64)

    def uav_info(self, i: int) -> dict[str, Any]:
        """The reward terms and the guards' interventions for UAV ``i`` at the last step."""
        return self.uav_infos()[i]

    def uav_infos(self) -> list[dict[str, Any]]:
        """:meth:`uav_info` of every UAV (one conversion of the arrays for the fleet).

        Keys (docs/env.md): ``step``, ``confirmed``, ``information``, ``zone_intervened``,
        ``separation_intervened``, ``guard_intervened`` (either), ``zone_unsafe``,
        ``separation_unsafe``, ``guard_unsafe`` (either), ``requested_turn``,
        ``applied_turn``, ``zone_entry``, ``separation_violation``.
        """
        r = self.last
        step = self.live.step
        if r.information.size == 0:
            return [{"step": step} for _ in range(self.n_uavs)]
        cols = zip(
            r.information.tolist(),
            r.zone_guard.tolist(),
            r.separation_guard.tolist(),
            r.zone_unsafe.tolist(),
            r.separation_unsafe.tolist(),
            r.requested.tolist(),
            r.applied.tolist(),
            r.zone_entry.tolist(),
            r.separation.tolist(),
            strict=True,
        )
        return [
            {
                "step": step,
                "confirmed": r.confirmed,
                "information": inf,
                "zone_intervened": zg,
                "separation_intervened": sg,
                "guard_intervened": zg or sg,
                "zone_unsafe": zu,
                "separation_unsafe": su,
                "guard_unsafe": zu or su,
                "requested_turn": req,
                "applied_turn": app,
                "zone_entry": z,
                "separation_violation": sep,
            }
            for inf, zg, sg, zu, su, req, app, z, sep in cols
        ]

    def result(self) -> MissionResult:
        """The mission's metrics so far (as ``crsaet run`` reports them)."""
        return self.live.result()

    # ------------------------------------------------------------------ observations
    def observations(self) -> dict[str, NDArray[np.generic]]:
        """Per-UAV arrays (leading UAV axis) of every observation key."""
        m = self.live
        know = self.know if self.know is not None else m.knowledge(m.step)
        sc = self.scenario
        own, belief, nb, mask = fleet_observations(
            know,
            m.beliefs.prob,
            m.beliefs.unc,
            self.sampler,
            sc.area.size,
            sc.uav.comm_radius,
            self.config.max_neighbours,
        )
        return {
            "own": own,
            "belief": belief,
            "neighbours": nb,
            "neighbours_mask": mask,
            "found": np.asarray(know.found, dtype=np.int8),
            "step": np.array([min(m.step, self.max_steps)], dtype=np.int64),
        }
