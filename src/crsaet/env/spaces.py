"""Observation and action spaces of the environments (documented in docs/env.md)."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from crsaet.env.config import ActionKind


def uav_observation_space(window: int, slots: int, n_targets: int, max_steps: int) -> spaces.Dict:
    """What one UAV observes (see :mod:`crsaet.env.observations`)."""
    own_lo = np.array([-1.0, -1.0, -1.0, -1.0, 0.0], dtype=np.float32)
    own_hi = np.array([2.0, 2.0, 1.0, 1.0, 1.0], dtype=np.float32)
    return spaces.Dict(
        {
            "own": spaces.Box(own_lo, own_hi, dtype=np.float32),
            "belief": spaces.Box(0.0, 1.0, (2, window, window), dtype=np.float32),
            "neighbours": spaces.Box(-1.0, 1.0, (slots, 4), dtype=np.float32),
            "neighbours_mask": spaces.MultiBinary(slots),
            "found": spaces.MultiBinary(n_targets),
            "step": spaces.Box(0, max_steps, (1,), dtype=np.int64),
        }
    )


def fleet_observation_space(
    n_uavs: int, window: int, slots: int, n_targets: int, max_steps: int
) -> spaces.Dict:
    """What the centralised env observes: every UAV's observation stacked (UAV axis first)."""
    one = uav_observation_space(window, slots, n_targets, max_steps)
    own = one["own"]
    assert isinstance(own, spaces.Box)
    return spaces.Dict(
        {
            "own": spaces.Box(
                np.tile(own.low, (n_uavs, 1)), np.tile(own.high, (n_uavs, 1)), dtype=np.float32
            ),
            "belief": spaces.Box(0.0, 1.0, (n_uavs, 2, window, window), dtype=np.float32),
            "neighbours": spaces.Box(-1.0, 1.0, (n_uavs, slots, 4), dtype=np.float32),
            "neighbours_mask": spaces.MultiBinary((n_uavs, slots)),
            "found": spaces.MultiBinary(n_targets),
            "step": spaces.Box(0, max_steps, (1,), dtype=np.int64),
        }
    )


def uav_action_space(kind: ActionKind, max_turn: float, n_turns: int) -> spaces.Space[Any]:
    """One UAV's turn command: radians in [-max_turn, max_turn], or an index of n_turns."""
    if kind is ActionKind.DISCRETE:
        return spaces.Discrete(n_turns)
    # float64: the engine flies the command exactly (a method's commands round-trip)
    return spaces.Box(-max_turn, max_turn, (1,), dtype=np.float64)


def fleet_action_space(
    kind: ActionKind, max_turn: float, n_turns: int, n_uavs: int
) -> spaces.Space[Any]:
    """The whole fleet's commands (one per UAV; ignored for failed UAVs)."""
    if kind is ActionKind.DISCRETE:
        return spaces.MultiDiscrete(np.full(n_uavs, n_turns))
    return spaces.Box(-max_turn, max_turn, (n_uavs,), dtype=np.float64)
