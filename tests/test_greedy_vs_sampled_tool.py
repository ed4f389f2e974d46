"""``tools/greedy_vs_sampled.py``: greedy and sampled success of one policy, with the outcome split."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from rllib_encircle.evaluation import EvalResult, evaluate
from rllib_encircle.policies.learned import SampledPolicy, load_policy
from rllib_encircle.sim.config import EnvConfig
from tests.test_curriculum_tools import load_tool

ROOT = Path(__file__).resolve().parents[1]
MODULE = ROOT / "rllib_encircle" / "pretrained" / "stationary" / "stage00_n2_m2_v0.0"
greedy_vs_sampled = load_tool("greedy_vs_sampled")


def _result(success: list[bool], collided: list[bool], length: list[int], hard: list[bool] | None = None) -> EvalResult:
    e = len(success)
    return EvalResult(
        success_rate=float(np.mean(success)),
        collision_free_success_rate=0.0,
        mean_per_step_reward=0.0,
        mean_episode_length=0.0,
        collision_rate=float(np.mean(collided)),
        episodes=e,
        config=EnvConfig(),
        success=np.array(success),
        collided=np.array(collided),
        length=np.array(length),
        per_step_reward=np.zeros(e),
        obstacle_on_circle=np.zeros(e, bool) if hard is None else np.array(hard),
    )


def test_outcome_split_on_hand_made_episodes() -> None:
    # 3 failures (2 collided), 5 successes (1 collided) of lengths 10, 12, 20, 30, 40.
    res = _result(
        [False, False, False, True, True, True, True, True],
        [True, True, False, True, False, False, False, False],
        [50, 50, 50, 10, 12, 20, 30, 40],
        [True, True, False, True, False, False, False, False],
    )
    split = greedy_vs_sampled.outcome_split(res)
    assert split["failed_collided"] == 2 / 3 and split["success_collided"] == 1 / 5
    assert split["success_median_steps"] == 20.0
    assert split["success_p90_steps"] == 36.0  # linear between 30 and 40 at 0.9 * 4 = 3.6
    assert split["obstacle_on_circle"] == 3 / 8 and split["obstacle_on_circle_success"] == 1 / 3
    none_won = greedy_vs_sampled.outcome_split(_result([False, False], [True, False], [50, 50]))
    assert none_won["failed_collided"] == 0.5 and math.isnan(none_won["success_median_steps"])
    assert none_won["obstacle_on_circle"] == 0.0 and math.isnan(none_won["obstacle_on_circle_success"])


def test_tool_prints_both_modes_with_the_split_of_the_same_episodes() -> None:
    command = [
        sys.executable,
        str(ROOT / "tools" / "greedy_vs_sampled.py"),
        str(MODULE),
        "--robots",
        "2",
        "--episodes",
        "40",
        "--seed",
        "5",
    ]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    assert [line.split()[0] for line in lines[::2]] == ["greedy", "sampled"] and len(lines) == 4
    config = EnvConfig(n_robots=2, n_obstacles=2, frame="target")
    greedy = load_policy(MODULE)
    for line, split_line, policy in zip(lines[::2], lines[1::2], (greedy, SampledPolicy(greedy, 5)), strict=True):
        res = evaluate(policy, config, episodes=40, seed=5)
        assert f"S%={100 * res.success_rate:5.1f}" in line
        split = greedy_vs_sampled.outcome_split(res)
        shown = [float("nan" if x == "n/a" else x) for x in re.findall(r"(n/a|[\d.]+) % of", split_line)]
        expected = [100 * split["failed_collided"], 100 * split["success_collided"], 100 * split["obstacle_on_circle"]]
        assert np.allclose(shown, expected, atol=0.05, equal_nan=True)
        hard = re.search(r"S%=\s*(n/a|[\d.]+)$", split_line).group(1)
        assert np.allclose(
            float("nan" if hard == "n/a" else hard),
            100 * split["obstacle_on_circle_success"],
            atol=0.05,
            equal_nan=True,
        )
