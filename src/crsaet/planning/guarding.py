"""The fleet's guarded choice: a planner's preferred commands under both rules.

:func:`guard_fleet` applies the no-fly-zone rule (:class:`~crsaet.planning.safety.ZoneGuard`)
and the separation guarantee (:class:`~crsaet.planning.separation.SeparationRound`) to the
commands a planner prefers, UAV by UAV in id order, examining more candidates only for the
UAVs whose preferred command fails; :func:`plan_delivery` draws which plan messages arrive.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crsaet.config import Scenario
from crsaet.planning.safety import ZoneGuard
from crsaet.planning.separation import SeparationRound

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class GuardedChoice:
    """The fleet's choices under both rules (arrays over the deciding UAVs).

    Attributes:
        commands: ``(u,)`` first commands to fly [rad].
        values: ``(u,)`` the planner's value of each.
        candidate: ``(u,)`` index into the candidates, -1 where the preferred command stood.
        zone_unsafe: ``(u,)`` the zone rule's last resort was taken.
        separation_unsafe: ``(u,)`` the plan is not proven separate, or the neighbours do
            not know it (assumptions broken).
        gave_way: ``(u,)`` the preferred command passed the zone rule but was replaced by
            another for separation (or because its plan could not be delivered).
        evaluations: candidate values computed.
    """

    commands: F64
    values: F64
    candidate: NDArray[np.intp]
    zone_unsafe: NDArray[np.bool_]
    separation_unsafe: NDArray[np.bool_]
    gave_way: NDArray[np.bool_]
    evaluations: int


def plan_delivery(scenario: Scenario, n: int, rng: np.random.Generator) -> NDArray[np.bool_] | None:
    """Which plan messages arrive this step ``(n, n)``; None without message loss.

    Plan messages are lost at the scenario's ``comms.loss_rate``, independently per link.
    """
    loss = scenario.comms.loss_rate
    if loss <= 0.0:
        return None
    return np.asarray(rng.random((n, n)) >= loss)


def guard_fleet(
    rnd: SeparationRound,
    zone: ZoneGuard,
    uavs: NDArray[np.intp],
    preferred: F64,
    preferred_values: F64,
    candidates: F64,
    values_of: Callable[[int, F64], F64],
) -> GuardedChoice:
    """Apply the zone rule and the separation guarantee to the fleet, in id order.

    Args:
        rnd: this step's separation round; zone: the zone rule.
        uavs: ``(u,)`` deciding UAVs in increasing id order.
        preferred: ``(u,)`` the planners' preferred first commands; preferred_values:
            ``(u,)`` their values.
        candidates: ``(m,)`` the commands examined when the preferred one fails; must
            include both loiter commands.
        values_of: ``(row, commands) -> values`` the planner's value of candidates for the
            deciding UAV of row ``row``.
    """
    u = uavs.size
    commands = preferred.astype(np.float64, copy=True)
    values = preferred_values.astype(np.float64, copy=True)
    cand = np.full(u, -1, dtype=np.intp)
    zone_unsafe = np.zeros(u, dtype=bool)
    sep_unsafe = np.zeros(u, dtype=bool)
    gave_way = np.zeros(u, dtype=bool)
    evaluations = 0
    rnd.prime(uavs, commands)
    done = rnd.commit_unhindered(zone, uavs)
    r = rnd.decide_primed(zone, uavs, commands, done, 0)
    while r < u:  # row r's preferred command failed: more candidates
        i = int(uavs[r])
        vals = np.asarray(values_of(r, candidates), dtype=np.float64)
        evaluations += vals.size
        dec = rnd.decide(i, zone, candidates, vals, True)
        assert dec is not None
        commands[r] = candidates[dec.index]
        values[r] = vals[dec.index]
        cand[r] = dec.index
        zone_unsafe[r] = dec.zone_unsafe
        sep_unsafe[r] = dec.separation_unsafe
        if commands[r] != preferred[r]:  # a last resort may be the preferred command itself
            clear, viab = zone.assess(rnd.poses[i : i + 1], preferred[r : r + 1])
            gave_way[r] = bool(clear[0] >= 0.0 and viab[0] >= 0.0)
        r = rnd.decide_primed(zone, uavs, commands, done, r + 1)
    return GuardedChoice(commands, values, cand, zone_unsafe, sep_unsafe, gave_way, evaluations)
