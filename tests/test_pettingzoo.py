"""The PettingZoo face, checked with PettingZoo's own test kit."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from rllib_encircle.envs import parallel_env


# With n < max_robots the kit warns that some possible agents never ended: they never started, by design.
@pytest.mark.filterwarnings("ignore:No agents present but not all possible_agents")
@pytest.mark.parametrize("kwargs", [{"n_robots": 8}, {"n_robots": 3, "target_speed": 0.4, "frame": "target"}])
def test_parallel_api_test_passes(kwargs):
    parallel_api_test(parallel_env(**kwargs), num_cycles=100)


def test_parallel_seed_test_passes():
    parallel_seed_test(lambda: parallel_env(n_robots=4, target_speed=0.6))


@pytest.mark.parametrize("n", range(2, 9))
def test_every_observation_matches_the_declared_space(n):
    env = parallel_env(n_robots=n, n_obstacles=4)
    obs, _ = env.reset(seed=n)
    assert env.agents == [f"robot_{i}" for i in range(n)]
    assert env.possible_agents == [f"robot_{i}" for i in range(8)]
    rng = np.random.default_rng(0)
    for _ in range(5):
        for agent in env.agents:
            space = env.observation_space(agent)
            assert space is env.observation_space("robot_0")
            assert space.contains(obs[agent]), f"{agent} observation outside {space}"
            assert obs[agent]["self_index"][int(agent.split("_")[1])] == 1
        obs, *_ = env.step({a: int(rng.integers(4)) for a in env.agents})


def test_infos_carry_reward_terms_that_sum_to_the_reward():
    env = parallel_env(n_robots=3, n_obstacles=2)
    env.reset(seed=0)
    _, rewards, _, _, infos = env.step(dict.fromkeys(env.agents, 0))
    for agent, info in infos.items():
        assert set(info) == {"reward_terms", "encircled", "collided"}
        assert sum(info["reward_terms"].values()) == pytest.approx(rewards[agent])


def test_team_size_changes_between_episodes():
    env = parallel_env(n_robots=2)
    env.reset(seed=0)
    obs, _ = env.reset(options={"n_robots": 5, "n_obstacles": 1})
    assert len(env.agents) == 5 and set(obs) == set(env.agents)
    env.set_task(n_robots=3)
    env.reset()
    assert len(env.agents) == 3
    with pytest.raises(ValueError, match="n_robots=9"):
        env.set_task(n_robots=9)


def test_missing_action_is_a_clear_error():
    env = parallel_env(n_robots=3)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"missing \['robot_2'\]"):
        env.step({"robot_0": 0, "robot_1": 1})


def test_episode_ends_for_all_with_truncation_at_the_time_limit():
    env = parallel_env(n_robots=2, max_steps=5)
    env.reset(seed=1)
    ends = []
    for _ in range(5):
        _, _, term, trunc, _ = env.step(dict.fromkeys(env.agents, 0))
        ends.append(env.agents == [])
    assert ends == [False] * 4 + [True]
    assert all(trunc.values()) and not any(term.values())


def test_rgb_render_is_a_picture():
    env = parallel_env(render_mode="rgb_array", n_robots=4, n_obstacles=2)
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[0] >= 256 and frame.std() > 0
    assert parallel_env(n_robots=2).render() is None


def test_bad_keyword_is_an_error():
    with pytest.raises(ValueError, match="unknown EnvConfig fields"):
        parallel_env(robots=3)
    with pytest.raises(ValueError, match="render_mode='human'"):
        parallel_env(render_mode="human")
