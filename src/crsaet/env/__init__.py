"""Gymnasium and PettingZoo environments on the real simulator (``pip install 'crs-aet[rl]'``).

- :func:`parallel_env`: a PettingZoo ``ParallelEnv``, one agent per UAV.
- ``gymnasium.make("crsaet/Search-v0", scenario=...)``: one centralised action for the fleet
  (registered when this package is imported).

Both step one :class:`~crsaet.sim.engine.Mission` of the engine ``crsaet run`` uses: the
same world, sensing, fusion, communication and random streams. Options: docs/env.md.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium

from crsaet.config import Scenario
from crsaet.env.config import ActionKind, EnvConfig, RewardConfig
from crsaet.env.parallel import ParallelSearchEnv
from crsaet.env.search import SearchEnv

ENV_ID = "crsaet/Search-v0"


def parallel_env(
    scenario: str | Path | Scenario = "scenario1", render_mode: str | None = None, **options: Any
) -> ParallelSearchEnv:
    """The PettingZoo env on ``scenario`` (a built-in name, a path or a Scenario).

    Example:
        >>> env = parallel_env("scenario1", max_steps=5)
        >>> obs, infos = env.reset(seed=0)
        >>> len(env.agents), obs["uav_1"]["belief"].shape
        (7, (2, 21, 21))
    """
    return ParallelSearchEnv(scenario, render_mode=render_mode, **options)


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="crsaet.env.search:SearchEnv")

__all__ = [
    "ENV_ID",
    "ActionKind",
    "EnvConfig",
    "ParallelSearchEnv",
    "RewardConfig",
    "SearchEnv",
    "parallel_env",
]
