"""The environments pass PettingZoo's and Gymnasium's own checkers, and keep their promises:
observations inside their spaces and free of ground truth, failures remove agents,
termination when every target is found, the guard in the loop."""

from __future__ import annotations

import collections
import re
from typing import Any

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import crsaet.env
from crsaet.belief.knowledge import Knowledge
from crsaet.env import ENV_ID, parallel_env
from crsaet.env.observations import WindowSampler, fleet_observations
from crsaet.errors import ActionError, MethodError
from crsaet.geometry.grid import Grid


@pytest.mark.parametrize("action", ["continuous", "discrete"])
def test_parallel_env_passes_the_pettingzoo_api_test(action: str) -> None:
    parallel_api_test(parallel_env("scenario2", action=action, max_steps=40), num_cycles=40)


def test_parallel_env_passes_the_pettingzoo_seed_test() -> None:
    parallel_seed_test(lambda: parallel_env("scenario1", max_steps=30), num_cycles=30)


@pytest.mark.parametrize("options", [{}, {"action": "discrete", "rotate": True}])
def test_gymnasium_env_passes_check_env(options: dict[str, object]) -> None:
    env = gymnasium.make(ENV_ID, scenario="scenario1", max_steps=20, **options)
    check_env(env.unwrapped, skip_render_check=True)


def test_gymnasium_env_is_registered_on_import() -> None:
    assert crsaet.env.ENV_ID in gymnasium.registry
    env = gymnasium.make(ENV_ID, scenario="scenario3", max_steps=5)
    obs, _ = env.reset(seed=0)
    assert obs["belief"].shape == (7, 2, 21, 21)
    assert env.action_space.shape == (7,)


def test_unknown_option_is_an_error_naming_the_allowed_keys() -> None:
    with pytest.raises(MethodError, match=r"allowed keys here: .*window"):
        parallel_env("scenario1", windw=11)


def test_failed_uav_leaves_the_episode() -> None:
    env = parallel_env("scenario2", max_steps=40)  # UAV 4 fails at step 30
    env.reset(seed=0)
    left_at = None
    for k in range(35):
        actions = {a: np.zeros(1) for a in env.agents}
        _, _, term, _, _ = env.step(actions)
        if term.get("uav_4"):
            left_at = k
    assert left_at == 29  # the step after which step 30's failure applies
    assert "uav_4" not in env.agents and len(env.agents) == 6


def test_observations_lie_in_their_spaces_and_windows_are_centred() -> None:
    env = parallel_env("scenario1", window=5, max_steps=10)
    obs, _ = env.reset(seed=1)
    for a, o in obs.items():
        assert env.observation_space(a).contains(o)
    core = env.core
    m = core.live
    i = 0
    x, y, _ = m.world.uav_poses[i]
    cell = core.grid.cell_at(np.array([x, y]))
    assert obs["uav_1"]["belief"][0, 2, 2] == np.float32(m.beliefs.prob[i, cell])
    assert obs["uav_1"]["belief"][1, 2, 2] == np.float32(m.beliefs.unc[i, cell])
    # UAV 1 starts at the south-west corner: the window's lower-left reaches outside
    assert obs["uav_1"]["belief"][0, 0, 0] == 0.0


def test_rotated_window_puts_the_heading_up() -> None:
    env = parallel_env("scenario1", window=7, rotate=True, max_steps=3)
    env.reset(seed=0)
    core, m = env.core, env.core.live
    poses = m.world.uav_poses.copy()
    flat, inside = core.sampler.indices(poses)
    # UAV 1 heads north (pi/2): the window's forward axis (rows) must run north
    ahead = core.grid.cell_at(poses[0, :2] + np.array([0.0, 3 * core.grid.dy]))
    assert inside[0, 6, 3] and flat[0, 6, 3] == ahead


def observation_case(seed: int) -> tuple[Knowledge, np.ndarray, np.ndarray, WindowSampler, int]:
    """Random poses (off the area too, one on a cell corner, a tie in distance), maps, a
    communication graph, a window size and neighbour slots."""
    rng = np.random.default_rng(seed)
    nx, ny = int(rng.integers(3, 60)), int(rng.integers(3, 60))
    grid = Grid((nx * 61.0, ny * 47.5), (nx, ny))
    n = int(rng.integers(1, 10))
    prob = rng.uniform(1e-6, 1.0, (n, grid.n_cells))
    unc = rng.uniform(0.0, 1.0, (n, grid.n_cells))
    poses = np.column_stack(
        [
            rng.uniform(-800.0, grid.size[0] + 800.0, n),
            rng.uniform(-800.0, grid.size[1] + 800.0, n),
            rng.uniform(-7.0, 7.0, n),
        ]
    )
    poses[0, :2] = [61.0 * 2, 47.5 * 3]  # on a cell corner
    if n > 2:
        poses[2, :2] = 2.0 * poses[0, :2] - poses[1, :2]  # a tie in distance to UAV 0
    graph = rng.random((n, n)) < 0.6
    graph = graph & graph.T & ~np.eye(n, dtype=bool)
    active = rng.random(n) < 0.8
    know = Knowledge(step=0, poses=poses, active=active, neighbours=graph)
    sampler = WindowSampler(grid, int(rng.choice([1, 5, 21])), bool(rng.random() < 0.5))
    return know, prob, unc, sampler, int(rng.choice([0, 1, 3, 6, 12]))


@pytest.mark.parametrize("seed", range(16))
def test_the_observation_kernel_gives_the_numpy_observations(seed: int) -> None:
    know, prob, unc, sampler, slots = observation_case(seed)
    size = sampler.grid.size
    ref = fleet_observations(know, prob, unc, sampler, size, 2000.0, slots, kernel=False)
    got = fleet_observations(know, prob, unc, sampler, size, 2000.0, slots)
    for a, b in zip(got, ref, strict=True):
        assert a.dtype == b.dtype and a.shape == b.shape
        assert a.tobytes() == b.tobytes()  # every bit: signed zeros too


def test_observations_do_not_read_the_ground_truth() -> None:
    env = parallel_env("scenario3", max_steps=12)
    env.reset(seed=0)
    truth = env.core.live.world.targets

    class Poisoned:
        def __getattr__(self, name: str) -> object:
            raise AssertionError(f"observation read the targets' truth ({name})")

    for _ in range(10):
        env.step({a: np.zeros(1) for a in env.agents})
        env.core.live.world.targets = Poisoned()  # type: ignore[assignment]
        try:
            env._observe(env.agents)
        finally:
            env.core.live.world.targets = truth


def test_episode_terminates_when_every_target_is_found() -> None:
    from crsaet.env.policies import MethodPolicy

    env = parallel_env("scenario1", method="sweep")
    policy = MethodPolicy("sweep")
    obs, _ = env.reset(seed=0)
    policy.reset(env)
    total = 0
    while env.agents:
        obs, _rew, term, trunc, _info = env.step(policy.act(obs, env))
        total += 1
    res = env.mission_result
    assert res.found_all and total == res.steps_to_all
    assert all(term.values()) and not any(trunc.values())
    assert all(o["found"].all() for o in obs.values())


def test_truncation_at_max_steps() -> None:
    env = gymnasium.make(ENV_ID, scenario="scenario3", max_steps=7)
    env.reset(seed=0)
    flags = []
    for _ in range(7):
        _, _, term, trunc, _ = env.step(np.zeros(7))
        flags.append((term, trunc))
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])


def test_guard_replaces_a_command_that_would_enter_a_zone() -> None:
    from crsaet.config import Scenario

    data = {
        "name": "zone-ahead",
        "uavs": [{"position": [1000.0, 1000.0], "heading": 0.0}],
        "targets": [{"position": [5000.0, 5000.0], "speed": 0.0, "heading": 0.0}],
        "no_fly_zones": [{"center": [1600.0, 1000.0], "radius": 300.0, "margin": 150.0}],
    }
    sc = Scenario.model_validate(data)
    guarded = parallel_env(sc, max_steps=8)
    free = parallel_env(sc, max_steps=8, safety=False)
    guarded.reset(seed=0)
    free.reset(seed=0)
    interventions = entries_guarded = entries_free = 0
    for _ in range(8):
        _, rg, _, _, ig = guarded.step({"uav_1": np.zeros(1)})
        _, _rf, _, _, if_ = free.step({"uav_1": np.zeros(1)})
        interventions += ig["uav_1"]["guard_intervened"]
        entries_guarded += ig["uav_1"]["zone_entry"]
        entries_free += if_["uav_1"]["zone_entry"]
        if ig["uav_1"]["guard_intervened"]:
            assert ig["uav_1"]["applied_turn"] != ig["uav_1"]["requested_turn"]
            assert rg["uav_1"] <= ig["uav_1"]["information"] - 1.0 + 1e-9
    assert interventions >= 1 and entries_guarded == 0 and entries_free >= 1
    assert guarded.mission_result.nfz_entries == 0


def test_reward_terms_follow_their_weights() -> None:
    env = parallel_env("scenario1", max_steps=5, reward={"information": 2.0, "step_cost": 0.5})
    env.reset(seed=0)
    _, rew, _, _, info = env.step({a: np.zeros(1) for a in env.agents})
    for a, r in rew.items():
        i = info[a]
        assert 0.0 < i["information"] <= 1.5  # fresh ground, in footprints
        expected = 2.0 * i["information"] - 0.5 + 10.0 * i["confirmed"]
        expected -= 1.0 * i["separation_violation"] + 1.0 * i["zone_intervened"]
        expected -= 1.0 * i["separation_intervened"]
        assert r == pytest.approx(expected)


def test_render_rgb_array() -> None:
    env = parallel_env("scenario1", render_mode="rgb_array", max_steps=3)
    env.reset(seed=0)
    env.step({a: np.zeros(1) for a in env.agents})
    frame = env.render()
    assert frame is not None and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.dtype == np.uint8 and frame.std() > 0
    env.close()


def test_a_frame_shows_the_whole_trail_however_often_it_was_rendered() -> None:
    frames = []
    for every_step in (True, False):
        env = parallel_env("scenario1", render_mode="rgb_array", max_steps=12)
        env.reset(seed=0)
        for k in range(12):
            env.step({a: np.array([0.3 * np.sin(k)]) for a in env.agents})
            if every_step or k == 11:
                frame = env.render()
        frames.append(frame)
        env.close()
    assert frames[0] is not None and np.array_equal(frames[0], frames[1])


def test_stepping_a_finished_episode_asks_for_a_reset() -> None:
    env = gymnasium.make(ENV_ID, scenario="scenario1", max_steps=2).unwrapped
    env.reset(seed=0)
    for _ in range(2):
        env.step(np.zeros(7))
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(7))


def _continue(env: Any, steps: int) -> list[Any]:
    """``steps`` more steps of a seeded parallel episode with fixed commands (turn indices
    with discrete actions)."""
    discrete = env.config.action == "discrete"
    out = []
    for k in range(steps):
        acts = {
            a: (k + i) % 9 if discrete else np.array([0.3 * np.sin(k + i)])
            for i, a in enumerate(env.agents)
        }
        out.append(env.step(acts))
    return out


def _assert_same_steps(a: list[Any], b: list[Any]) -> None:
    """Two runs of parallel-env steps gave the same observations, rewards, terminations and
    truncations."""
    assert len(a) == len(b)
    for one, two in zip(a, b, strict=True):
        for x, y in zip(one[:4], two[:4], strict=True):
            assert x.keys() == y.keys()
            for k in x:
                if isinstance(x[k], dict):
                    for f in x[k]:
                        np.testing.assert_array_equal(x[k][f], y[k][f])
                else:
                    assert x[k] == y[k]


@pytest.mark.parametrize(
    ("options", "action", "needles"),
    [
        ({}, {"uav_9": np.zeros(1)}, ["uav_9", "the agents are uav_1"]),
        ({}, {"uav_2": np.array([np.nan])}, ["uav_2", "nan", "not a finite"]),
        ({}, {"uav_3": np.array([np.inf])}, ["uav_3", "inf"]),
        ({}, {"uav_1": np.zeros(2)}, ["uav_1", "one value", "got 2"]),
        ({}, {"uav_1": "left"}, ["uav_1", "'left'", "not a number"]),
        ({}, {"uav_2": np.array([True])}, ["uav_2", "boolean"]),
        ({}, {"uav_2": np.array([True], dtype=object)}, ["uav_2", "boolean"]),
        ({}, {"uav_2": (np.True_,)}, ["uav_2", "boolean"]),
        ({}, {"uav_2": collections.deque([True, 0])}, ["uav_2", "boolean"]),
        ({}, {"uav_3": [[0.1], [0.2, 0.3]]}, ["uav_3", "not an array of numbers"]),
        ({}, {"uav_6": None}, ["uav_6", "not a number"]),
        ({"action": "discrete"}, {"uav_4": 9}, ["uav_4", "9", "[0, 8]"]),
        ({"action": "discrete"}, {"uav_4": -1}, ["uav_4", "-1", "[0, 8]"]),
        ({"action": "discrete"}, {"uav_5": 2.5}, ["uav_5", "2.5", "whole number"]),
    ],
    ids=lambda v: str(v)[:30],
)
def test_a_bad_action_is_an_error_that_leaves_the_episode_as_it_was(
    options: dict[str, object], action: dict[str, object], needles: list[str]
) -> None:
    ref = parallel_env("scenario1", **options)
    ref.reset(seed=3)
    _continue(ref, 2)
    env = parallel_env("scenario1", **options)
    env.reset(seed=3)
    _continue(env, 2)
    good = {a: 4 if options.get("action") == "discrete" else np.array([0.1]) for a in env.agents}
    with pytest.raises(ActionError) as err:
        env.step({**good, **action})
    assert isinstance(err.value, ValueError)
    for n in needles:
        assert n in str(err.value), (n, str(err.value))
    # the refused step changed nothing: the episode goes on as one that never saw it
    _assert_same_steps(_continue(ref, 3), _continue(env, 3))
    assert ref.mission_result.deterministic_dict() == env.mission_result.deterministic_dict()


def test_actions_of_departed_uavs_are_ignored_in_both_envs() -> None:
    # UAV 4 of scenario 2 fails at step 30: whatever its action holds afterwards is ignored
    par = parallel_env("scenario2")
    gym = gymnasium.make(ENV_ID, scenario="scenario2").unwrapped
    par.reset(seed=0)
    gym.reset(seed=0)
    for _ in range(30):
        par.step({a: np.zeros(1) for a in par.agents})
        gym.step(np.zeros(7))
    assert "uav_4" not in par.agents and not gym.core.active[3]
    for garbage in ("garbage", None, True, [1.0, 2.0]):
        par.step({**{a: np.zeros(1) for a in par.agents}, "uav_4": garbage})
        gym.step([0.0, 0.0, 0.0, garbage, 0.0, 0.0, 0.0])
    nan = np.zeros(7)
    nan[3] = np.nan
    par.step({a: np.zeros(1) for a in par.agents})
    gym.step(nan)
    assert par.core.live.step == gym.core.live.step == 35
    np.testing.assert_array_equal(par.core.live.world.uav_poses, gym.core.live.world.uav_poses)
    # the same entries of an active UAV are refused, naming it
    for garbage in ("garbage", None, True, [1.0, 2.0]):
        with pytest.raises(ActionError, match=r"action\[2\] \(uav_3\)"):
            gym.step([0.0, 0.0, garbage, 0.0, 0.0, 0.0, 0.0])
    assert gym.core.live.step == 35


def test_numbers_that_are_not_floats_are_taken() -> None:
    from fractions import Fraction

    env = parallel_env("scenario1", max_steps=5)
    env.reset(seed=0)
    huge = {"uav_4": 10**400, "uav_5": Fraction(-(10**400), 3), "uav_6": -(10**30)}
    long = np.longdouble(10) ** 400  # beyond the float range where long doubles are wider
    wide = bool(np.isfinite(long))
    if wide:
        huge["uav_7"] = np.array([long], dtype=object)
    env.step({"uav_1": Fraction(1, 10), "uav_2": np.int64(0), "uav_3": 10**30, **huge})
    applied, requested = env.core.last.applied, env.core.last.requested
    assert applied[0] == pytest.approx(0.1) and applied[1] == 0.0
    # beyond any float or not, a command beyond max_turn is clamped to it
    mt = env.core.max_turn
    assert requested[2:6].tolist() == [mt, mt, -mt, -mt]
    assert not wide or requested[6] == mt
    disc = parallel_env("scenario1", action="discrete", max_steps=5)
    disc.reset(seed=0)
    disc.step({"uav_1": 4.0, "uav_2": np.int32(4)})  # whole-number floats are indices
    assert disc.core.last.requested[0] == disc.core.last.requested[1] == 0.0


@pytest.mark.parametrize("action", [np.zeros(3), np.zeros(8), np.zeros((2, 7))])
def test_the_centralised_env_refuses_an_action_of_the_wrong_shape(action: object) -> None:
    env = gymnasium.make(ENV_ID, scenario="scenario1", max_steps=5).unwrapped
    env.reset(seed=0)
    with pytest.raises(ActionError, match=r"one value per UAV, shape \(7,\), got shape"):
        env.step(action)
    nan = np.zeros(7)
    nan[6] = np.nan
    with pytest.raises(ActionError, match=r"action\[6\] \(uav_7\)"):
        env.step(nan)
    with pytest.raises(ActionError, match=r"action\[0\] \(uav_1\).*boolean"):
        env.step([True, 0, 0, 0, 0, 0, 0])  # numpy would make integers of it
    env.step(np.zeros((7, 1)))  # one value per UAV in any shape is taken
    assert env.core.live.step == 1


@pytest.mark.parametrize("actions", [None, [0.0] * 7, np.zeros(7)])
def test_the_parallel_env_asks_for_a_dict_of_actions(actions: object) -> None:
    env = parallel_env("scenario1", max_steps=5)
    env.reset(seed=0)
    with pytest.raises(ActionError, match=r"expected a dict \{agent: action\}"):
        env.step(actions)  # type: ignore[arg-type]
    assert env.core.live.step == 0


@pytest.mark.parametrize(
    ("options", "needle"),
    [
        ({"max_neighbours": 0}, "max_neighbours: Input should be greater than or equal to 1"),
        ({"reward": {"confirm": float("nan")}}, "reward.confirm: must be a finite number"),
        ({"reward": {"step_cost": float("inf")}}, "reward.step_cost: must be a finite"),
        ({"method_overrides": {"planner": {}}}, "method_overrides needs a method"),
        ({"window": True}, "window: a boolean where a number belongs"),
        ({"max_neighbours": True}, "max_neighbours: a boolean where a number belongs"),
        ({"max_steps": "40"}, "max_steps: a string where a number belongs"),
        ({"safety": 1}, "safety: a number where true or false belongs"),
        ({"reward": {"confirm": True}}, "reward.confirm: a boolean where a number belongs"),
    ],
)
def test_an_impossible_option_is_an_error_naming_it(options: dict[str, Any], needle: str) -> None:
    for make in (lambda: parallel_env("scenario1", **options),
                 lambda: gymnasium.make(ENV_ID, scenario="scenario1", **options)):  # fmt: skip
        with pytest.raises(MethodError, match=re.escape(needle)):
            make()


def test_each_agent_gets_arrays_of_its_own() -> None:
    env = parallel_env("scenario1", max_steps=5)
    obs, _ = env.reset(seed=0)
    for o in (obs, env.step({a: np.zeros(1) for a in env.agents})[0]):
        a, b = o["uav_1"], o["uav_2"]
        for key in a:
            assert not np.shares_memory(a[key], b[key]), key


def test_a_reset_reuses_the_maps_memory_and_starts_the_episode_afresh() -> None:
    # the next episode takes over the last one's maps (no fresh memory to page in at
    # scale); it must be the episode a new env gives, step for step
    env = parallel_env("scenario2", method="crs-aet+")
    env.reset(seed=5)
    _continue(env, 6)
    old = env.core.live.beliefs
    env.reset(seed=7)
    assert np.shares_memory(old.unc, env.core.live.beliefs.unc)  # prob: the prediction swaps
    fresh = parallel_env("scenario2", method="crs-aet+")
    fresh.reset(seed=7)
    _assert_same_steps(_continue(env, 8), _continue(fresh, 8))
    np.testing.assert_array_equal(env.core.live.beliefs.prob, fresh.core.live.beliefs.prob)
    np.testing.assert_array_equal(env.core.live.beliefs.unc, fresh.core.live.beliefs.unc)
