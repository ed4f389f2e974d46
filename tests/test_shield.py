"""The safety filter predicts the simulator's own motion, keeps a policy's safe actions, and turns robots away
from contacts that the policy alone makes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rllib_encircle.cli import main
from rllib_encircle.episode_log.reader import read_episode, read_metadata
from rllib_encircle.evaluation import evaluate, flatten_robots
from rllib_encircle.policies.learned import load_policy
from rllib_encircle.policies.shield import Shield, ShieldedPolicy, ShieldParams
from rllib_encircle.sim import EncircleWorld, EnvConfig
from rllib_encircle.sim.physics import action_table

MODULE = "rllib_encircle/pretrained/table2_best"  # v_T = 0.6, m = 3: 37 of 100 episodes collide alone, 14 filtered


class Constant:
    """Every robot always takes one action."""

    def __init__(self, action: int) -> None:
        self.action = action

    def compute_actions(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.full(obs["robots"].shape[0], self.action, np.int64)


def lone_robot_world(config: EnvConfig, speed: float) -> EncircleWorld:
    """One world: robot 0 at (-0.5, 0) moving at ``speed`` along +x toward an obstacle at (0, 0); robot 1 far off."""
    world = EncircleWorld(config, num_worlds=1, seed=0)
    world.reset()
    state = world.state.copy()
    state.robot_pos[0, :2] = [[-0.5, 0.0], [-0.6, 0.8]]
    state.robot_vel[0, :2] = [[speed, 0.0], [0.0, 0.0]]
    state.obstacle_pos[0, 0] = [0.0, 0.0]
    state.obstacle_pos[0, 1] = [0.8, -0.8]
    state.target_pos[0] = [0.0, 0.6]
    world.load_state(state)
    return world


def test_the_predicted_first_step_is_the_simulators_own_for_every_action() -> None:
    config = EnvConfig(n_robots=2, n_obstacles=2, frame="world", noop_action=True, fine_actions=True)
    shield = Shield(config)
    for action in range(config.n_actions):
        world = lone_robot_world(config, speed=0.6)
        obs = world.observe()
        robot_obs = flatten_robots(obs, world.state.robot_active)
        path = shield._own_path(robot_obs["robots"][:1, 0, 2:4], robot_obs["robots"][:1, 0, 0:2], 1)  # (1, A, 1, 2)
        actions = np.full((1, config.max_robots), 4)  # the others take the no-op
        actions[0, 0] = action
        world.step(actions)
        assert np.allclose(path[0, action, 0], world.state.robot_pos[0, 0], atol=1e-6), action
        assert action_table(config).shape[0] == config.n_actions


def test_a_robot_driven_at_an_obstacle_stops_short_of_it_with_the_shield_and_hits_it_without() -> None:
    config = EnvConfig(n_robots=2, n_obstacles=2, frame="world")
    for shielded, expect_contact in [(False, True), (True, False)]:
        world = lone_robot_world(config, speed=1.0)
        policy = Constant(0)  # +x, full force, straight at the obstacle
        acting = ShieldedPolicy(policy, config) if shielded else policy
        obs, touched = world.observe(), False
        for _ in range(20):
            rows = world.state.robot_active
            actions = np.zeros(rows.shape, np.int64)
            actions[rows] = acting.compute_actions(flatten_robots(obs, rows))
            result = world.step(actions)
            obs = result.obs
            touched |= bool(result.terms.obstacle_contact[0, 0])
        assert touched == expect_contact
    assert isinstance(acting, ShieldedPolicy) and acting.override_rate > 0


def test_far_from_everything_the_shield_keeps_every_action_of_the_policy() -> None:
    config = EnvConfig(n_robots=2, n_obstacles=2, frame="world")
    world = lone_robot_world(config, speed=0.0)
    world.state.robot_pos[0, 0] = [-0.9, -0.2]  # 0.7 m from the nearest obstacle, 1 m from the other robot
    obs = flatten_robots(world.observe(), world.state.robot_active)
    for action in range(config.n_actions):
        shielded = ShieldedPolicy(Constant(action), config)
        assert shielded.compute_actions(obs).tolist() == [action, action]
        assert shielded.overrides == 0 and shielded.decisions == 2


def test_the_shield_cuts_the_contacts_of_a_shipped_module() -> None:
    policy = load_policy(MODULE)
    with open(f"{MODULE}/config.json", encoding="utf-8") as f:
        config = EnvConfig.from_kwargs(**json.load(f)["env"]).replace(n_obstacles=3)
    alone = evaluate(policy, config, episodes=100, seed=31)
    shielded = ShieldedPolicy(policy, config)
    filtered = evaluate(shielded, config, episodes=100, seed=31)
    assert alone.collision_rate >= 0.25, f"the test needs contacts to cut, got {alone.collision_rate}"
    assert filtered.collision_rate < alone.collision_rate / 2, (filtered.collision_rate, alone.collision_rate)
    assert filtered.collision_free_success_rate > alone.collision_free_success_rate + 0.1
    assert 0.0 < shielded.override_rate < 0.2


def test_eval_shield_writes_its_settings_and_override_rate(tmp_path, capsys) -> None:
    out = tmp_path / "m.json"
    code = main(
        ["eval", "--policy", "scripted", "--robots", "3", "--episodes", "4", "--shield",
         "--shield-param", "robot_margin=0.02", "--json", str(out)]
    )  # fmt: skip
    assert code == 0
    assert "shield (obstacle_horizon=3 obstacle_margin=0 robot_horizon=1 robot_margin=0.02)" in capsys.readouterr().out
    shield = json.loads(out.read_text())["shield"]
    assert shield["robot_margin"] == 0.02 and 0.0 <= shield["override_rate"] <= 1.0


def test_shield_params_refuse_unknown_keys_and_bad_values() -> None:
    with pytest.raises(ValueError, match=r"unknown --shield-param keys: \['horizon'\]"):
        ShieldParams.from_dict({"horizon": 2}, "--shield-param")
    with pytest.raises(ValueError, match=r"obstacle_margin=-1 is out of range"):
        ShieldParams.from_dict({"obstacle_margin": -1})


def test_rollout_shield_records_the_filtered_policy_in_each_mcap_file(tmp_path) -> None:
    out = tmp_path / "rollouts"
    argv = ["rollout", "--policy", "scripted", "--robots", "3", "--episodes", "2", "--shield", "--out", str(out)]
    assert main(argv) == 0
    files = sorted(out.glob("*.mcap"))
    assert len(files) == 2
    for path in files:
        meta = read_metadata(path)["episode"]
        assert meta["policy"].startswith("scripted shield (obstacle_horizon=3"), meta["policy"]
        assert read_episode(path).outcome.length > 0
