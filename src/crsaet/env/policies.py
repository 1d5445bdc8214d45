"""Policies for the environments: the built-in methods, and random turns.

:class:`MethodPolicy` lets a method of ``crsaet run`` drive an environment. It decides with
the method's own allocation and planning stages on the env's mission (its maps, tracks,
communication graph and planner random stream; never the ground truth, except through
the truth-fed tracker the ``oracle`` chooses), so an episode it drives gives the same
detection steps as ``crsaet run`` with the same scenario, method and seed. The env must be
built with ``method=`` the same method: the method's tracks and prediction are part of the
env's belief update.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from crsaet.env.config import ActionKind
from crsaet.env.core import SearchCore
from crsaet.errors import MethodError
from crsaet.sim.methods import get_method


def _core(env: Any) -> SearchCore:
    core = getattr(getattr(env, "unwrapped", env), "core", None)
    if not isinstance(core, SearchCore):
        raise TypeError("MethodPolicy drives crsaet environments (parallel_env, Search-v0)")
    return core


class MethodPolicy:
    """A built-in method as a policy: ``act(observations, env) -> actions``.

    Args:
        method: a preset name (``crsaet methods`` lists them).
        overrides: nested overrides of the preset, as ``crsaet run --set``.

    Example:
        >>> from crsaet.env import parallel_env
        >>> env = parallel_env("scenario1", method="sweep", max_steps=3)
        >>> policy = MethodPolicy("sweep")
        >>> obs, infos = env.reset(seed=0)
        >>> policy.reset(env)
        >>> actions = policy.act(obs, env)
        >>> sorted(actions)[:2]
        ['uav_1', 'uav_2']
    """

    def __init__(self, method: str, overrides: dict[str, Any] | None = None) -> None:
        self.method = get_method(method, overrides)

    def reset(self, env: Any) -> None:
        """Check that the env runs this method's belief pipeline (after ``env.reset``)."""
        core = _core(env)
        if core.config.action is not ActionKind.CONTINUOUS:
            raise MethodError("MethodPolicy needs continuous actions (action='continuous')")
        if core.method.model_dump(exclude={"description"}) != self.method.model_dump(
            exclude={"description"}
        ):
            raise MethodError(
                f"MethodPolicy({self.method.name!r}) needs an env built with "
                f"method={self.method.name!r} and the same overrides: the method's tracks "
                "and prediction are part of the env's belief update"
            )

    def act(self, observations: Any, env: Any) -> Any:
        """This step's turn commands: a dict per agent (PettingZoo) or one array (Gymnasium)."""
        core = _core(env)
        decision = core.live.decide()
        core.pending = decision
        commands = decision.plan.commands
        agents = getattr(env, "agents", None)
        if (
            isinstance(observations, dict)
            and agents is not None
            and set(observations) <= set(getattr(env, "possible_agents", []))
        ):
            idx = env.agent_index
            return {a: np.array([commands[idx(a)]]) for a in agents}
        return commands.copy()


class RandomPolicy:
    """Uniformly random actions from the env's action spaces (seeded)."""

    def __init__(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)
        self._seeded: set[int] = set()

    def act(self, observations: Any, env: Any) -> Any:
        agents = getattr(env, "agents", None)
        if agents is not None and hasattr(env, "action_space") and callable(env.action_space):
            out = {}
            for a in agents:
                space = env.action_space(a)
                if id(space) not in self._seeded:
                    space.seed(int(self.rng.integers(2**31 - 1)))
                    self._seeded.add(id(space))
                out[a] = space.sample()
            return out
        space = env.action_space
        if id(space) not in self._seeded:
            space.seed(int(self.rng.integers(2**31 - 1)))
            self._seeded.add(id(space))
        return space.sample()
