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
reported in ``Plan.unsafe``. From a pose that passed, the loiter command itself always
passes again, so once a UAV is in a safe state it never needs the last resort.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crsaet.config import PlannerConfig, Scenario
from crsaet.geometry.angles import wrap
from crsaet.planning.base import Plan, PlanningContext
from crsaet.planning.objective import (
    Loiter,
    PlanningMotion,
    PlanningObjective,
    StepMotion,
    Weights,
)
from crsaet.planning.pso import maximise
from crsaet.planning.safety import (
    GuardedPlanner,
    ZoneGuard,
    choose_safe,
    default_step_model,
    separation_clearance,
)
from crsaet.sim.knowledge import Knowledge
from crsaet.world.zones import zone_arrays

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
        self._candidates = np.linspace(-self.max_turn, self.max_turn, config.safety_candidates)

    def reset(self) -> None:
        """Forget the previous plans (start of a new mission)."""
        self.last[:] = 0.0

    # ------------------------------------------------------------------ helpers
    def shifted_plans(self) -> F64:
        """Every UAV's last plan shifted by one step, a straight step appended ``(n, P)``."""
        return np.concatenate([self.last[:, 1:], np.zeros((self.last.shape[0], 1))], axis=1)

    def predictions(self, poses: F64) -> F64:
        """Predicted positions ``(P + 1, n, 2)`` of every UAV from its shifted plan."""
        x, y, _ = self.motion.rollout_steps(poses, np.ascontiguousarray(self.shifted_plans().T))
        return np.stack([x, y], axis=-1)

    def objective(self, ctx: PlanningContext, uavs: NDArray[np.intp]) -> PlanningObjective:
        """Eq. 18 for the UAVs ``uavs`` at this step (their own maps, goals, neighbours)."""
        return build_objective(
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

    def neighbour_paths(self, know: Knowledge, act: NDArray[np.intp]) -> F64:
        """Predicted step positions ``(u, n, S + 1, 2)`` of each planning UAV's neighbours.

        Neighbours fly their shifted last plan; their positions over the step are linearly
        interpolated between the predicted start and end (NaN for non-neighbours).
        """
        pred = self.predictions(know.poses)  # (P + 1, n, 2)
        t = np.linspace(0.0, 1.0, self.config.safety_samples + 1)[:, None]
        steps = pred[0][:, None, :] + t * (pred[1] - pred[0])[:, None, :]  # (n, S + 1, 2)
        mask = know.neighbours[act]  # (u, n)
        return np.where(mask[:, :, None, None], steps[None], np.nan)

    def secure(
        self,
        objective: PlanningObjective,
        poses: F64,
        best: F64,
        value: F64,
        others: F64 | None = None,
    ) -> tuple[F64, F64, NDArray[np.bool_], int]:
        """Apply the hard no-fly-zone rule to optimised horizons (see module docstring).

        Args:
            objective: the step's objective (for re-ranking candidates).
            poses: ``(u, 3)``; best: ``(u, P)``; value: ``(u,)``.

        Returns:
            The horizons and values after the rule, the unsafe flags and the number of
            extra objective evaluations.
        """
        unsafe = np.zeros(poses.shape[0], dtype=bool)
        samples = self.config.safety_samples
        dsafe = self.scenario.uav.safe_distance
        near = np.flatnonzero(self.guard.near(poses))
        flagged = np.zeros(poses.shape[0], dtype=bool)
        if near.size:
            clear, viab = self.guard.assess(poses[near], best[near, 0])
            flagged[near] = (clear < 0.0) | (viab < 0.0)
        if others is not None:
            path = np.asarray(self.model.paths(poses, best[:, 0], samples))[:, :, :2]
            flagged |= separation_clearance(path, others, dsafe) < 0.0
        bad = np.flatnonzero(flagged)
        if bad.size == 0:
            return best, value, unsafe, 0
        cand = self._candidates
        m = cand.size
        x = np.repeat(best[bad, None, :], m, axis=1)
        x[:, :, 0] = cand
        vals = objective(x, rows=bad)
        rep = np.repeat(poses[bad], m, axis=0)
        clear, viab = self.guard.assess(rep, np.tile(cand, bad.size))
        clear, viab = clear.reshape(bad.size, m), viab.reshape(bad.size, m)
        pick, flag = choose_safe(vals, clear, viab)
        if others is not None:
            path = np.asarray(self.model.paths(rep, np.tile(cand, bad.size), samples))[:, :, :2]
            sep = separation_clearance(path, np.repeat(others[bad], m, axis=0), dsafe)
            good = (clear >= 0.0) & (viab >= 0.0) & (sep.reshape(bad.size, m) >= 0.0)
            by_value = np.argmax(np.where(good, vals, -np.inf), axis=1)
            pick = np.where(good.any(axis=1), by_value, pick)
        best = best.copy()
        value = value.copy()
        best[bad] = x[np.arange(bad.size), pick]
        value[bad] = vals[np.arange(bad.size), pick]
        unsafe[bad] = flag
        return best, value, unsafe, int(vals.size)

    # ------------------------------------------------------------------ protocol
    def plan(self, ctx: PlanningContext, rng: np.random.Generator) -> Plan:
        """This step's commands: every active UAV's optimised first heading change."""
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
            return Plan(commands, horizon, value, 0, unsafe)
        shifted = self.shifted_plans()
        objective = self.objective(ctx, act)
        res = maximise(
            objective,
            n_uav=act.size,
            dim=self.horizon,
            bound=self.max_turn,
            rng=rng,
            particles=cfg.particles,
            iterations=cfg.iterations,
            inertia=cfg.inertia,
            cognitive=cfg.cognitive,
            social=cfg.social,
            velocity_clamp=cfg.velocity_clamp,
            seeds=self.seeds(know.poses[act], shifted[act], ctx.assignment.goal[act]),
        )
        others = self.neighbour_paths(know, act) if cfg.hard_separation else None
        best, val, flags, extra = self.secure(
            objective, know.poses[act], res.best, res.value, others
        )
        horizon[act] = best
        commands[act] = best[:, 0]
        value[act] = val
        unsafe[act] = flags
        self.last[:] = 0.0
        self.last[act] = best
        return Plan(commands, horizon, value, res.evaluations + extra, unsafe)


def build_objective(
    config: PlannerConfig,
    scenario: Scenario,
    motion: PlanningMotion,
    loiter: Loiter,
    ctx: PlanningContext,
    uavs: NDArray[np.intp],
    horizon: int,
    others: F64,
) -> PlanningObjective:
    """Eq. 18 for the planning UAVs ``uavs`` at this step.

    Args:
        config: weights and C2 parameters.
        scenario: grid, fleet and zones.
        motion: whole-horizon motion model; loiter: the fleet's loiter circles.
        ctx: this step's planning context (each UAV's own maps and goal).
        uavs: ``(u,)`` indices of the planning UAVs.
        horizon: P.
        others: ``(>= P + 1, n, 2)`` predicted positions of every UAV (row 0: now).
    """
    know = ctx.knowledge
    n = know.n_uavs
    pairs = know.neighbours[uavs] & know.active[None, :]
    pairs &= np.arange(n)[None, :] != uavs[:, None]
    centers, _, cost_radius = zone_arrays(scenario.no_fly_zones)
    return PlanningObjective(
        motion=motion,
        grid=scenario.grid,
        size=scenario.area.size,
        weights=Weights(
            config.w1, config.w2, config.w3, config.w4, config.w5, config.w_border, config.w_assign
        ),
        poses=know.poses[uavs],
        prob=ctx.prob[uavs],
        unc=ctx.unc[uavs],
        confirm_threshold=scenario.uav.confirm_threshold,
        sensor_radius=scenario.uav.sensor_radius,
        horizon=horizon,
        goals=ctx.assignment.goal[uavs],
        others=others[: horizon + 1],
        pairs=pairs,
        safe_distance=scenario.uav.safe_distance,
        repulsion_gain=config.repulsion_gain,
        repulsion_decay=config.repulsion_decay,
        repulsion_sector=config.repulsion_sector,
        zone_centers=centers,
        zone_cost_radius=cost_radius,
        loiter=loiter,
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
        c, s = np.cos(psi), np.sin(psi)
        x = x + c * dx[k] - s * dy[k]
        y = y + s * dx[k] + c * dy[k]
        psi = psi + dh[k]
    out[has] = seq
    return out


__all__ = [
    "DcRto",
    "ZoneGuard",
    "build_objective",
    "choose_safe",
    "default_step_model",
    "turn_towards",
]
