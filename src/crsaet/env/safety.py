"""Safety in the loop: every command an agent gives passes the planners' two guards.

The environments apply the rules of :mod:`crsaet.planning.safety`, through its functions:

- the **no-fly-zone rule**: a command whose executed step could enter a zone's radius R_w,
  or would leave the UAV without a loiter circle clear of every zone, is not flown;
- the **separation guarantee**: every active UAV holds a committed plan (this step, then a
  full-rate loiter circle) kept D_safe from its neighbours' committed plans; UAVs decide in
  id order (lower id has right of way) against the plans their neighbours broadcast over
  the communication graph, a plan is replaced only when every neighbour that may need it
  received it, and the fallback (continue one's own circle) always passes.

Each step opens a :class:`~crsaet.planning.safety.SeparationRound` with the true poses, the
active mask and the communication graph of the open step, and
:func:`~crsaet.planning.guarding.guard_fleet` takes each agent's command as the preferred one,
the value of a candidate being its closeness to that command (``-|candidate - command|``,
as :func:`~crsaet.planning.safety.guard_commands` ranks them). A command replaced by the
zone rule, or by the separation guarantee (the UAV gave way), is an intervention; a UAV
left without a proven plan is flagged unsafe.

One committed state. When the env runs a method whose planner holds a separation guard
(every preset), the layer uses that very :class:`~crsaet.planning.safety.SeparationGuard`:
its committed circles are the fleet's, whoever chose the commands. Without a method nothing
plans, and the layer holds its own guard (built from the same planner options). A method's decision
(:class:`~crsaet.env.policies.MethodPolicy`) has already been through both rules, with the
planner's plan-message losses drawn from the planner's stream; when the agents' commands
are exactly that decision's, the layer lets them through and the planner's commitments
stand, so the mission is the one ``crsaet run`` flies. Any other commands are guarded from
the commitments of the step before (the layer restores them, undoing a decision that was
not flown), with plan-message losses drawn from the layer's own stream: the child of the
episode seed after the mission's streams, so the mission's streams are never touched.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.knowledge import Knowledge
from crsaet.config import PlannerConfig, Scenario
from crsaet.planning.guarding import guard_fleet, plan_delivery
from crsaet.planning.problem import PlanningResult
from crsaet.planning.safety import Kinematics
from crsaet.planning.separation import SeparationGuard
from crsaet.sim.streams import STREAMS, child_stream

F64 = NDArray[np.float64]
Flags = NDArray[np.bool_]


def layer_stream(seed: int) -> np.random.Generator:
    """The layer's generator for an episode: the next child of the mission's seed sequence.

    ``SeedSequence(seed).spawn`` gives the mission its streams (``crsaet.sim.streams``); the
    child after them is independent of every one.
    """
    return child_stream(seed, len(STREAMS))  # ``SeedSequence(seed).spawn(len(STREAMS) + 1)[-1]``


@dataclass(frozen=True)
class GuardOutcome:
    """The commands the UAVs fly and what the guards did (``(n_uav,)`` arrays).

    Attributes:
        commands: heading changes [rad] to fly.
        zone_intervened: the zone rule replaced the agent's command.
        separation_intervened: the separation guarantee replaced a command the zone rule
            let through (the UAV gave way, or its new plan could not be delivered).
        zone_unsafe: no command kept the zone rule (the largest clearance was taken).
        separation_unsafe: no plan proven clear of the neighbours', or one they do not
            know was flown (the guarantee's assumptions were broken; docs/planning.md).
        adopted: the commands were the method's own decision, passed unchanged.
    """

    commands: F64
    zone_intervened: Flags
    separation_intervened: Flags
    zone_unsafe: Flags
    separation_unsafe: Flags
    adopted: bool = False

    @property
    def intervened(self) -> Flags:
        """Either guard replaced the command."""
        return np.asarray(self.zone_intervened | self.separation_intervened)

    @property
    def unsafe(self) -> Flags:
        """Either guard found no safe command."""
        return np.asarray(self.zone_unsafe | self.separation_unsafe)


class SafetyLayer:
    """Both guards applied to the agents' commands.

    Args:
        scenario: zones and fleet.
        enabled: False lets every command through (interventions are then never reported;
            zone entries and close approaches are still measured).
        config: planner parameters naming the guards' path samples and candidate commands
            (default: the planners' defaults).

    Call :meth:`reset` at the start of an episode and :meth:`open_step` when a step opens
    (before any method decides), then :meth:`apply` once per step.
    """

    def __init__(
        self, scenario: Scenario, *, enabled: bool = True, config: PlannerConfig | None = None
    ) -> None:
        cfg = config or PlannerConfig()
        kin = Kinematics.build(scenario, cfg.safety.samples)
        self.scenario = scenario
        self.guard = kin.guard
        self.max_turn = kin.max_turn
        """The largest command [rad] the step model flies (the action bound)."""
        self.candidates = np.linspace(-self.max_turn, self.max_turn, cfg.safety.candidates)
        self.enabled = bool(enabled)
        self.own = SeparationGuard(scenario, kin.model, kin.loiter, cfg.safety.samples)
        """The layer's separation guard, used when the planner holds none."""
        self.separation = self.own
        """The separation guard whose committed plans the fleet flies."""
        self.rng = layer_stream(0)
        self._before: NDArray[np.intp] | None = None

    def reset(self, seed: int, planner_guard: SeparationGuard | None = None) -> None:
        """Start an episode of mission seed ``seed``.

        Args:
            seed: the episode's mission seed (the layer's stream derives from it).
            planner_guard: the mission planner's separation guard, shared when given.
        """
        self.own.reset()
        self.separation = planner_guard if planner_guard is not None else self.own
        self.rng = layer_stream(seed)
        self._before = None

    @property
    def shared(self) -> bool:
        """The layer uses the planner's separation guard."""
        return self.separation is not self.own

    def open_step(self) -> None:
        """Remember the committed plans as the step opens (before any method decides)."""
        d = self.separation.direction
        self._before = None if d is None else d.copy()

    def adopts(self, plan: PlanningResult | None, active: Flags, commands: F64) -> bool:
        """The commands are ``plan``'s and its planner's commitments stand for the fleet."""
        if plan is None or not np.array_equal(plan.commands[active], commands[active]):
            return False
        return not self.enabled or self.shared

    def apply(
        self, know: Knowledge, commands: F64, plan: PlanningResult | None = None
    ) -> GuardOutcome:
        """Guard ``commands`` ``(n,)`` [rad] for the open step ``know``.

        Args:
            know: the open step's poses, active mask and communication graph.
            commands: the agents' heading changes (clamped to ``max_turn``).
            plan: the method's plan for this step, when a method decided.
        """
        active = know.active
        out = np.minimum(np.maximum(commands, -self.max_turn), self.max_turn)
        n = out.size

        def off() -> Flags:
            return np.zeros(n, dtype=bool)

        if self.adopts(plan, active, out):
            assert plan is not None
            zu = off() if plan.unsafe is None else plan.unsafe & active
            su = off() if plan.separation_unsafe is None else plan.separation_unsafe & active
            return GuardOutcome(out, off(), off(), zu, su, adopted=True)
        act = np.flatnonzero(active)
        if not self.enabled or act.size == 0:
            return GuardOutcome(out, off(), off(), off(), off())
        sep = self.separation
        sep.direction = None if self._before is None else self._before.copy()
        delivered = plan_delivery(self.scenario, n, self.rng)
        rnd = sep.begin(know.poses, active, know.neighbours, delivered, self.guard)
        desired = out[act]
        choice = guard_fleet(
            rnd,
            self.guard,
            act,
            desired,
            np.zeros(act.size),
            self.candidates,
            lambda r, c: -np.abs(c - desired[r]),
        )
        # a replacement is a command other than the agent's: where no candidate passes,
        # the last resort may be the agent's own command (flagged unsafe, not replaced)
        replaced = (choice.candidate >= 0) & (choice.commands != desired)
        zone_iv, sep_iv, zu, su = off(), off(), off(), off()
        out[act] = choice.commands
        zone_iv[act] = replaced & ~choice.gave_way
        sep_iv[act] = choice.gave_way  # a replacement too (guard_fleet's definition)
        zu[act] = choice.zone_unsafe
        su[act] = choice.separation_unsafe
        return GuardOutcome(out, zone_iv, sep_iv, zu, su)
