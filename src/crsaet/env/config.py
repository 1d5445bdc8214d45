"""Options of the search environments: observations, actions, reward, safety.

Every option has a default; :class:`EnvConfig` validates them as every configuration
model does (:class:`~crsaet.config.base.Frozen`): unknown keys are errors, a boolean or a
string is never read as a number nor a number as a boolean, and every float is finite.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated, Any

from pydantic import Field, ValidationError

from crsaet.config import format_validation_error
from crsaet.config.base import Frozen
from crsaet.errors import MethodError


class ActionKind(StrEnum):
    """How a UAV's turn command is given."""

    CONTINUOUS = "continuous"
    """A Box: the heading change [rad] in ``[-max_turn, max_turn]``."""
    DISCRETE = "discrete"
    """A Discrete(n_turns): index of ``n_turns`` evenly spaced heading changes."""


class RewardConfig(Frozen):
    """Weights of the reward terms (see docs/env.md); every term is reported in ``info``.

    Per UAV and step:
    ``r = confirm * (targets confirmed by the fleet this step)
    + information * (fresh uncertainty this UAV's footprint removed, in footprints)
    - guard * (1 if the no-fly-zone guard replaced this UAV's command)
    - give_way * (1 if the separation guard replaced it: the UAV gave way)
    - zone_entry * (1 if its executed path entered a no-fly zone's radius R_w)
    - separation * (1 if its executed path came within D_safe of another UAV's)
    - step_cost``.
    """

    confirm: float = 10.0
    """Per target confirmed at this step (a team term: every UAV receives it)."""
    information: float = 1.0
    """Per footprint of fresh ground (sum of the observed cells' prior uncertainty chi,
    divided by the cells of a full footprint)."""
    guard: float = 1.0
    """Per step in which the no-fly-zone guard replaced the command."""
    give_way: float = 1.0
    """Per step in which the separation guard replaced a command the zone rule let through
    (the UAV gave way to a UAV of lower id, or its new plan could not be delivered)."""
    zone_entry: float = 10.0
    """Per step whose executed path entered a zone radius R_w (only without the guard, or
    when no safe command existed)."""
    separation: float = 1.0
    """Per step whose executed path came within D_safe of another UAV's (measured on the
    executed paths; with the guard, only at the few instants the kinematics force)."""
    step_cost: float = 0.0
    """Subtracted every step (pressure to finish early)."""


class EnvConfig(Frozen):
    """Options of :func:`crsaet.env.parallel_env` and ``crsaet/Search-v0``."""

    method: str | None = None
    """Preset whose belief pipeline (tracks and prediction) updates the maps each step;
    None: no prediction (the maps change only by sensing). To drive the env with
    :class:`~crsaet.env.policies.MethodPolicy`, give the policy's method here."""
    method_overrides: dict[str, Any] | None = None
    """Nested overrides of that preset (as ``crsaet run --set``)."""
    max_steps: Annotated[int, Field(ge=1)] | None = None
    """Truncation; None: the scenario's ``max_steps``."""
    window: Annotated[int, Field(ge=1, le=255)] = 21
    """Side of the local belief window [cells]; odd, so it is centred on the UAV."""
    rotate: bool = False
    """Sample the window in the UAV's frame (heading up) instead of north up."""
    max_neighbours: Annotated[int, Field(ge=1)] = 6
    """Neighbour slots in the observation (nearest first; a mask marks the used ones); at
    least one, as the mask is a ``MultiBinary`` space."""
    action: ActionKind = ActionKind.CONTINUOUS
    n_turns: Annotated[int, Field(ge=2)] = 9
    """Discrete actions: the number of evenly spaced turn commands."""
    safety: bool = True
    """Pass every command through the planners' no-fly-zone guard and separation guarantee
    (:mod:`crsaet.env.safety`)."""
    reward: RewardConfig = RewardConfig()

    @classmethod
    def build(cls, options: dict[str, Any]) -> EnvConfig:
        """Validate keyword options; an error names the bad keys and the allowed ones."""
        try:
            cfg = cls.model_validate(options)
        except ValidationError as exc:
            raise MethodError(format_validation_error(exc, "env options", cls)) from None
        if cfg.window % 2 == 0:
            raise MethodError(f"env options: window must be odd, got {cfg.window}")
        return cfg
