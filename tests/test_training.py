"""Training layer: TrainConfig validation, the PPOConfig, and a real tiny RLlib run end to end.

The end-to-end fixture starts Ray (2 CPUs), trains 2 tiny iterations of the algorithm ``build_ppo_config``
builds (greedy evaluation on the simulator every update), saves it, continues its module on n = 3 in a
second algorithm, shuts Ray down, and then loads the checkpoint without Ray.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import numpy as np
import pytest

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.world import EncircleWorld
from rllib_encircle.training import callbacks as cb
from rllib_encircle.training.config import MODULE_ID, TrainConfig
from rllib_encircle.training.curriculum import runner_task
from rllib_encircle.training.ppo_config import build_ppo_config

TINY = {
    "ppo": {"train_batch_size_per_learner": 200, "minibatch_size": 128, "num_epochs": 1},
    "env_runners": {"num_env_runners": 1, "num_envs_per_env_runner": 2},
    "evaluation": {"interval": 1, "episodes": 4, "final_episodes": 20},
    "stop": {"env_steps": None, "minutes": None, "iterations": 2},
    "checkpoint_interval": 1,
    "metrics_window": 20,
}
TRAIN_KEYS = (cb.SUCCESS, cb.COLLISION_FREE_SUCCESS, cb.COLLISION, cb.MPR, cb.EPISODE_LENGTH, cb.N_ROBOTS)


# ------------------------------------------------------------------------------------------- config


@pytest.mark.parametrize(
    ("data", "named"),
    [
        ({"ppo": {"lr": -1.0}}, "ppo.lr"),
        ({"ppo": {"clip_param": 0}}, "ppo.clip_param"),
        ({"ppo": {"minibatch_size": 1.5}}, "ppo.minibatch_size"),
        ({"env_runners": {"num_env_runners": -1}}, "env_runners.num_env_runners"),
        ({"evaluation": {"episodes": 0}}, "evaluation.episodes"),
        ({"evaluation": {"explore": "yes"}}, "evaluation.explore"),
        ({"ppo": {"reward_scale": 0.0}}, "ppo.reward_scale"),
        ({"curriculum": {"threshold": 1.5}}, "curriculum.threshold"),
        ({"curriculum": {"stages": [{"n_robots": 9}]}}, "curriculum.stages[0]"),
        ({"curriculum": {"stages": [{"n_robots": 3}, {"frame": "world"}]}}, "curriculum.stages[1]"),
        ({"curriculum": {"stages": "n_robots"}}, "curriculum.stages"),
        ({"stop": {"success": 0.9}}, "success"),
        ({"env": {"n_robots": 1}}, "n_robots"),
        ({"seed": -3}, "seed"),
        ({"model": {"gacm_rounds": 2}}, "gacm_rounds"),
        ({"model": {"no_such_size": 3}}, "no_such_size"),
        ({"ppo": {"learning_rate": 1e-3}}, "learning_rate"),
        ({"optimiser": {}}, "optimiser"),
        ({"env": {"robots": 3}}, "robots"),
    ],
)
def test_bad_config_names_the_field(data: dict, named: str) -> None:
    with pytest.raises(ValueError, match=re.escape(named)):
        TrainConfig.from_dict(data)


def test_config_round_trips_through_a_dict() -> None:
    cfg = TrainConfig.from_dict({"env": {"n_robots": 3, "frame": "target"}, "ppo": {"lr": 1e-3}, "seed": 7})
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg
    json.dumps(cfg.to_dict())  # JSON-safe
    assert cfg.model["broadcast_hidden"] == 128, f"expected the paper's sizes by default, got {cfg.model}"


def test_default_ppo_config_fits_two_cpus() -> None:
    config = build_ppo_config(TrainConfig())
    assert config.num_env_runners == 2, f"expected 2 env runners, got {config.num_env_runners}"
    assert config.num_cpus_per_env_runner == 0.5, f"expected 0.5 CPU per runner, got {config.num_cpus_per_env_runner}"
    assert config.num_learners == 0 and config.num_cpus_for_main_process == 1
    assert config.evaluation_interval is None, "the evaluation runs on the simulator in the trainer, not in RLlib"
    assert config.clip_param == 0.2
    assert set(config.policies) == {MODULE_ID}
    assert {config.policy_mapping_fn(f"robot_{i}", None) for i in range(8)} == {MODULE_ID}
    assert config.env_config == {
        **TrainConfig().env.to_dict(),
        "reward_scale": TrainConfig().ppo.reward_scale,
        "rehearsal": {"tasks": [], "probability": 0.0},  # no curriculum, no rehearsal
    }
    # driver 1 CPU + 2 x 0.5: a Tune trial's bundles sum to 2 CPUs
    assert config.num_cpus_for_main_process + config.num_env_runners * config.num_cpus_per_env_runner <= 2


# ------------------------------------------------------------------------------------- command line


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    """The config of the one train phase the options describe."""
    from rllib_encircle.cli.train import recipe_from_args

    (phase,) = recipe_from_args(args).phases
    return phase.config


def test_train_arguments_build_the_config(tmp_path: Path) -> None:
    from rllib_encircle.cli.train import add_train_arguments

    parser = add_train_arguments(argparse.ArgumentParser())
    argv = ["--robots", "3", "--frame", "target", "--stop", "success=0.8", "--stop", "env_steps=1e5"]
    cfg = config_from_args(parser.parse_args([*argv, "--out", str(tmp_path)]))
    got = (cfg.env.n_robots, cfg.env.frame, cfg.curriculum.threshold, cfg.stop.env_steps)
    assert got == (3, "target", 0.8, 100_000)
    with pytest.raises(ValueError, match="--stop"):
        config_from_args(parser.parse_args(["--stop", "hours=3"]))
    with pytest.raises(SystemExit):
        parser.parse_args(["--robots", "1", "--out", str(tmp_path)])
    bad = parser.parse_args(["--restore", str(tmp_path / "missing"), "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="--restore"):
        config_from_args(bad)


def test_set_overrides_are_applied_before_the_one_parse_and_errors_name_the_field(tmp_path: Path) -> None:
    from rllib_encircle.cli.train import add_train_arguments

    parser = add_train_arguments(argparse.ArgumentParser())
    (tmp_path / "r.yaml").write_text("ppo:\n  lr: 1e-3\n  gamma: 0.9\n")
    cfg = config_from_args(parser.parse_args(["--config", str(tmp_path / "r.yaml"), "--set", "ppo.lr=1e-4"]))
    assert (cfg.ppo.lr, cfg.ppo.gamma) == (1e-4, 0.9), "the file's 1e-3 is a number and --set wins over it"
    with pytest.raises(ValueError, match=r"^argument --set ppo\.lr: ppo\.lr=-1 is out of range"):
        config_from_args(parser.parse_args(["--config", str(tmp_path / "r.yaml"), "--set", "ppo.lr=-1"]))
    (tmp_path / "bad.yaml").write_text("ppo:\n  lr: -1\n")
    with pytest.raises(ValueError, match=r"bad\.yaml: ppo\.lr=-1 is out of range"):
        config_from_args(parser.parse_args(["--config", str(tmp_path / "bad.yaml")]))
    with pytest.raises(ValueError, match=r"^argument --set seed: seed=-2 is out of range"):
        config_from_args(parser.parse_args(["--set", "ppo.lr=1e-4", "--set", "seed=-2"]))
    with pytest.raises(ValueError, match=r"^argument --stop: stop\.minutes=-1"):
        config_from_args(parser.parse_args(["--stop", "minutes=-1"]))
    with pytest.raises(ValueError, match=r"^argument --set: 'ppo' must be KEY=VALUE"):
        config_from_args(parser.parse_args(["--set", "ppo"]))


def test_restore_of_a_module_built_otherwise_is_refused(tmp_path: Path) -> None:
    """Weights of a module built with other options load without error and then act differently: refused."""
    from rllib_encircle.cli.train import add_train_arguments

    parser = add_train_arguments(argparse.ArgumentParser())
    stage = "rllib_encircle/pretrained/table1_paper"
    (tmp_path / "relative.yaml").write_text("model:\n  obstacles_relative: true\n")
    same = config_from_args(parser.parse_args(["--restore", stage, "--out", str(tmp_path / "a")]))
    assert same.model.get("obstacles_relative", False) is False
    other = ["--config", str(tmp_path / "relative.yaml"), "--restore", stage, "--out", str(tmp_path / "b")]
    with pytest.raises(ValueError, match=r"--restore: .* was built with obstacles_relative=False \(the config: True\)"):
        config_from_args(parser.parse_args(other))
    (tmp_path / "fine.yaml").write_text("env:\n  noop_action: true\n  fine_actions: true\n")
    fine = ["--config", str(tmp_path / "fine.yaml"), "--restore", stage, "--out", str(tmp_path / "c")]
    with pytest.raises(
        ValueError, match=r"has 4 actions, the config's tasks 9 .*encircle imitate --init .* --actions fine"
    ):
        config_from_args(parser.parse_args(fine))


# ------------------------------------------------------------------------------------- real training


def _fixed_obs(n_robots: int) -> dict[str, np.ndarray]:
    """Per-robot observations (R = 20 x n_robots) from 20 random layouts of a fixed seed."""
    world = EncircleWorld(EnvConfig(n_robots=n_robots, n_obstacles=2), num_worlds=20, seed=123)
    obs = world.reset()
    rows = world.state.robot_active
    return {key: value[rows] for key, value in obs.items()}


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """Train 2 tiny iterations; continue the checkpoint on n = 3; record greedy actions; stop Ray."""
    ray = pytest.importorskip("ray")
    import torch

    from rllib_encircle.policies.learned import find_module_dir
    from rllib_encircle.training.algorithm import load_module_weights
    from rllib_encircle.training.curriculum import evaluate_module

    out = tmp_path_factory.mktemp("run")
    cfg = TrainConfig.from_dict(TINY)
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        first = build_ppo_config(cfg).build_algo()
        try:
            results = [first.train() for _ in range(2)]
            checkpoint = Path(first.save_to_path(str(out / "checkpoint")))
        finally:
            first.stop()
        cfg3 = cfg.replace(env=cfg.env.replace(n_robots=3))
        algo = build_ppo_config(cfg3).build_algo()
        try:
            fresh = {k: v.clone() for k, v in algo.get_module(MODULE_ID).state_dict().items()}
            load_module_weights(algo, str(find_module_dir(checkpoint)))
            module = algo.get_module(MODULE_ID)
            restored = module.state_dict()
            # What the runners sample the next update with: RLlib's own sync after a restore is
            # asynchronous and may be dropped while the sync of the algorithm's setup is in flight.
            runner_weights = algo.env_runner_group.foreach_env_runner(
                lambda r: {k: v.clone() for k, v in r.module[MODULE_ID].state_dict().items()},
                local_env_runner=False,
            )
            runners_match = [all(torch.equal(w[k], restored[k]) for k in w) for w in runner_weights]
            changed = any(not torch.equal(fresh[k], restored[k]) for k in fresh)
            obs = _fixed_obs(3)
            with torch.no_grad():
                logits = module.forward_inference({"obs": {k: torch.as_tensor(v) for k, v in obs.items()}})
            expected = logits["action_dist_inputs"].argmax(-1).numpy()
            sim_eval = evaluate_module(algo, MODULE_ID, cfg3.env, episodes=10, seed=0, iteration=1)
            runner_n = algo.env_runner_group.foreach_env_runner(
                lambda r: runner_task(r)[0].n_robots, local_env_runner=False
            )
        finally:
            algo.stop()
    finally:
        ray.shutdown()
    return {
        "results": results,
        "checkpoint": checkpoint,
        "changed": changed,
        "obs": obs,
        "expected": expected,
        "runner_n": runner_n,
        "runners_match": runners_match,
        "sim_eval": sim_eval,
    }


def test_custom_metrics_reach_train_and_eval_results(trained: dict) -> None:
    result = trained["results"][-1]
    for key in TRAIN_KEYS:
        assert key in result["env_runners"], (
            f"expected {key} in result['env_runners'], got {sorted(result['env_runners'])}"
        )
    assert result["env_runners"][cb.N_ROBOTS] == 2.0
    assert result["env_runners"][cb.N_OBSTACLES] == 2.0
    assert -10.0 < result["env_runners"][cb.MPR] < 0.0, "MPR is a per-robot, per-step reward (negative, small)"
    for r in trained["results"]:  # the simulator's greedy evaluation, every update (evaluation.interval 1)
        assert r["eval"]["episodes"] == 4 and 0.0 <= r["eval"]["success"] <= 1.0, r["eval"]
        assert r["eval"]["collision_free_success"] <= r["eval"]["success"]
    assert [r["training_iteration"] for r in trained["results"]] == [1, 2]
    checkpoint = trained["checkpoint"]
    assert (checkpoint / "learner_group" / "learner" / "rl_module" / MODULE_ID).is_dir()


def test_sim_evaluation_of_the_current_module(trained: dict) -> None:
    figures = trained["sim_eval"]
    assert figures["episodes"] == 10
    for key in ("success", "collision_free_success", "collision_rate", "mpr"):
        assert figures[key] is not None, f"expected {key} in {figures}"
    assert figures["collision_free_success"] <= figures["success"]


def test_restore_continues_on_a_new_task(trained: dict) -> None:
    assert trained["changed"], "restoring the checkpoint should replace the fresh module's weights"
    assert trained["runner_n"] == [3], f"the continued run's envs should run n=3, got {trained['runner_n']}"
    assert trained["runners_match"] == [True], "every env runner must sample with the restored weights at once"


def test_load_policy_without_ray_matches_trained_module(trained: dict) -> None:
    import ray

    from rllib_encircle.models.encircle_module import EncircleRLModule
    from rllib_encircle.policies.base import Policy
    from rllib_encircle.policies.learned import load_policy

    assert not ray.is_initialized()
    checkpoint = trained["checkpoint"]
    policy = load_policy(checkpoint)
    assert isinstance(policy, Policy) and isinstance(policy.module, EncircleRLModule)
    actions = policy.compute_actions(trained["obs"])
    np.testing.assert_array_equal(actions, trained["expected"], err_msg="greedy actions differ from the module's")
    # the module dir itself is accepted too
    module_dir = checkpoint / "learner_group" / "learner" / "rl_module" / MODULE_ID
    np.testing.assert_array_equal(load_policy(module_dir).compute_actions(trained["obs"]), actions)
    assert (policy.trained_max_robots, policy.trained_max_obstacles) == (8, 4)
    assert not ray.is_initialized(), "load_policy must not start Ray"


def test_load_policy_bad_paths(tmp_path: Path) -> None:
    from rllib_encircle.policies.learned import load_policy

    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_policy(tmp_path / "nope")
    with pytest.raises(ValueError, match="no RLModule checkpoint"):
        load_policy(tmp_path)
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(ValueError, match="is a file"):
        load_policy(tmp_path / "file.txt")


def test_reward_scaled_env_scales_rewards_only() -> None:
    from rllib_encircle.envs.rllib_env import EncircleMultiAgentEnv
    from rllib_encircle.training.scaled_env import RewardScaledEnv

    plain, scaled = EncircleMultiAgentEnv({"n_robots": 3}), RewardScaledEnv({"n_robots": 3, "reward_scale": 0.1})
    plain.reset(seed=4)
    scaled.reset(seed=4)
    actions = {agent: 0 for agent in plain.agents}
    _, r_plain, _, _, i_plain = plain.step(actions)
    _, r_scaled, _, _, i_scaled = scaled.step(actions)
    for agent in plain.agents:
        assert r_scaled[agent] == pytest.approx(0.1 * r_plain[agent])
        assert i_scaled[agent]["reward_terms"] == i_plain[agent]["reward_terms"], "infos must stay unscaled"
    with pytest.raises(ValueError, match="reward_scale"):
        RewardScaledEnv({"reward_scale": 0})
