"""Greedy one-step planner (a reference, SPEC §7): the best admissible heading change now.

Each active UAV compares a fixed set of heading changes evenly spread over
``[-dpsi_max, dpsi_max]`` (``planner.greedy.candidates``, 15 by default) and takes the
one maximising the one-step version of Eq. 18: the same objective functions as DC-RTO
(:mod:`crsaet.planning.objective`) with a horizon of one step, so mostly
``w1 J_T + w2 J_F`` of the footprint it will observe next, minus the turn, collision,
no-fly-zone and border costs, plus progress towards an assigned goal. Neighbours are
predicted to fly straight. The no-fly-zone hard check of :class:`~crsaet.planning.safety.ZoneGuard`
and the border cost's terminal loiter condition (which lets a one-step planner stay inside
the area) are the same as DC-RTO's, and so is the separation guarantee
(:class:`~crsaet.planning.safety.SeparationGuard`), applied to the 15 candidates.
"""

from __future__ import annotations

import functools

import numpy as np

from crsaet.config import PlannerConfig, Scenario
from crsaet.planning.base import GuardedPlanner
from crsaet.planning.guarding import guard_fleet, plan_delivery
from crsaet.planning.motion import StepMotion
from crsaet.planning.objective import PlanningObjective
from crsaet.planning.problem import PlanningContext, PlanningResult, Stopwatch, build_problem
from crsaet.planning.safety import choose_safe


class Greedy(GuardedPlanner):
    """One-step greedy planner on each UAV's own map.

    Args:
        config: planner parameters (``greedy.candidates``, ``safety.samples``).
        scenario: the mission.
        step_model: the world's step model (default: built from the scenario).
    """

    name = "greedy"

    def __init__(
        self, config: PlannerConfig, scenario: Scenario, step_model: StepMotion | None = None
    ) -> None:
        super().__init__(config, scenario, step_model)
        self.candidates = np.linspace(-self.max_turn, self.max_turn, config.greedy.candidates)

    def plan(self, ctx: PlanningContext, rng: np.random.Generator) -> PlanningResult:
        """This step's commands (``rng`` draws only lost plan messages, with message loss)."""
        clock = Stopwatch()
        know = ctx.knowledge
        n = know.n_uavs
        commands = np.zeros(n)
        value = np.full(n, np.nan)
        unsafe = np.zeros(n, dtype=bool)
        sep_unsafe = np.zeros(n, dtype=bool)
        gave_way = np.zeros(n, dtype=bool)
        act = np.flatnonzero(know.active)
        if act.size == 0:
            return PlanningResult(commands, commands[:, None].copy(), value, unsafe=unsafe)
        x, y, _ = self.motion.rollout_steps(know.poses, np.zeros((1, n)))
        others = np.stack([x, y], axis=-1)  # neighbours fly straight
        problem = build_problem(
            self.config, self.scenario, self.motion, self.loiter, ctx, act, 1, others
        )
        objective = PlanningObjective(problem)
        clock.lap("problem")
        u, m = act.size, self.candidates.size
        cand = np.broadcast_to(self.candidates, (u, m))
        vals = objective(np.ascontiguousarray(cand)[:, :, None])
        pick = np.argmax(vals, axis=1)
        clock.lap("solve")
        if self.separation is not None:
            delivered = plan_delivery(self.scenario, n, rng)
            rnd = self.separation.begin(
                know.poses, know.active, know.neighbours, delivered, self.guard
            )
            choice = guard_fleet(
                rnd,
                self.guard,
                act,
                self.candidates[pick],
                vals[np.arange(u), pick],
                self.candidates,
                lambda r, _c: vals[r],
            )
            commands[act] = choice.commands
            value[act] = choice.values
            unsafe[act] = choice.zone_unsafe
            sep_unsafe[act] = choice.separation_unsafe
            gave_way[act] = choice.gave_way
        else:
            zone_flags = np.zeros(u, dtype=bool)
            near = np.flatnonzero(self.guard.near(know.poses[act]))
            if near.size:
                clear, viab = self.guard.assess(
                    np.repeat(know.poses[act][near], m, axis=0),
                    np.tile(self.candidates, near.size),
                )
                pick[near], zone_flags[near] = choose_safe(
                    vals[near], clear.reshape(near.size, m), viab.reshape(near.size, m)
                )
            commands[act] = self.candidates[pick]
            value[act] = vals[np.arange(u), pick]
            unsafe[act] = zone_flags
        clock.lap("guard")
        return PlanningResult(
            commands,
            commands[:, None].copy(),
            value,
            terms_of=functools.partial(objective.chosen, commands[act][:, None]),
            evaluations=int(vals.size),
            timings=clock.laps,
            unsafe=unsafe,
            separation_unsafe=sep_unsafe,
            gave_way=gave_way,
        )
