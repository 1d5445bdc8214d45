"""The separation guarantee shared by every planner (beyond the paper, docs/planning.md).

Every UAV's committed plan (this step, then a loiter circle) stays D_safe from its
neighbours' committed plans; lower UAV ids have right of way; the no-fly-zone rule of
:mod:`crsaet.planning.safety` comes first. :class:`SeparationGuard` checks plans,
:class:`SeparationRound` runs one step's round over the fleet and
:func:`crsaet.planning.guarding.guard_fleet` applies it to a planner's candidates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crsaet.config import Scenario
from crsaet.geometry.compiled import writable
from crsaet.geometry.loiter import SEPARATION_MARGIN, start_circles
from crsaet.planning.motion import Loiter, StepMotion
from crsaet.planning.round_kernels import (
    margins_kernel,
    opening_kernels,
    paths_kernel,
    round_kernel,
)
from crsaet.planning.safety import ZoneGuard, choose_safe

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class Decision:
    """One UAV's guarded choice.

    Attributes:
        index: the chosen entry of the candidate commands.
        direction: the loiter circle committed after the step (index into
            ``Loiter.commands``: 0 left, 1 right).
        zone_unsafe: no candidate kept the no-fly-zone rule (its last resort was taken).
        separation_unsafe: the chosen plan is not proven clear of the neighbours' plans,
            or they do not know it (a UAV whose plan message is lost and whose held plan
            fails flies another); only when the guarantee's assumptions were broken, see
            docs/planning.md.
    """

    index: int
    direction: int
    zone_unsafe: bool = False
    separation_unsafe: bool = False


class SeparationGuard:
    """The separation guarantee shared by every planner (beyond the paper).

    Every active UAV holds a **committed plan**: the step it flies now, then the full-rate
    loiter circle from the pose that step reaches, forever. The guard keeps, for every pair
    of active UAVs, their committed plans at least ``D_safe`` apart at equal times:

    - the two steps are compared at equal arc lengths (equal times: one speed), on
      ``samples + 1`` exact samples; between samples the relative position leaves its chord
      by at most twice the sagitta ``s^2 / (8 R_min)``, which is subtracted;
    - the two circles (from the end of the step on) are compared as discs: centre distance
      minus twice the loiter radius, which holds at every time whatever the phases.

    Priority: UAVs decide in id order (lower id has right of way). UAV i checks its
    candidate plan against the plans that UAVs with a lower id committed this step and
    against the committed plans of the UAVs with a higher id from the last step (their
    *fallback*: continue their loiter circle). The fallback of UAV i itself (continue its
    own circle) always passes: its circle is unchanged, every lower id checked against it,
    and every higher id's last plan was checked against it when that one committed. So once
    the fleet holds separated plans it keeps them, with the zone rule of :class:`ZoneGuard`
    on the same plan (zones first: a candidate must pass the zone rule to be considered).

    Message loss: UAV i replaces its committed plan only when every active neighbour within
    ``notify_range`` received the new one (``delivered[i, j]``); otherwise it flies its
    fallback, which everyone holds.

    Args:
        scenario: fleet parameters (D_safe, R_comm, step distance).
        model: the world's step model; loiter: the fleet's loiter circles.
        samples: path pieces per step in the step-against-step check.
        kernels: the plan margins (:func:`margins_kernel`) and step paths compiled (the
            default) or by numpy (:func:`segment_origin_distance`): the same values.
    """

    def __init__(
        self,
        scenario: Scenario,
        model: StepMotion,
        loiter: Loiter,
        samples: int,
        *,
        kernels: bool = True,
    ) -> None:
        self._margins = margins_kernel() if kernels else None
        self.model = model
        self.loiter = loiter
        self.samples = int(samples)
        self.distance = float(scenario.uav.safe_distance) + SEPARATION_MARGIN
        d = float(scenario.step_distance)
        piece = d / self.samples
        self.sagitta = piece * piece / (8.0 * scenario.uav.min_turn_radius)
        self.circle = float(loiter.radius) + SEPARATION_MARGIN
        self.step_offset = 2.0 * self.sagitta + self.distance
        """[m] what a step-against-step sample distance must exceed (D_safe, two sagittas)."""
        offset = float(np.max(np.hypot(*loiter.centers.T)))
        self.reach = d + offset + self.circle
        """Every point of a committed plan lies within this distance [m] of its UAV."""
        self.conflict_range = 2.0 * self.reach + self.distance
        """UAVs further apart [m] cannot have conflicting plans."""
        self.notify_range = self.conflict_range + 2.0 * d
        """A new plan must reach every UAV this close [m]: those that may conflict next step."""
        self.comm_radius = float(scenario.uav.comm_radius)
        self.direction: NDArray[np.intp] | None = None
        self._start: tuple[object, NDArray[np.intp]] | None = None
        """The last start poses, active mask and zone clearances, and their first circles."""

    @property
    def assumption_holds(self) -> bool:
        """R_comm covers the notify range (closing speed x one step included)."""
        return self.comm_radius >= self.notify_range

    def reset(self) -> None:
        """Forget the committed plans (start of a new mission)."""
        self.direction = None

    def begin(
        self,
        poses: F64,
        active: NDArray[np.bool_],
        neighbours: NDArray[np.bool_],
        delivered: NDArray[np.bool_] | None = None,
        zone: ZoneGuard | None = None,
    ) -> SeparationRound:
        """Open this step's decisions (every UAV starts on its fallback).

        Args:
            poses: ``(n, 3)``; active: ``(n,)``; neighbours: ``(n, n)`` the communication
                graph (a UAV knows only its neighbours' plans).
            delivered: ``(n, n)`` ``[i, j]``: UAV i's plan message of this step reached j
                (default: all).
            zone: the zone rule, for the first committed circles.
        """
        n = poses.shape[0]
        if self.direction is None or self.direction.shape[0] != n:
            zc = None if zone is None else zone.circle_clearance(poses)
            # the same start poses (an env's every reset): the circles found last time
            zone_bytes = None if zc is None else zc.tobytes()
            key = (poses.shape, poses.tobytes(), active.tobytes(), zone_bytes)
            if self._start is None or self._start[0] != key:
                found = initial_directions(
                    self.loiter, poses, active, self.circle, self.distance, zc
                )
                self._start = (key, found)
            self.direction = self._start[1].copy()
        return SeparationRound(self, poses, active, neighbours, delivered)

    def paths(self, poses: F64, commands: F64) -> tuple[F64, F64]:
        """Step samples ``(k, S + 1, 2)`` and loiter centres ``(2, k, 2)`` after the step."""
        kernel = paths_kernel() if self._margins is not None else None
        if kernel is not None and poses.shape == (commands.size, 3):  # compiled, the same
            plans, step_table, table = kernel
            pieces, node, slope = self.model.path_lookup(self.samples)
            path = np.empty((commands.size, self.samples + 1, 3))
            centres = np.empty((2, commands.size, 2))
            a = writable(np.asarray(commands, dtype=np.float64))
            q = writable(np.asarray(poses, dtype=np.float64))
            loiter = self.loiter.centers
            if plans(a, *pieces, q, node, slope, loiter, path, centres, step_table, table):
                return path[:, :, :2], centres
        path = self.model.paths(poses, commands, self.samples, kernel=self._margins is not None)
        end = path[:, -1, :]
        cx, cy = self.loiter.world_centers(end[:, 0], end[:, 1], end[:, 2])
        return path[:, :, :2], np.stack([cx, cy], axis=-1)


def initial_directions(
    loiter: Loiter,
    poses: F64,
    active: NDArray[np.bool_],
    circle: float,
    distance: float,
    zone_clearance: F64 | None = None,
) -> NDArray[np.intp]:
    """The first committed circles, in id order.

    Each UAV takes the circle from its start pose with the larger margin: the smaller of its
    separation margin to the circles already taken (centre distance minus twice ``circle``
    minus ``distance``) and its zone clearance ``(2, n)`` (ties: left): the directions of
    :func:`crsaet.geometry.loiter.start_circles`, which scenario validation checks.
    """
    return start_circles(loiter, poses, active, circle, distance, zone_clearance).direction


def segment_origin_distance(a: F64, b: F64) -> F64:
    """Distance [m] from the origin to the segments ``a -> b`` (``(..., 2)`` each)."""
    u = b - a
    uu = np.einsum("...k,...k->...", u, u)
    t = -np.einsum("...k,...k->...", a, u) / np.where(uu > 0.0, uu, 1.0)
    t = np.clip(t, 0.0, 1.0)
    p = a + t[..., None] * u
    return np.asarray(np.sqrt(np.add.reduce(p * p, axis=-1)))  # np.linalg.norm's computation


class SeparationRound:
    """One step's decisions under :class:`SeparationGuard` (UAVs decide in id order)."""

    def __init__(
        self,
        guard: SeparationGuard,
        poses: F64,
        active: NDArray[np.bool_],
        neighbours: NDArray[np.bool_],
        delivered: NDArray[np.bool_] | None,
    ) -> None:
        assert guard.direction is not None
        self.guard = guard
        self.poses = poses
        self.active = active
        n = poses.shape[0]
        if guard._margins is not None:  # compiled, the same graphs
            self.near, self.notify = np.empty((n, n), bool), np.empty((n, n), bool)
            opening_kernels()[0](
                np.ascontiguousarray(poses, dtype=np.float64), np.ascontiguousarray(active),
                np.ascontiguousarray(neighbours), guard.conflict_range, guard.notify_range,
                self.near, self.notify,
            )  # fmt: skip
        else:
            r = poses[:, None, :2] - poses[None, :, :2]
            dist = np.sqrt(np.add.reduce(r * r, axis=-1))  # np.linalg.norm's computation
            pair = neighbours & active[:, None] & active[None, :] & ~np.eye(n, dtype=bool)
            self.near = pair & (dist <= guard.conflict_range)
            self.notify = pair & (dist <= guard.notify_range)
        self.delivered = np.ones((n, n), dtype=bool) if delivered is None else delivered
        self._all_delivered = delivered is None
        # Every UAV starts on its fallback: continue its committed circle. The fallback
        # plans are sampled on first use (with the primed commands when :meth:`prime` comes
        # first): :attr:`step` ``(n, S + 1, 2)`` and :attr:`centre` ``(n, 2)``.
        self._fallback_direction = guard.direction.copy()
        self._step: F64 | None = None
        self._centre: F64 | None = None
        self._tried: tuple[int, F64, F64, F64] | None = None
        """The last candidates :meth:`margins` sampled: UAV, commands, paths, centres."""
        self._primed: dict[int, tuple[float, F64, F64]] = {}
        """Per UAV, a single command's paths sampled ahead by :meth:`prime`."""
        self._to_prime: tuple[NDArray[np.intp], F64] | None = None
        """The commands :meth:`prime` was given, until their plans are first needed."""
        self._primed_rows: tuple[F64, F64] | None = None
        """The primed batch: paths ``(u, S + 1, 2)`` and centres ``(2, u, 2)``."""
        self._zone_rows: tuple[F64, F64] | None = None
        """The zone rule's step ``(u,)`` and circle ``(2, u)`` clearances of the primed
        commands (:meth:`decide_primed`)."""
        self._free: list[int] = []
        """UAVs :meth:`commit_unhindered` committed (their plans written once sampled)."""
        self._zone: ZoneGuard | None = None
        self._zone_near: NDArray[np.bool_] | None = None

    def _fallback_plans(
        self, poses: F64 | None = None, commands: F64 | None = None
    ) -> tuple[F64, F64]:
        """Sample every UAV's fallback plan (its circle as the round opened), with the
        plans of ``commands`` from ``poses`` in the same batch when given.

        Returns the batch's paths ``(n + k, S + 1, 2)`` and centres ``(2, n + k, 2)``, the
        fleet's rows first (a row of a batch equals the path computed alone: elementwise
        operations).
        """
        g = self.guard
        direction = self._fallback_direction
        n = self.poses.shape[0]
        fallback = g.loiter.commands[direction]
        if poses is None or commands is None:
            step, centres = g.paths(self.poses, fallback)  # (n, S + 1, 2), (2, n, 2)
        else:
            step, centres = g.paths(
                np.concatenate([self.poses, poses]), np.concatenate([fallback, commands])
            )
        self._step = step[:n]
        self._centre = centres[direction, np.arange(n)]  # (n, 2)
        return step, centres

    @property
    def step(self) -> F64:
        """``(n, S + 1, 2)`` the committed steps (fallback until a UAV commits)."""
        self._sample_primed()
        if self._step is None:
            self._fallback_plans()
        assert self._step is not None
        return self._step

    @property
    def centre(self) -> F64:
        """``(n, 2)`` the committed loiter centres after the step."""
        self._sample_primed()
        if self._centre is None:
            self._fallback_plans()
        assert self._centre is not None
        return self._centre

    def prime(self, uavs: NDArray[np.intp], commands: F64) -> None:
        """Sample the plans of one command per UAV ``(u,)`` at once, for :meth:`margins`.

        A row of a batch of paths equals the path computed alone (elementwise operations),
        so priming changes no result, only the number of array calls. Before any plan is
        sampled, the fleet's fallback plans are sampled in the same batch. The batch is
        sampled when a plan is first needed: a round whose UAVs are all unhindered
        (:meth:`commit_unhindered`) reads none and samples none.
        """
        self._to_prime = (uavs, commands)
        self._primed = {}
        self._primed_rows = self._zone_rows = None

    def _sample_primed(self) -> None:
        """Sample the primed batch (:meth:`prime`) if it is pending, and write the plans of
        the UAVs committed unhindered."""
        if self._to_prime is None:
            return
        uavs, commands = self._to_prime
        self._to_prime = None
        n = self.poses.shape[0]
        if self._step is None:
            step, centres = self._fallback_plans(self.poses[uavs], commands)
            path, centres = step[n:], centres[:, n:]
        else:
            path, centres = self.guard.paths(self.poses[uavs], commands)
        self._primed = {
            i: (float(commands[r]), path[r : r + 1], centres[:, r : r + 1])
            for r, i in enumerate(uavs.tolist())
        }
        self._primed_rows = (path, centres)
        assert self._step is not None and self._centre is not None
        for i in self._free:
            _, p, c = self._primed[i]
            self._step[i] = p[0]
            self._centre[i] = c[0, 0]

    def commit_unhindered(self, zone: ZoneGuard, uavs: NDArray[np.intp]) -> NDArray[np.bool_]:
        """Commit at once the primed commands of the UAVs nothing can hinder.

        A UAV with no zone in reach, no UAV within conflict range (either way round) and a
        deliverable plan passes both rules with its primed command on its left circle, as
        :meth:`decide` would find it; and no other UAV's check reads its plan, so the order
        of its commit does not matter. ``uavs`` must have been primed (:meth:`prime`).
        Returns ``(u,)`` the UAVs committed.
        """
        g = self.guard
        assert g.direction is not None
        assert self._to_prime is not None, "commit_unhindered needs primed commands"
        zone_near = self.zone_near(zone)
        if g._margins is not None:  # compiled, the same UAVs and commitments
            free = np.empty(uavs.size, dtype=bool)
            opening_kernels()[1](
                np.ascontiguousarray(uavs, dtype=np.intp), zone_near, self.near, self.notify,
                np.ascontiguousarray(self.delivered), self._all_delivered, g.direction, free,
            )  # fmt: skip
            self._free.extend(uavs[free].tolist())  # plans written once sampled
            return free
        free = ~zone_near[uavs] & ~self.near[uavs].any(axis=1)
        free &= ~self.near[:, uavs].any(axis=0)
        if not self._all_delivered:
            free &= ~(self.notify[uavs] & ~self.delivered[uavs]).any(axis=1)
        for i in uavs[free].tolist():
            self._free.append(i)  # its plan, the primed one, is written once sampled
            g.direction[i] = 0
        return free

    def zone_near(self, zone: ZoneGuard) -> NDArray[np.bool_]:
        """``zone.near`` of every UAV's pose, computed once per round (row by row equal)."""
        if self._zone is not zone or self._zone_near is None:
            self._zone = zone
            self._zone_near = zone.near(self.poses)
        return self._zone_near

    def can_commit(self, i: int) -> bool:
        """Every UAV that may need UAV i's new plan received it."""
        return self._all_delivered or bool(self.delivered[i, self.notify[i]].all())

    def fallback_command(self, i: int) -> float:
        """UAV i's fallback: the loiter command of its committed circle."""
        assert self.guard.direction is not None
        return float(self.guard.loiter.commands[self.guard.direction[i]])

    def clearance(self, i: int, commands: F64) -> F64:
        """How far [m] beyond D_safe each candidate plan stays from the others' plans.

        Args:
            i: the deciding UAV.
            commands: ``(m,)`` candidate first commands [rad].

        Returns:
            ``(2, m)``: per committed circle (left, right) and candidate, the guaranteed
            margin over D_safe (+inf with no UAV in conflict range).
        """
        return self.margins(i, commands)[0]

    def margins(self, i: int, commands: F64) -> tuple[F64, F64]:
        """The plan margins of :meth:`clearance` ``(2, m)`` and the step's alone ``(m,)``."""
        g = self.guard
        others = np.flatnonzero(self.near[i])
        m = commands.shape[0]
        self._tried = None
        if others.size == 0:
            return np.full((2, m), np.inf), np.full(m, np.inf)
        self._sample_primed()
        primed = self._primed.get(i)
        if m == 1 and primed is not None and primed[0] == commands[0]:
            path, centres = primed[1], primed[2]
        else:
            pose = np.repeat(self.poses[i : i + 1], m, axis=0)
            path, centres = g.paths(pose, commands)  # (m, S + 1, 2), (2, m, 2)
        self._tried = (i, commands, path, centres)
        if g._margins is not None:  # compiled, the same values
            args = (self.step, self.centre, others, g.step_offset, 2.0 * g.circle, g.distance)
            return tuple(g._margins(path, centres, *args))
        rel = path[:, None, :, :] - self.step[others][None]  # (m, J, S + 1, 2)
        steps = segment_origin_distance(rel[:, :, :-1], rel[:, :, 1:]).min(axis=(1, 2))
        steps -= g.step_offset
        r = centres[:, :, None, :] - self.centre[others][None, None]
        gap = np.sqrt(np.add.reduce(r * r, axis=-1))  # np.linalg.norm's computation
        circles = gap.min(axis=-1) - 2.0 * g.circle - g.distance  # (2, m)
        return np.asarray(np.minimum(steps[None, :], circles)), np.asarray(steps)

    def commit(self, i: int, command: float, direction: int) -> None:
        """UAV i flies ``command`` and then circles ``direction``; later UAVs see it."""
        self._commit(i, np.array([command]), 0, direction)

    def _commit(self, i: int, commands: F64, c: int, direction: int) -> None:
        """:meth:`commit` of ``commands[c]``, reusing the paths :meth:`margins` sampled.

        A row of a batch of paths equals the path computed alone (elementwise operations),
        so reusing it changes no result.
        """
        g = self.guard
        assert g.direction is not None
        tried = self._tried
        self._sample_primed()
        primed = self._primed.get(i)
        if tried is not None and tried[0] == i and tried[1] is commands:
            path, centres = tried[2][c], tried[3][direction, c]
        elif primed is not None and primed[0] == commands[c]:
            path, centres = primed[1][0], primed[2][direction, 0]
        else:
            p, cs = g.paths(self.poses[i : i + 1], commands[c : c + 1])
            path, centres = p[0], cs[direction, 0]
        self.step[i] = path
        self.centre[i] = centres
        g.direction[i] = direction

    def decide(
        self, i: int, zone: ZoneGuard, commands: F64, values: F64, final: bool = True
    ) -> Decision | None:
        """UAV i's choice among candidate first commands under both rules, zones first.

        Args:
            i: the deciding UAV (every lower id has decided).
            zone: the no-fly-zone rule.
            commands: ``(m,)`` candidates [rad]; with ``final`` they must include both
                loiter commands (the fallback).
            values: ``(m,)`` the planner's value of each (higher is better).
            final: False to try the candidates without a fallback (returns None when none
                passes); True always decides.

        Returns:
            The decision (already committed), or None.
        """
        if commands.shape[0] == 1 and not final:
            return self._decide_one(i, zone, commands)
        return self._decide_arrays(i, zone, commands, values, final)

    def _decide_arrays(
        self, i: int, zone: ZoneGuard, commands: F64, values: F64, final: bool
    ) -> Decision | None:
        """:meth:`decide` on ``(2, m)`` arrays (any number of candidates)."""
        pose = self.poses[i : i + 1]
        m = commands.shape[0]
        if self.zone_near(zone)[i]:
            rep = np.repeat(pose, m, axis=0)
            clear, end = zone.step_clearance(rep, commands)
            circ = zone.circle_clearance(end)
        else:
            clear, circ = np.full(m, np.inf), np.full((2, m), np.inf)
        zone_ok = (clear >= 0.0)[None, :] & (circ >= 0.0)
        sep, step_sep = self.margins(i, commands)
        ok = zone_ok & (sep >= 0.0)
        known = np.ones_like(ok)  # the plans the neighbours know: all, or the held one
        if not self.can_commit(i):
            known[:] = False
            fb = np.flatnonzero(np.isclose(commands, self.fallback_command(i), atol=1e-12))
            assert self.guard.direction is not None
            known[self.guard.direction[i], fb] = True
            ok &= known
        decision: Decision | None = None
        if ok.any():
            c = int(np.argmax(np.where(ok.any(axis=0), values, -np.inf)))
            score = np.minimum(sep[:, c], circ[:, c])
            d = int(np.argmax(np.where(ok[:, c], score, -np.inf)))
            decision = Decision(c, d)
        elif not final:
            return None
        elif zone_ok.any():
            # Assumptions broken (no proven-separate plan): keep the zone rule; prefer a
            # step that itself keeps D_safe, then the largest plan margin (recovery). A plan
            # the neighbours do not know (its message lost) is not proven either.
            score = np.where(step_sep[None, :] >= 0.0, sep, step_sep[None, :] - 1.0e6)
            flat = int(np.argmax(np.where(zone_ok, score, -np.inf)))
            d, c = divmod(flat, m)
            decision = Decision(c, d, separation_unsafe=bool(sep[d, c] < 0.0 or not known[d, c]))
        else:
            pick, unsafe = choose_safe(values[None, :], clear[None, :], circ.max(axis=0)[None, :])
            c = int(pick[0])
            d = int(np.argmax(circ[:, c]))
            decision = Decision(c, d, bool(unsafe[0]), bool(sep[d, c] < 0.0 or not known[d, c]))
        self._commit(i, commands, decision.index, decision.direction)
        return decision

    def _decide_one(self, i: int, zone: ZoneGuard, commands: F64) -> Decision | None:
        """:meth:`decide` of a single candidate ``(1,)`` without a fallback, on scalars.

        The same comparisons as the array form on its ``(2, 1)`` arrays: the candidate
        passes with the circle (0 left, 1 right) that passes both rules with the larger
        margin (ties: left), or the call returns None.
        """
        inf = float("inf")
        if self.zone_near(zone)[i]:
            clear, end = zone.step_clearance(self.poses[i : i + 1], commands)
            circ = zone.circle_clearance(end)
            step_clear = float(clear[0])
            zc = (float(circ[0, 0]), float(circ[1, 0]))
        else:
            step_clear, zc = inf, (inf, inf)
        if self.near[i].any():
            sep_arr = self.margins(i, commands)[0]
            sep = (float(sep_arr[0, 0]), float(sep_arr[1, 0]))
        else:
            self._tried = None
            sep = (inf, inf)
        ok = [step_clear >= 0.0 and zc[d] >= 0.0 and sep[d] >= 0.0 for d in (0, 1)]
        if not self.can_commit(i):
            assert self.guard.direction is not None
            held = int(self.guard.direction[i])
            fb = bool(np.isclose(commands, self.fallback_command(i), atol=1e-12)[0])
            ok = [ok[d] and fb and d == held for d in (0, 1)]
        if not (ok[0] or ok[1]):
            return None
        score = (min(sep[0], zc[0]), min(sep[1], zc[1]))
        d = 1 if ok[1] and (not ok[0] or score[1] > score[0]) else 0
        self._commit(i, commands, 0, d)
        return Decision(0, d)

    def decide_primed(
        self,
        zone: ZoneGuard,
        uavs: NDArray[np.intp],
        commands: F64,
        skip: NDArray[np.bool_],
        start: int,
    ) -> int:
        """:meth:`decide` of each primed command alone, without a fallback, from ``start``.

        Rows ``start, start + 1, ...`` of ``uavs`` (primed with ``commands``, :meth:`prime`)
        are decided in id order, rows ``skip`` passed over, and each command that passes is
        committed; the call stops at the first that passes neither circle, for the caller to
        decide on more candidates. With the guard's kernels the rows are decided by one
        compiled call (:func:`crsaet.planning.compiled_round.primed_round`: the comparisons
        of :meth:`_decide_one` on the same margins), else by :meth:`decide`.

        Returns:
            The row that stopped, or ``uavs.size`` when every row was decided.
        """
        u = uavs.shape[0]
        todo = ~skip
        todo[:start] = False
        if not todo.any():
            return u
        if self.guard._margins is None:
            for r in np.flatnonzero(todo).tolist():
                if self.decide(int(uavs[r]), zone, commands[r : r + 1], np.zeros(1), False) is None:
                    return int(r)
            return u
        step, centre = self.step, self.centre  # sampled with the primed batch
        assert self._primed_rows is not None and self.guard.direction is not None
        if self._zone_rows is None:  # every row's, as a row of a batch equals it alone
            clear, circ = np.full(u, np.inf), np.full((2, u), np.inf)
            near = self.zone_near(zone)[uavs] & ~skip
            if near.any():
                clear[near], end = zone.step_clearance(self.poses[uavs[near]], commands[near])
                circ[:, near] = zone.circle_clearance(end)
            self._zone_rows = (clear, circ)
        g = self.guard
        return int(
            round_kernel()(
                start, uavs, skip, *self._zone_rows, self.near, self.notify, self.delivered,
                self._all_delivered, g.direction, g.loiter.commands, commands,
                *self._primed_rows, step, centre, g.step_offset, 2.0 * g.circle, g.distance,
            )
        )  # fmt: skip
