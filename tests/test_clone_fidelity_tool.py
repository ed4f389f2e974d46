"""``tools/clone_fidelity.py``: fresh modules of several shapes fitted on the same controller episodes, and
their held-out agreement with the controller."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rllib_encircle.policies.scripted import ScriptedPolicy
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.training.imitation import build_module, collect
from tests.test_curriculum_tools import load_tool

ROOT = Path(__file__).resolve().parents[1]
tool = load_tool("clone_fidelity")
TASK = EnvConfig(n_robots=2, n_obstacles=2, target_speed=0.4, frame="target")


def test_agreement_counts_the_rows_where_the_greedy_action_is_the_label() -> None:
    data, _ = collect(None, TASK, episodes=10, seed=1, gamma=0.99, reward_scale=0.1, find_avoidance=True)
    module = build_module(TASK, seed=0)
    overall, avoid, regret = tool.agreement(module, data, chunk=37)  # chunks that do not divide the rows
    import torch

    with torch.no_grad():
        logits = module.forward_inference({"obs": {k: torch.from_numpy(v) for k, v in data.obs.items()}})
    greedy = logits["action_dist_inputs"].argmax(-1).numpy()
    assert overall == pytest.approx(float((greedy == data.actions).mean()))
    assert avoid == pytest.approx(float((greedy == data.actions)[data.avoid].mean()))
    # regret: the plan cost the greedy action gives up, 0 on the rows where it is the controller's action
    lost = data.costs[np.arange(len(data)), greedy] - data.costs.min(axis=1)
    assert regret == pytest.approx(float(lost.mean())) and regret > 0.0
    assert (lost[greedy == data.actions] == 0).all() and (lost[greedy != data.actions] >= 0).all()
    # The controller's labels are its own actions: relabelling agrees everywhere.
    np.testing.assert_array_equal(ScriptedPolicy(TASK).compute_actions(data.obs), data.actions)


def test_every_shape_is_fitted_on_the_same_rows_and_learns() -> None:
    shapes = [("paper", {}), ("wide", {"process_hidden": 64, "obstacle_hidden": 20})]
    paper, wide = tool.measure(shapes, TASK, episodes=40, test_episodes=20, epochs=6, seed=0, minibatch_size=256)
    assert (paper.name, wide.name) == ("paper", "wide")
    assert wide.parameters > paper.parameters
    for r in (paper, wide):
        assert 0.4 < r.train_agreement <= 1.0, r  # a uniform guess over four actions: 0.25
        assert 0.4 < r.test_agreement <= 1.0, r
        assert 0.0 <= r.test_avoidance_agreement <= 1.0, r
        assert r.test_regret >= 0.0, r
        assert 0.0 <= r.test_success <= 1.0, r
    again = tool.measure(shapes[:1], TASK, episodes=40, test_episodes=20, epochs=6, seed=0, minibatch_size=256)[0]
    assert again.test_agreement == paper.test_agreement, "seeded: the same rows, order and weights"


def test_cli_prints_a_row_per_shape_and_rejects_a_bad_shape() -> None:
    script = str(ROOT / "tools" / "clone_fidelity.py")
    run = [sys.executable, script, "--robots", "2", "--target-speed", "0.4", "--episodes", "6", "--test-episodes", "4"]
    out = subprocess.run([*run, "--epochs", "1", "--shape", "paper", "--shape", "narrow:head_hidden=16"],
                         capture_output=True, text=True, cwd=ROOT)  # fmt: skip
    assert out.returncode == 0, out.stderr
    rows = [line.split()[0] for line in out.stdout.splitlines()[2:]]
    assert rows == ["paper", "narrow"]
    assert "4 actions (four)" in out.stdout.splitlines()[0]
    fine = subprocess.run([*run, "--epochs", "1", "--actions", "fine"], capture_output=True, text=True, cwd=ROOT)
    assert fine.returncode == 0, fine.stderr
    assert "9 actions (fine)" in fine.stdout.splitlines()[0] and fine.stdout.splitlines()[2].split()[0] == "paper"
    bad = subprocess.run([*run, "--shape", "x:no_such_size=3"], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and "no_such_size" in bad.stderr and "Traceback" not in bad.stderr


def test_a_shape_can_set_its_fits_label_temperature() -> None:
    assert tool.parse_shape("soft:label_temperature=0.2,head_hidden=16") == (
        "soft",
        {"label_temperature": 0.2, "head_hidden": 16},
    )
    with pytest.raises(Exception, match=r"label_temperature=-1 is out of range \[0.0, 100.0\]"):
        tool.parse_shape("soft:label_temperature=-1")
    shapes = [("hard", {}), ("zero", {"label_temperature": 0.0}), ("hot", {"label_temperature": 100.0})]
    hard, zero, hot = tool.measure(shapes, TASK, episodes=20, test_episodes=10, epochs=4, seed=0, minibatch_size=128)
    # the same rows, order and start weights: an explicit 0 is the default fit, a hot target another one
    assert (zero.train_agreement, zero.test_regret) == (hard.train_agreement, hard.test_regret)
    assert (hot.train_agreement, hot.test_regret) != (hard.train_agreement, hard.test_regret)
