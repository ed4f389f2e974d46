"""The PPO learner on real sampled episodes: the value pass of GAE runs without autograd.

RLlib's learner connector computes every row's value for GAE with autograd on, building a graph over the
whole train batch that nobody differentiates. ``EncirclePPOLearner`` runs the connector under
``torch.no_grad``; the loss's own value head (called with the forward pass's embeddings) keeps its
gradients. Checked on a local env runner (no Ray workers) and one real update.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch
from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner
from ray.rllib.policy.sample_batch import SampleBatch

from rllib_encircle.envs import rllib_env
from rllib_encircle.envs.common import action_space, observation_space
from rllib_encircle.training.config import MODULE_ID, TrainConfig
from rllib_encircle.training.learner import TeamStepBatch
from rllib_encircle.training.ppo_config import build_ppo_config


def test_the_value_pass_for_gae_builds_no_graph_and_the_loss_keeps_its_gradients() -> None:
    rllib_env.register()
    cfg = TrainConfig.from_dict(
        {
            "env": {"n_robots": 3},
            "env_runners": {"num_env_runners": 0, "num_envs_per_env_runner": 2},
            "ppo": {"train_batch_size_per_learner": 64, "minibatch_size": 64, "num_epochs": 1},
            "evaluation": {"interval": 0},
            "record": {"enabled": False},
            "seed": 2,
        }
    )
    config = build_ppo_config(cfg)
    runner = MultiAgentEnvRunner(config=config)
    try:
        episodes = runner.sample(num_timesteps=64)
    finally:
        runner.stop()
    env = cfg.stage_envs()[0]
    learner = config.build_learner(spaces={MODULE_ID: (observation_space(env), action_space(env))})
    module = learner.module[MODULE_ID]
    calls: list[tuple[bool, bool, int]] = []  # (with embeddings, grad enabled, rows)
    compute_values = module.compute_values

    def recording(batch: dict[str, Any], embeddings: torch.Tensor | None = None) -> torch.Tensor:
        values = compute_values(batch, embeddings)
        calls.append((embeddings is not None, torch.is_grad_enabled(), int(values.shape[0])))
        return values

    module.compute_values = recording
    before = [p.detach().clone() for p in module.parameters()]
    learner.update(episodes=episodes, num_epochs=1, minibatch_size=64, timesteps={"num_env_steps_sampled_lifetime": 64})
    value_pass = [c for c in calls if not c[0]]
    loss_calls = [c for c in calls if c[0]]
    rows = sum(len(e) for episode in episodes for e in episode.agent_episodes.values())
    assert value_pass and all(not grad for _, grad, _ in value_pass), f"the GAE value pass ran with autograd: {calls}"
    assert sum(n for *_, n in value_pass) >= rows, "every row of the batch got a value (plus bootstrap rows)"
    assert loss_calls and all(grad for _, grad, _ in loss_calls), "the loss's value head must keep its gradients"
    moved = sum(float((p.detach() - b).abs().sum()) for p, b in zip(module.parameters(), before, strict=True))
    assert moved > 0.0, "the update changed the weights"


def test_team_step_batch_keeps_each_team_view_together_and_refuses_a_flat_obs_column() -> None:
    env = rllib_env.EncircleMultiAgentEnv({"n_robots": 3})
    first, _ = env.reset(seed=4)
    second, *_ = env.step(dict.fromkeys(first, 0))
    rows = [*first.values(), *second.values()]  # 2 steps x 3 robots: two team views
    obs = {key: np.stack([row[key] for row in rows]) for key in rows[0]}  # each (6, ...)
    batch = TeamStepBatch.from_batch(SampleBatch({"obs": obs, "rewards": np.arange(6.0)}))
    ids = batch.team_view_ids
    assert sorted(np.bincount(ids).tolist()) == [3, 3], "the 3 robots of a step share one team view"
    assert ids[0] == ids[1] == ids[2] and ids[3] == ids[4] == ids[5], "a team's rows stay adjacent"
    steps = (batch["rewards"] >= 3).astype(int)  # rows of the second step had rewards 3, 4, 5
    assert np.array_equal(steps[:3], np.full(3, steps[0])), "the shuffle moved the rows with their ids"

    with pytest.raises(TypeError, match="'obs' column must be the robots' observation dict"):
        TeamStepBatch.from_batch(SampleBatch({"obs": np.zeros((6, 4)), "rewards": np.arange(6.0)}))
