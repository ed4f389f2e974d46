"""``encircle eval --report obstacles`` and ``--hide-obstacles`` (``rllib_encircle.reports.obstacles``):
collisions of a policy with obstacles seen and hidden, and its agreement with the scripted controller on the
avoidance decisions."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rllib_encircle.evaluation import evaluate
from rllib_encircle.policies.base import BlindPolicy
from rllib_encircle.policies.checkpoint_info import task_config
from rllib_encircle.policies.learned import load_policy
from rllib_encircle.policies.scripted import ScriptedPolicy
from rllib_encircle.reports.obstacles import avoidance_agreement, collision_split, format_split
from rllib_encircle.sim.config import EnvConfig
from tests.test_results_tool import run_cli

ROOT = Path(__file__).resolve().parents[1]
MODULE = ROOT / "rllib_encircle" / "pretrained" / "table3_paper"  # 4 actions, target frame, n = 3 at v_T = 0.4
TASK = EnvConfig(n_robots=2, n_obstacles=2, target_speed=0.4, frame="target")


def test_the_controller_avoids_obstacles_only_when_it_sees_them() -> None:
    seen = collision_split(ScriptedPolicy(TASK), TASK, episodes=150, seed=3)
    blind = collision_split(BlindPolicy(ScriptedPolicy(TASK)), TASK, episodes=150, seed=3)
    assert seen.robot_obstacle <= 0.05, seen
    assert blind.robot_obstacle >= 0.2, blind
    assert seen.success >= 0.95 and blind.success >= 0.9, (seen, blind)
    assert blind.first_target_distance > TASK.encircle_radius + 0.2, "blind robots hit obstacles on the way in"


def test_the_controller_agrees_with_itself_everywhere() -> None:
    avoid, rest, share = avoidance_agreement(ScriptedPolicy(TASK), TASK, episodes=40, seed=3)
    assert (avoid, rest) == (1.0, 1.0)
    assert 0.01 < share < 0.2, share


def test_eval_report_on_a_shipped_module(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["eval", "--checkpoint", str(MODULE), "--robots", "2", "--target-speed", "0.4", "--episodes", "30"]
    done = run_cli(capsys, *argv, "--seed", "3", "--report", "obstacles")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.split("\nobstacles: 30 episodes side by side, seed 3\n")[1].splitlines()
    config = task_config(2, 2, 0.4, checkpoint=str(MODULE))
    policy = load_policy(MODULE)
    assert lines[0] == format_split("as it is", collision_split(policy, config, 30, 3))
    assert lines[1] == format_split("blind", collision_split(BlindPolicy(policy), config, 30, 3))
    assert "where the obstacles change its action" in lines[2] and len(lines) == 3
    controller = run_cli(capsys, "eval", "--robots", "2", "--episodes", "20", "--report", "obstacles")
    assert controller.returncode == 0, controller.stderr
    assert "as it is" in controller.stdout and "agreement" not in controller.stdout, "it agrees with itself"


def test_hide_obstacles_evaluates_the_blind_policy(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["eval", "--robots", "2", "--target-speed", "0.4", "--frame", "target", "--episodes", "40", "--seed", "3"]
    done = run_cli(capsys, *argv, "--hide-obstacles", "--json", tmp_path / "blind.json")
    assert done.returncode == 0, done.stderr
    assert "policy=scripted (obstacles hidden) n=2" in done.stdout
    blind = evaluate(BlindPolicy(ScriptedPolicy(TASK)), TASK, episodes=40, seed=3)
    seen = evaluate(ScriptedPolicy(TASK), TASK, episodes=40, seed=3)
    data = json.loads((tmp_path / "blind.json").read_text())
    assert data["collision_rate"] == blind.collision_rate > seen.collision_rate, "blind robots hit obstacles"
    assert data["mean_per_step_reward"] == blind.mean_per_step_reward
