"""The RLlib face: RLlib's env check, and real sampling with vectorised sub-envs."""

from __future__ import annotations

import numpy as np
import pytest
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.connectors.env_to_module import FlattenObservations
from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner
from ray.rllib.env.multi_agent_episode import MultiAgentEpisode
from ray.rllib.utils.pre_checks.env import check_multiagent_environments

from rllib_encircle.envs.rllib_env import ENV_ID, EncircleMultiAgentEnv


def test_rllib_env_check_passes():
    check_multiagent_environments(EncircleMultiAgentEnv({"n_robots": 3, "n_obstacles": 2}))


def test_spaces_for_every_possible_agent():
    env = EncircleMultiAgentEnv({"n_robots": 2, "max_robots": 6})
    assert env.possible_agents == [f"robot_{i}" for i in range(6)]
    assert set(env.observation_spaces) == set(env.possible_agents)
    obs, infos = env.reset(seed=0)
    assert set(obs) == set(infos) == {"robot_0", "robot_1"}
    assert env.get_observation_space("robot_5").contains(obs["robot_0"])


def test_time_limit_is_truncation_not_termination_in_rllibs_episode():
    env = EncircleMultiAgentEnv({"n_robots": 2, "max_steps": 4})
    obs, infos = env.reset(seed=3)
    episode = MultiAgentEpisode(observation_space=env.observation_spaces, action_space=env.action_spaces)
    episode.add_env_reset(observations=obs, infos=infos)
    for _ in range(4):
        actions = dict.fromkeys(env.agents, 0)
        obs, rewards, term, trunc, infos = env.step(actions)
        episode.add_env_step(obs, actions, rewards, infos, terminateds=term, truncateds=trunc)
    assert trunc == {"__all__": True}  # per-agent flags would make RLlib call the episode terminated
    assert not term["__all__"] and not any(term[a] for a in env.agents)
    # RLlib's episode then bootstraps the time limit: every robot truncated, none terminated.
    assert episode.is_truncated and not episode.is_terminated
    assert all(e.is_truncated and not e.is_terminated for e in episode.agent_episodes.values())


def test_unknown_env_config_key_is_an_error():
    with pytest.raises(ValueError, match=r"unknown EnvConfig fields: \['robots'\]"):
        EncircleMultiAgentEnv({"robots": 3})


@pytest.fixture
def runner():
    from rllib_encircle.envs import rllib_env

    rllib_env.register()  # again: an earlier test's ray.shutdown() empties Tune's registry
    config = (
        PPOConfig()
        .environment(ENV_ID, env_config={"n_robots": 2, "n_obstacles": 1, "max_steps": 20})
        .env_runners(
            num_env_runners=0,
            num_envs_per_env_runner=2,
            env_to_module_connector=lambda env, spaces=None, device=None: FlattenObservations(multi_agent=True),
        )
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, episode, **kw: "shared")
    )
    r = MultiAgentEnvRunner(config=config)
    yield r
    r.stop()


def test_env_runner_samples_with_two_sub_envs_and_follows_a_task_change(runner):
    assert runner.num_envs == 2
    episodes = runner.sample(num_timesteps=100, random_actions=True)
    assert sum(len(e) for e in episodes) >= 100
    assert all(set(e.agent_ids) == {"robot_0", "robot_1"} for e in episodes)
    for sub in runner.env.envs:
        sub.unwrapped.set_task(n_robots=4)
    episodes = runner.sample(num_episodes=4, random_actions=True)
    sizes = {len(e.agent_ids) for e in episodes}
    assert 4 in sizes, f"expected 4-robot episodes after set_task, got team sizes {sizes}"
    done = [e for e in episodes if e.is_done]
    assert done and all(len(e) <= 20 for e in done)
    last = done[-1].get_infos(-1)
    assert set(next(iter(last.values()))) == {"reward_terms", "encircled", "collided"}
    assert np.isfinite([e.get_return() for e in episodes]).all()
