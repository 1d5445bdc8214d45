"""The Gymnasium environment ``crsaet/Search-v0``: one centralised action for the fleet.

The observation stacks every UAV's observation (UAV axis first; ``own[:, 4]`` says which
UAVs are still active); the action holds one turn command per UAV (ignored for failed
UAVs); the reward is the sum of the UAVs' rewards.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from crsaet.config import Scenario
from crsaet.env.config import EnvConfig
from crsaet.env.core import SearchCore
from crsaet.env.render import RenderedEpisode, Renderer
from crsaet.env.spaces import fleet_action_space, fleet_observation_space
from crsaet.errors import ActionError

F64 = NDArray[np.float64]

INFO_ARRAYS = (
    "information",
    "zone_intervened",
    "separation_intervened",
    "guard_intervened",
    "zone_unsafe",
    "separation_unsafe",
    "guard_unsafe",
    "requested_turn",
    "applied_turn",
    "zone_entry",
    "separation_violation",
)
"""The per-UAV ``info`` entries, given as arrays over the fleet."""


class SearchEnv(RenderedEpisode, gym.Env[dict[str, Any], Any]):
    """Cooperative search for evasive targets with a centrally controlled fleet.

    Args:
        scenario: a built-in name, a path to a scenario file, or a :class:`Scenario`.
        render_mode: None, ``"rgb_array"`` or ``"human"``.
        **options: :class:`~crsaet.env.config.EnvConfig` fields.
    """

    # gymnasium declares metadata an instance attribute, so no ClassVar here
    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 5}  # noqa: RUF012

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
        c = self.core
        self.observation_space = fleet_observation_space(
            c.n_uavs, self.config.window, self.config.max_neighbours, c.n_targets, c.max_steps
        )
        self.action_space = fleet_action_space(
            self.config.action, c.max_turn, self.config.n_turns, c.n_uavs
        )
        self._renderer: Renderer | None = None
        self._labels = [f"action[{i}] (uav_{i + 1})" for i in range(c.n_uavs)]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start an episode; ``seed`` is the mission seed of ``crsaet run --seed``."""
        super().reset(seed=seed)
        episode_seed = int(seed) if seed is not None else int(self.np_random.integers(2**31 - 1))
        self.core.reset(episode_seed, record=bool(options and options.get("record")))
        self._note_trails(reset=True)
        if self.render_mode == "human":
            self.render()
        return self.core.observations(), self._info()

    def _info(self) -> dict[str, Any]:
        c = self.core
        per = c.uav_infos()
        info: dict[str, Any] = {"step": c.live.step, "active": c.active}
        if len(per[0]) > 1:
            info["confirmed"] = per[0]["confirmed"]
            for key in INFO_ARRAYS:
                info[key] = np.array([p[key] for p in per])
        return info

    def _entries(self, action: Any, on: NDArray[np.intp]) -> NDArray[Any]:
        """The fleet action as ``(n_uav,)`` numbers; an entry that is not one is refused
        only when its UAV (``on``: the active ones) is active."""
        c = self.core
        try:
            act = c.action_values(action, "action").reshape(-1)
        except ActionError as err:
            act = self._entry_by_entry(action, on, err)
        if act.size != c.n_uavs:
            raise ActionError(
                f"action: expected one value per UAV, shape ({c.n_uavs},), "
                f"got shape {np.shape(action)}"
            )
        return act

    def _entry_by_entry(self, action: Any, on: NDArray[np.intp], err: ActionError) -> F64:
        """The entries of the active UAVs one by one; ``err`` (the fleet action's) when the
        action does not hold one entry per UAV."""
        c = self.core
        try:
            entries = np.asarray(action, dtype=object).reshape(-1)
        except (TypeError, ValueError):
            entries = None
        if entries is None or entries.size != c.n_uavs:
            raise err
        act = np.zeros(c.n_uavs)
        for i in on.tolist():
            v = c.action_values(entries[i], self._labels[i])
            if v.size != 1:
                raise ActionError(f"{self._labels[i]}: expected one number, got {v.size}")
            act[i] = v.reshape(-1)[0]
        return act

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        c = self.core
        active = c.active
        on = np.flatnonzero(active)
        act = self._entries(action, on)
        turns = np.zeros(c.n_uavs)  # entries of failed UAVs are ignored, whatever they hold
        turns[on] = c.commands(act[on], [self._labels[i] for i in on.tolist()])
        c.step(turns)
        reward = float(c.rewards()[active].sum())
        self._note_trails()
        if self.render_mode == "human":
            self.render()
        return c.observations(), reward, c.terminated, c.truncated, self._info()
