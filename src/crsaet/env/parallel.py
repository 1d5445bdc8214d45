"""The PettingZoo environment: one agent per UAV (``crsaet.env.parallel_env``).

Agents are named ``uav_1`` .. ``uav_N`` in the scenario's order. An agent whose UAV fails
leaves the episode: it is terminated at the step whose end brings the failure, and is
absent from ``agents`` afterwards. Every agent is terminated when every target has been
found (after all appearances) and truncated at ``max_steps``.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from crsaet.config import Scenario
from crsaet.env.config import EnvConfig
from crsaet.env.core import SearchCore
from crsaet.env.render import RenderedEpisode, Renderer
from crsaet.env.spaces import uav_action_space, uav_observation_space
from crsaet.errors import ActionError


class ParallelSearchEnv(RenderedEpisode, ParallelEnv):
    """Cooperative search for evasive targets, one agent per fixed-wing UAV.

    Args:
        scenario: a built-in name, a path to a scenario file, or a :class:`Scenario`.
        render_mode: None, ``"rgb_array"`` or ``"human"``.
        **options: :class:`~crsaet.env.config.EnvConfig` fields.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "crsaet_search_v0",
        "render_modes": ["rgb_array", "human"],
        "render_fps": 5,
    }

    def __init__(
        self,
        scenario: str | Path | Scenario = "scenario1",
        render_mode: str | None = None,
        **options: Any,
    ) -> None:
        self.config = EnvConfig.build(options)
        self.core = SearchCore(scenario, self.config)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        n = self.core.n_uavs
        self.possible_agents = [f"uav_{i + 1}" for i in range(n)]
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        self._obs_space = uav_observation_space(
            self.config.window, self.config.max_neighbours, self.core.n_targets, self.core.max_steps
        )
        self._act_space = uav_action_space(
            self.config.action, self.core.max_turn, self.config.n_turns
        )
        self._np_random, _ = seeding.np_random(None)
        self._renderer: Renderer | None = None

    @functools.cache  # noqa: B019 - one space per agent, as PettingZoo asks
    def observation_space(self, agent: str) -> spaces.Space[Any]:
        return self._obs_space

    @functools.cache  # noqa: B019 - one space per agent, as PettingZoo asks
    def action_space(self, agent: str) -> spaces.Space[Any]:
        return self._act_space

    def agent_index(self, agent: str) -> int:
        """The UAV index (0-based) of an agent."""
        return self._index[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start an episode; ``seed`` is the mission seed of ``crsaet run --seed``.

        Without a seed, the episode's seed is drawn from the env's own generator (seeded by
        the last explicit seed).
        """
        if seed is not None:
            self._np_random, _ = seeding.np_random(seed)
            episode_seed = int(seed)
        else:
            episode_seed = int(self._np_random.integers(2**31 - 1))
        self.core.reset(episode_seed, record=bool(options and options.get("record")))
        self.agents = [a for a in self.possible_agents if self.core.active[self._index[a]]]
        obs = self._observe(self.agents)
        per_uav = self.core.uav_infos()
        infos = {a: per_uav[self._index[a]] for a in self.agents}
        self._note_trails(reset=True)
        if self.render_mode == "human":
            self.render()
        return obs, infos

    def _observe(self, agents: list[str]) -> dict[str, Any]:
        full = self.core.observations()
        out = {}
        found, step = full["found"], full["step"]
        for a in agents:
            i = self._index[a]
            out[a] = {  # each agent's own arrays: the fleet's found and step are copied
                "own": full["own"][i],
                "belief": full["belief"][i],
                "neighbours": full["neighbours"][i],
                "neighbours_mask": full["neighbours_mask"][i],
                "found": found.copy(),
                "step": step.copy(),
            }
        return out

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[dict[str, Any], dict[str, float], dict[str, bool], dict[str, bool], dict[str, Any]]:
        """Every live agent's turn command; agents without an action fly straight."""
        core = self.core
        if not isinstance(actions, Mapping):
            raise ActionError(
                f"actions: expected a dict {{agent: action}} (agents {self.possible_agents[0]}"
                f", ...), got {type(actions).__name__}"
            )
        n = core.n_uavs
        turns = np.zeros(n)
        given = [a for a in self.agents if a in actions]
        if len(given) != len(actions):  # names that are not live agents
            unknown = [str(a) for a in actions if a not in self._index]
            if unknown:
                raise ActionError(
                    f"actions for unknown agent(s) {', '.join(unknown)}; "
                    f"the agents are {', '.join(self.possible_agents)}"
                )
        if given:
            labels = [f"action of {a}" for a in given]
            values = [
                core.action_values(actions[a], name) for a, name in zip(given, labels, strict=True)
            ]
            for label, v in zip(labels, values, strict=True):
                if v.size != 1:
                    raise ActionError(
                        f"{label}: expected one value (shape (1,) or a scalar), got {v.size}"
                    )
            raw = np.array([v.reshape(-1)[0] for v in values])
            turns[[self._index[a] for a in given]] = core.commands(raw, labels)
        core.step(turns)
        active = core.active.tolist()
        rewards_all = core.rewards().tolist()
        done = core.terminated
        trunc = bool(core.truncated)
        acting = list(self.agents)
        index = [self._index[a] for a in acting]
        obs = self._observe(acting)
        rewards = {a: rewards_all[i] for a, i in zip(acting, index, strict=True)}
        terminations = {a: bool(done or not active[i]) for a, i in zip(acting, index, strict=True)}
        truncations = dict.fromkeys(acting, trunc)
        per_uav = core.uav_infos()
        infos = {a: per_uav[i] for a, i in zip(acting, index, strict=True)}
        self.agents = [a for a in acting if not (terminations[a] or truncations[a])]
        self._note_trails()
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos
