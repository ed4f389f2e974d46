"""The team env runner against RLlib's own path: same seeds and actions, same steps, same GAE.

The reference is built with RLlib's pieces only: the ``MultiAgentEnv`` (reward-scaled, as training
uses) stepped with the runner's actions into ``MultiAgentEpisode`` objects as RLlib's runner builds
them, then the PPO learner's own connector pipeline (one added bootstrap step, GAE) on those episodes.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from ray.rllib.connectors.connector_v2 import ConnectorV2
from ray.rllib.core.columns import Columns
from ray.rllib.env.multi_agent_episode import MultiAgentEpisode
from ray.rllib.evaluation.postprocessing import Postprocessing

from rllib_encircle.envs import common
from rllib_encircle.sim.world import Task
from rllib_encircle.training.config import MODULE_ID, TrainConfig
from rllib_encircle.training.gae import standardize
from rllib_encircle.training.ppo_config import build_ppo_config
from rllib_encircle.training.rehearsal import RehearsingEnv
from rllib_encircle.training.team_runner import TeamEnvRunner, draw_tasks, team_batch

# Wide tolerances and a short time limit: within 60 steps a random team both encircles (terminated) and
# runs out of time (truncated), and the rollout's end cuts an episode (a chunk boundary).
ENV = {"n_robots": 2, "n_obstacles": 1, "max_steps": 9, "radius_tolerance": 0.6, "spacing_tolerance": 0.6}
STEPS = 60


def _config(**runners: object) -> TrainConfig:
    return TrainConfig.from_dict(
        {
            "env": ENV,
            "env_runners": {"num_env_runners": 0, "num_envs_per_env_runner": 1, **runners},
            "record": {"enabled": False},
            "evaluation": {"interval": 0},
            "seed": 11,
        }
    )


def _reference_episodes(runner: TeamEnvRunner, rollout, env_config: dict) -> tuple[list, list[int]]:
    """Step RLlib's MultiAgentEnv with the rollout's actions into MultiAgentEpisodes; also check that
    every observation, reward and ending equals the runner's. Returns the episodes and their first steps."""
    env = RehearsingEnv(env_config)
    env.world.rng = np.random.default_rng(runner._seed)  # the runner's world started from this stream
    rows = rollout.rows
    cols = rollout.columns
    obs, infos = env.reset()
    episodes, starts = [], []

    def new_episode(t: int, obs: dict, infos: dict) -> MultiAgentEpisode:
        ep = MultiAgentEpisode(
            observation_space=env.observation_spaces,
            action_space=env.action_spaces,
            agent_to_module_mapping_fn=lambda aid, episode=None, **kw: MODULE_ID,
        )
        ep.add_env_reset(observations=obs, infos=infos)
        episodes.append(ep)
        starts.append(t)
        return ep

    episode = new_episode(0, obs, infos)
    for t in range(STEPS):
        at = np.flatnonzero(rows["step"] == t)
        assert sorted(rows["slot"][at].tolist()) == sorted(common.agent_index(a) for a in env.agents)
        for r in at:  # the runner saw the env's observation
            agent = common.agent_id(int(rows["slot"][r]))
            for key, value in cols[Columns.OBS].items():
                np.testing.assert_array_equal(value[r], obs[agent][key], err_msg=f"step {t} {agent} {key}")
        actions = {common.agent_id(int(rows["slot"][r])): int(cols[Columns.ACTIONS][r]) for r in at}
        extra = {
            common.agent_id(int(rows["slot"][r])): {
                Columns.ACTION_LOGP: cols[Columns.ACTION_LOGP][r],
                Columns.ACTION_DIST_INPUTS: cols[Columns.ACTION_DIST_INPUTS][r],
            }
            for r in at
        }
        obs, rewards, terminateds, truncateds, infos = env.step(actions)
        for r in at:
            agent = common.agent_id(int(rows["slot"][r]))
            assert cols[Columns.REWARDS][r] == pytest.approx(rewards[agent], abs=1e-6)
            assert bool(cols[Columns.TERMINATEDS][r]) == terminateds[agent]
            assert bool(cols[Columns.TRUNCATEDS][r]) == truncateds.get(agent, truncateds["__all__"])
        episode.add_env_step(
            observations=obs,
            actions=actions,
            rewards=rewards,
            infos=infos,
            terminateds=terminateds,
            truncateds=truncateds,
            extra_model_outputs=extra,
        )
        if (terminateds["__all__"] or truncateds["__all__"]) and t < STEPS - 1:
            obs, infos = env.reset()
            episode = new_episode(t + 1, obs, infos)
    return episodes, starts


def test_team_runner_steps_and_gae_equal_rllib_path_on_same_seeds_and_actions(tmp_path) -> None:
    cfg = _config()
    ppo = build_ppo_config(cfg)
    runner = TeamEnvRunner(config=ppo, worker_index=0, num_workers=0)
    rollout = runner.sample(num_timesteps=STEPS, explore=True)[0]
    cols = rollout.columns
    assert rollout.env_steps() == STEPS
    # The run covers each kind of ending (else the comparison below would skip a case).
    assert cols[Columns.TERMINATEDS].any() and cols[Columns.TRUNCATEDS].any()

    env_config = dict(ppo.env_config)
    episodes, starts = _reference_episodes(runner, rollout, env_config)
    assert len(episodes) >= 3 and not episodes[-1].is_done  # the last one is a chunk cut mid-episode

    # RLlib's learner with the runner's weights, and its connector pipeline (bootstrap step + GAE).
    learner = ppo.build_learner(spaces=runner.get_spaces())
    learner.module[MODULE_ID].load_state_dict(runner.module[MODULE_ID].state_dict())
    batch = learner._learner_connector(
        rl_module=learner.module, batch={}, episodes=episodes, shared_data={}, metrics=learner.metrics
    )[MODULE_ID]
    mask = np.asarray(batch[Columns.LOSS_MASK])
    # Row order of the connector's batch: episode by episode, agent by agent, then the bootstrap step.
    keys = []
    for ma_ep, t0 in zip(episodes, starts, strict=True):
        for sa_ep in ConnectorV2.single_agent_episode_iterator([ma_ep], agents_that_stepped_only=False):
            slot = common.agent_index(sa_ep.agent_id)
            keys += [(t0 + k, slot) for k in range(len(sa_ep) - 1)] + [None]
    assert len(keys) == len(mask) and [k is not None for k in keys] == mask.tolist()
    ours = {
        (int(t), int(s)): r for r, (t, s) in enumerate(zip(rollout.rows["step"], rollout.rows["slot"], strict=True))
    }
    order = np.array([ours[k] for k in keys if k is not None])
    assert sorted(order.tolist()) == list(range(rollout.agent_steps()))

    with torch.no_grad():
        rllib_values = learner.module[MODULE_ID].compute_values(batch).numpy()[mask]
    rllib_targets = np.asarray(batch[Postprocessing.VALUE_TARGETS])[mask]
    np.testing.assert_allclose(cols[Columns.VF_PREDS][order], rllib_values, atol=1e-5)
    np.testing.assert_allclose(cols[Postprocessing.VALUE_TARGETS][order], rllib_targets, atol=1e-5)
    raw = rllib_targets - rllib_values
    np.testing.assert_allclose(cols[Postprocessing.ADVANTAGES][order], raw, atol=1e-5)
    # Standardized over the real steps (RLlib's connector also counts its added bootstrap rows).
    train = team_batch([rollout], MODULE_ID)[MODULE_ID]
    np.testing.assert_allclose(train[Postprocessing.ADVANTAGES][order], standardize(raw), atol=1e-4)


def test_rollout_columns_cover_live_robots_of_every_world_with_their_task() -> None:
    cfg = TrainConfig.from_dict(
        {
            "env": {"n_robots": 3, "max_steps": 7},
            "env_runners": {"num_env_runners": 0, "num_envs_per_env_runner": 5},
            "record": {"enabled": False},
            "evaluation": {"interval": 0},
        }
    )
    runner = TeamEnvRunner(config=build_ppo_config(cfg), worker_index=0, num_workers=0)
    runner.set_encircle_task({"n_robots": 4}, [{"n_robots": 2}], probability=0.5)
    out = runner.sample(num_timesteps=5 * 20)[0]
    assert out.env_steps() == 100
    per_step = np.bincount(out.rows["step"] * 5 + out.rows["world"], minlength=100)
    # Every world steps every step, with the stage's team of 4 or a rehearsed team of 2.
    assert set(per_step.tolist()) == {2, 4}
    metrics = runner.get_metrics()
    assert metrics["encircle_n_robots"] > 0 and 0.0 <= metrics["encircle_rehearsed"] <= 1.0
    assert metrics["num_env_steps_sampled_lifetime"] == 100


def test_draw_tasks_rehearses_with_the_given_probability() -> None:
    stage, old = Task(4, 2, 0.0), [Task(2, 2, 0.0), Task(3, 2, 0.0)]
    tasks, rehearsed = draw_tasks(np.random.default_rng(0), stage, old, 0.3, 4000)
    assert abs(rehearsed.mean() - 0.3) < 0.03
    assert all((t != stage) == r for t, r in zip(tasks, rehearsed, strict=True))
    tasks, rehearsed = draw_tasks(np.random.default_rng(0), stage, [], 0.3, 3)
    assert tasks == [stage] * 3 and not rehearsed.any()


def test_two_cpu_learners_train_on_the_team_runners_batches_and_stay_in_step() -> None:
    import ray

    from rllib_encircle.training.ppo_config import build_ppo_config

    cfg = TrainConfig.from_dict(
        {
            "env": {"n_robots": 3, "max_steps": 10},
            "env_runners": {"num_env_runners": 0, "num_envs_per_env_runner": 8},
            "learners": {"num_learners": 2, "num_cpus_per_learner": 0.5},
            "ppo": {"train_batch_size_per_learner": 64, "minibatch_size": 32, "num_epochs": 2},
            "record": {"enabled": False},
            "evaluation": {"interval": 0},
        }
    )
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        algo = build_ppo_config(cfg).build_algo()
        try:

            def weights(learner) -> dict:
                return {k: np.array(v) for k, v in learner.module[MODULE_ID].get_state().items()}

            before = next(iter(algo.learner_group.foreach_learner(weights))).get()
            result = algo.train()
            # 2 learners x 64 env steps per learner: the runner samples the whole batch, each learner half
            assert result["env_runners"]["num_env_steps_sampled"] == 128
            trained = result["learners"][MODULE_ID]["num_module_steps_trained"]
            assert trained >= 2 * 128 * 3, trained  # both learners' rows (3 robots), each epoch
            states = [call.get() for call in algo.learner_group.foreach_learner(weights)]
            assert len(states) == 2
            for key, value in states[0].items():
                np.testing.assert_array_equal(value, states[1][key], err_msg=key)
            assert any(not np.array_equal(before[k], states[0][k]) for k in before), "the update moved them"
            runner_state = algo.env_runner_group.local_env_runner.module[MODULE_ID].get_state()
            assert set(runner_state) == set(states[0])
            for key, value in runner_state.items():
                np.testing.assert_array_equal(np.array(value), states[0][key], err_msg=f"runner {key}")
        finally:
            algo.stop()
    finally:
        ray.shutdown()
