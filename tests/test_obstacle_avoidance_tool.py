"""``tools/obstacle_avoidance.py``: collisions of a policy with obstacles seen and hidden, and its agreement
with the scripted controller on the avoidance decisions."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from rllib_encircle.policies.scripted import ScriptedPolicy
from rllib_encircle.sim.config import EnvConfig
from tests.test_curriculum_tools import load_tool

ROOT = Path(__file__).resolve().parents[1]
MODULE = ROOT / "rllib_encircle" / "pretrained" / "moving_teacher" / "stage07_n2_m2_v0.4"
tool = load_tool("obstacle_avoidance")
TASK = EnvConfig(n_robots=2, n_obstacles=2, target_speed=0.4, frame="target")


def test_the_controller_avoids_obstacles_only_when_it_sees_them() -> None:
    seen = tool.collision_split(ScriptedPolicy(TASK), TASK, episodes=150, seed=3)
    blind = tool.collision_split(tool.BlindPolicy(ScriptedPolicy(TASK)), TASK, episodes=150, seed=3)
    assert seen.robot_obstacle <= 0.05, seen
    assert blind.robot_obstacle >= 0.2, blind
    assert seen.success >= 0.95 and blind.success >= 0.9, (seen, blind)
    assert blind.first_target_distance > TASK.encircle_radius + 0.2, "blind robots hit obstacles on the way in"


def test_the_controller_agrees_with_itself_everywhere() -> None:
    avoid, rest, share = tool.avoidance_agreement(ScriptedPolicy(TASK), TASK, episodes=40, seed=3)
    assert (avoid, rest) == (1.0, 1.0)
    assert 0.01 < share < 0.2, share


def test_cli_on_a_shipped_module_and_a_bad_path() -> None:
    script = str(ROOT / "tools" / "obstacle_avoidance.py")
    run = [sys.executable, script, str(MODULE), "--robots", "2", "--target-speed", "0.4", "--episodes", "30"]
    out = subprocess.run(run, capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert any(line.strip().startswith("as it is") for line in lines)
    assert any(line.strip().startswith("blind") for line in lines)
    assert any("where the obstacles change its action" in line for line in lines)
    bad = subprocess.run([sys.executable, script, "no/such/module"], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and "no/such/module" in bad.stderr and "Traceback" not in bad.stderr
