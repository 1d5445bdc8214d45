"""Safety in the loop: every command an agent gives passes the planners' guard.

The environments call :func:`crsaet.planning.safety.guard_commands`, the function the sweep
planner uses: a command whose executed step would enter a no-fly zone's radius R_w, or would
leave the UAV without a loiter circle clear of every zone, is replaced by the admissible
command closest to it that passes; if none passes, by the safest one (flagged unsafe). The
map planners apply the same rule to their own choice, so their commands pass unchanged.
Every replacement is reported in the step's ``info``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crsaet.config import PlannerConfig, Scenario
from crsaet.planning.safety import Kinematics, guard_commands

F64 = NDArray[np.float64]


class SafetyLayer:
    """The guard applied to agents' commands.

    Args:
        scenario: zones and fleet.
        enabled: False lets every command through (interventions are then never reported,
            zone entries are).
        config: planner parameters naming the guard's path samples and candidate commands
            (default: the planners' defaults).
    """

    def __init__(
        self, scenario: Scenario, *, enabled: bool = True, config: PlannerConfig | None = None
    ) -> None:
        cfg = config or PlannerConfig()
        kin = Kinematics.build(scenario, cfg.safety_samples)
        self.guard = kin.guard
        self.max_turn = kin.max_turn
        """The largest command [rad] the step model flies (the action bound)."""
        self.candidates = np.linspace(-self.max_turn, self.max_turn, cfg.safety_candidates)
        self.enabled = bool(enabled)

    def apply(
        self, poses: F64, active: NDArray[np.bool_], commands: F64
    ) -> tuple[F64, NDArray[np.bool_]]:
        """Guarded commands ``(n,)`` and unsafe flags ``(n,)`` for the active UAVs."""
        out = np.minimum(np.maximum(commands, -self.max_turn), self.max_turn)
        unsafe = np.zeros(out.size, dtype=bool)
        act = np.flatnonzero(active)
        if not self.enabled or act.size == 0 or not self.guard.active:
            return out, unsafe
        out[act], unsafe[act] = guard_commands(self.guard, poses[act], out[act], self.candidates)
        return out, unsafe
