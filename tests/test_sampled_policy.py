"""Sampled actions of a trained policy: the softmax's frequencies, seeded, and ``encircle eval --sample``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rllib_encircle.cli import main
from rllib_encircle.evaluation import evaluate
from rllib_encircle.policies.checkpoint_info import task_config
from rllib_encircle.policies.learned import SampledPolicy, load_policy, sample_actions

STAGE = Path(__file__).resolve().parents[1] / "rllib_encircle" / "pretrained" / "table1_paper"  # n = 2, 4 actions


def test_sample_actions_follow_the_softmax() -> None:
    logits = np.log(np.array([[0.1, 0.2, 0.3, 0.4], [0.97, 0.01, 0.01, 0.01]]))  # (2, 4)
    draws = 40_000
    actions = sample_actions(np.repeat(logits, draws, axis=0), np.random.default_rng(0)).reshape(2, draws)
    freq = np.stack([np.bincount(row, minlength=4) / draws for row in actions])  # (2, 4)
    # 4 standard errors of a frequency near 0.5 over 40k draws is 0.01.
    np.testing.assert_allclose(freq, np.exp(logits), atol=0.01)
    assert actions.min() >= 0 and actions.max() <= 3


def test_sample_actions_never_pick_an_impossible_action() -> None:
    logits = np.array([[0.0, -1e9, 0.0, -1e9, -1e9]] * 5_000)  # (5000, 5)
    actions = sample_actions(logits, np.random.default_rng(1))
    assert set(np.unique(actions)) == {0, 2}


def test_sampled_policy_is_seeded_and_differs_from_greedy() -> None:
    env = task_config(2, 2, 0.0, checkpoint=str(STAGE))  # its training task: frame and actions from config.json
    greedy = load_policy(STAGE)
    runs = [evaluate(SampledPolicy(greedy, seed=3), env, episodes=40, seed=11) for _ in range(2)]
    np.testing.assert_array_equal(runs[0].per_step_reward, runs[1].per_step_reward)
    argmax = evaluate(greedy, env, episodes=40, seed=11)
    assert not np.array_equal(argmax.per_step_reward, runs[0].per_step_reward)
    assert runs[0].success_rate >= 0.6  # a trained n = 2 policy still encircles when it samples


def test_eval_sample_flag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sampled.json"
    argv = ["eval", "--checkpoint", str(STAGE), "--robots", "2", "--episodes", "20", "--sample", "--json", str(out)]
    assert main(argv) == 0
    assert "(sampled actions)" in capsys.readouterr().out
    assert json.loads(out.read_text())["episodes"] == 20


def test_sample_needs_a_checkpoint(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["eval", "--policy", "scripted", "--sample", "--episodes", "2"])
    assert exc.value.code == 2
    assert "argument --sample: only a trained policy (--checkpoint PATH) can be sampled" in capsys.readouterr().err
