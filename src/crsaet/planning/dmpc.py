"""DC-RTO: Dubins-constrained trajectory optimisation inside distributed MPC (SPEC §7).

Every active UAV optimises its own heading-change horizon ``dpsi_0 .. dpsi_{P-1}`` on its
own maps (its prior ``ctx.prob[i]`` and uncertainty ``ctx.unc[i]``), with the objective of
Eq. 18 (:mod:`crsaet.planning.objective`), by particle swarm (:mod:`crsaet.planning.pso`).
Its neighbours on the communication graph enter through C2 with their predicted
trajectories: their last plans shifted by one step (the DMPC convention), flown from their
current poses. The UAV executes the first command and keeps the whole plan to warm-start
the next step. All UAVs' swarms advance together as one batch; the problems stay separate.

Hard no-fly-zone guarantee (beyond the paper; :mod:`crsaet.planning.safety`): the executed
step's path never enters a zone radius R_w. After the swarm, the first command is checked:
the step's exact path samples must clear every zone, and from the pose it reaches the UAV must still
be able to hold a full-rate loiter circle clear of every zone (so a safe future exists). If
the check fails, a fine set of admissible first commands (with the rest of the optimised
horizon) is evaluated and the best one that passes is taken; if none passes, the best one
whose step is safe; if no step is safe, the one with the largest clearance, and the UAV is
reported in ``PlanningResult.unsafe``. From a pose that passed, the loiter command itself always
passes again, so once a UAV is in a safe state it never needs the last resort.

Separation guarantee (beyond the paper, on by default; ``planner.safety.separation_guard``): the
same check, in id order, also keeps each UAV's committed plan (the executed step, then a
loiter circle) D_safe from the committed plans its neighbours broadcast
(:class:`~crsaet.planning.safety.SeparationGuard`); the fallback is to continue one's own
loiter circle.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

from crsaet.belief.knowledge import Knowledge
from crsaet.config import PlannerConfig, Scenario
from crsaet.geometry.angles import wrap
from crsaet.geometry.pose import compose
from crsaet.planning.base import GuardedPlanner
from crsaet.planning.guarding import GuardedChoice, guard_fleet, plan_delivery
from crsaet.planning.motion import PlanningMotion, StepMotion
from crsaet.planning.objective import PlanningObjective
from crsaet.planning.problem import (
    PlanningContext,
    PlanningProblem,
    PlanningResult,
    Stopwatch,
    build_problem,
)
from crsaet.planning.pso import maximise
from crsaet.planning.safety import ZoneGuard, choose_safe, default_step_model

F64 = NDArray[np.float64]


class DcRto(GuardedPlanner):
    """The DC-RTO planner (SPEC §7): per-UAV PSO over the DMPC horizon.

    Args:
        config: planner parameters (weights, horizon, PSO sizes).
        scenario: the mission (grid, fleet, zones).
        step_model: the world's step model (default: built from the scenario).
    """

    name = "dcrto"

    def __init__(
        self, config: PlannerConfig, scenario: Scenario, step_model: StepMotion | None = None
    ) -> None:
        super().__init__(config, scenario, step_model)
        self.horizon = config.horizon
        self.last = np.zeros((scenario.n_uavs, self.horizon))
        self._candidates = np.linspace(-self.max_turn, self.max_turn, config.safety.candidates)

    def reset(self) -> None:
        """Forget the previous plans (start of a new mission)."""
        self.last[:] = 0.0
        if self.separation is not None:
            self.separation.reset()

    # ------------------------------------------------------------------ helpers
    def shifted_plans(self) -> F64:
        """Every UAV's last plan shifted by one step, a straight step appended ``(n, P)``."""
        return np.concatenate([self.last[:, 1:], np.zeros((self.last.shape[0], 1))], axis=1)

    def predictions(self, poses: F64) -> F64:
        """Predicted positions ``(P + 1, n, 2)`` of every UAV from its shifted plan."""
        x, y, _ = self.motion.rollout_steps(poses, np.ascontiguousarray(self.shifted_plans().T))
        return np.stack([x, y], axis=-1)

    def problem(self, ctx: PlanningContext, uavs: NDArray[np.intp]) -> PlanningProblem:
        """Eq. 18 for the UAVs ``uavs`` at this step (their own maps, goals, neighbours)."""
        return build_problem(
            self.config,
            self.scenario,
            self.motion,
            self.loiter,
            ctx,
            uavs,
            self.horizon,
            self.predictions(ctx.knowledge.poses),
        )

    def seeds(self, poses: F64, shifted: F64, goals: F64) -> F64:
        """Warm-start particles ``(u, 3, P)``: shifted last plan, straight, turn to goal.

        The turn towards the goal picks, step by step, the admissible command whose actual
        heading change (from the step model, which may turn the other way for the largest
        commands) best matches the bearing to the goal; NaN rows (no goal) are replaced by
        uniform particles in the swarm.
        """
        u, p = shifted.shape
        out = np.empty((u, 3, p))
        out[:, 0] = shifted
        out[:, 1] = 0.0
        out[:, 2] = turn_towards(self.motion, self._candidates, poses, goals, p)
        return out

    def secure(
        self, objective: PlanningObjective, poses: F64, best: F64, value: F64
    ) -> tuple[F64, F64, NDArray[np.bool_], int]:
        """Apply the hard no-fly-zone rule alone to optimised horizons (the guarantee off).

        Args:
            objective: the step's objective (for re-ranking candidates).
            poses: ``(u, 3)``; best: ``(u, P)``; value: ``(u,)``.

        Returns:
            The horizons and values after the rule, the unsafe flags and the number of
            extra objective evaluations.
        """
        unsafe = np.zeros(poses.shape[0], dtype=bool)
        near = np.flatnonzero(self.guard.near(poses))
        if near.size == 0:
            return best, value, unsafe, 0
        clear, viab = self.guard.assess(poses[near], best[near, 0])
        bad = near[(clear < 0.0) | (viab < 0.0)]
        if bad.size == 0:
            return best, value, unsafe, 0
        cand = self._candidates
        m = cand.size
        x = np.repeat(best[bad, None, :], m, axis=1)
        x[:, :, 0] = cand
        vals = objective(x, rows=bad)
        rep = np.repeat(poses[bad], m, axis=0)
        clear, viab = self.guard.assess(rep, np.tile(cand, bad.size))
        pick, flag = choose_safe(vals, clear.reshape(bad.size, m), viab.reshape(bad.size, m))
        best = best.copy()
        value = value.copy()
        best[bad] = x[np.arange(bad.size), pick]
        value[bad] = vals[np.arange(bad.size), pick]
        unsafe[bad] = flag
        return best, value, unsafe, int(vals.size)

    def separate(
        self,
        objective: PlanningObjective,
        know: Knowledge,
        act: NDArray[np.intp],
        best: F64,
        value: F64,
        rng: np.random.Generator,
    ) -> tuple[F64, F64, GuardedChoice]:
        """Apply both rules, the separation guarantee included, in id order.

        A UAV whose optimised first command fails keeps the rest of its horizon and takes
        the best of the candidate first commands that pass (values re-ranked with the
        objective), else its fallback (see :class:`~crsaet.planning.safety.SeparationGuard`).
        """
        assert self.separation is not None
        delivered = plan_delivery(self.scenario, know.n_uavs, rng)
        rnd = self.separation.begin(know.poses, know.active, know.neighbours, delivered, self.guard)
        cand = self._candidates

        def values_of(r: int, cmds: F64) -> F64:
            x = np.repeat(best[r : r + 1, None, :], cmds.size, axis=1)
            x[:, :, 0] = cmds
            return np.asarray(objective(x, rows=np.array([r]))[0])

        choice = guard_fleet(rnd, self.guard, act, best[:, 0], value, cand, values_of)
        best = best.copy()
        best[:, 0] = choice.commands
        return best, choice.values, choice

    # ------------------------------------------------------------------ protocol
    def plan(self, ctx: PlanningContext, rng: np.random.Generator) -> PlanningResult:
        """This step's commands: every active UAV's optimised first heading change."""
        clock = Stopwatch()
        know = ctx.knowledge
        n = know.n_uavs
        cfg = self.config
        commands = np.zeros(n)
        horizon = np.zeros((n, self.horizon))
        value = np.full(n, np.nan)
        unsafe = np.zeros(n, dtype=bool)
        act = np.flatnonzero(know.active)
        if act.size == 0:
            self.last[:] = 0.0
            return PlanningResult(commands, horizon, value, unsafe=unsafe)
        shifted = self.shifted_plans()
        objective = PlanningObjective(self.problem(ctx, act))
        clock.lap("problem")
        res = maximise(
            objective,
            n_uav=act.size,
            dim=self.horizon,
            bound=self.max_turn,
            rng=rng,
            particles=cfg.pso.particles,
            iterations=cfg.pso.iterations,
            inertia=cfg.pso.inertia,
            cognitive=cfg.pso.cognitive,
            social=cfg.pso.social,
            velocity_clamp=cfg.pso.velocity_clamp,
            seeds=self.seeds(know.poses[act], shifted[act], ctx.assignment.goal[act]),
        )
        clock.lap("solve")
        sep_unsafe = np.zeros(n, dtype=bool)
        gave_way = np.zeros(n, dtype=bool)
        if self.separation is None:
            best, val, flags, extra = self.secure(objective, know.poses[act], res.best, res.value)
        else:
            best, val, choice = self.separate(objective, know, act, res.best, res.value, rng)
            flags, extra = choice.zone_unsafe, choice.evaluations
            sep_unsafe[act] = choice.separation_unsafe
            gave_way[act] = choice.gave_way
        horizon[act] = best
        commands[act] = best[:, 0]
        value[act] = val
        unsafe[act] = flags
        self.last[:] = 0.0
        self.last[act] = best
        clock.lap("guard")
        return PlanningResult(
            commands,
            horizon,
            value,
            terms_of=functools.partial(objective.chosen, best.copy()),
            evaluations=res.evaluations + extra,
            timings=clock.laps,
            unsafe=unsafe,
            separation_unsafe=sep_unsafe,
            gave_way=gave_way,
        )


def turn_towards(
    motion: PlanningMotion, candidates: F64, poses: F64, goals: F64, horizon: int
) -> F64:
    """Heading-change sequences ``(u, P)`` that steer each UAV towards its goal.

    Each step takes the candidate whose actual heading change best matches the bearing to
    the goal from the predicted pose. Rows without a goal (NaN) are NaN.
    """
    dx, dy, dh = motion.local(candidates)
    u = poses.shape[0]
    out = np.full((u, horizon), np.nan)
    has = ~np.isnan(goals).any(axis=1)
    if not has.any():
        return out
    x, y, psi = poses[has, 0].copy(), poses[has, 1].copy(), poses[has, 2].copy()
    gx, gy = goals[has, 0], goals[has, 1]
    seq = np.empty((int(has.sum()), horizon))
    for q in range(horizon):
        bearing = np.arctan2(gy - y, gx - x)
        err = np.abs(wrap(bearing[:, None] - psi[:, None] - dh[None, :]))
        k = np.argmin(err, axis=1)
        seq[:, q] = candidates[k]
        x, y = compose(x, y, np.cos(psi), np.sin(psi), dx[k], dy[k])
        psi = psi + dh[k]
    out[has] = seq
    return out


__all__ = [
    "DcRto",
    "ZoneGuard",
    "choose_safe",
    "default_step_model",
    "turn_towards",
]
