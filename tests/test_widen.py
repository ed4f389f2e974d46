"""Widening a trained module's actions (``rllib_encircle.offline.widen``): four pushes continued with short ones.

Checked on a shipped four-action module (and a fresh five-action one): the widened module's logits are the old ones
at the old actions and their source rows lowered by the offset at the new ones, so its greedy actions do not
change; then through ``encircle imitate --init ... --actions fine``, whose output is a nine-action module dir.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rllib_encircle.offline.imitation import starting_policy
from rllib_encircle.offline.module_dir import build_module, write_module_dir
from rllib_encircle.offline.widen import action_roles, roles_of_size, widen_actions
from rllib_encircle.policies.learned import load_policy
from rllib_encircle.sim import EnvConfig
from rllib_encircle.sim.world import EncircleWorld

ROOT = Path(__file__).resolve().parents[1]
FOUR = ROOT / "rllib_encircle/pretrained/table3_paper"
TASK = EnvConfig(n_robots=4, n_obstacles=2, frame="target", target_speed=0.6)


@pytest.fixture(scope="module")
def noop_module(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A five-action module dir (four pushes and a no-op): no shipped module has that action set."""
    out = tmp_path_factory.mktemp("noop") / "module"
    write_module_dir(build_module(TASK.replace(noop_action=True), seed=3), out, {})
    return out


def _robot_obs(env: EnvConfig, worlds: int = 16, steps: int = 6) -> dict[str, np.ndarray]:
    """(R, ...) observations of the active robots, a few random steps into fresh episodes."""
    world = EncircleWorld(env, num_worlds=worlds, seed=2)
    obs = world.reset()
    rng = np.random.default_rng(0)
    for _ in range(steps):
        obs = world.step(rng.integers(0, 4, size=(worlds, env.max_robots))).obs
    return {key: value[world.state.robot_active] for key, value in obs.items()}


def test_action_roles_follow_the_action_table_order() -> None:
    assert action_roles(False, False) == ("full+x", "full-x", "full+y", "full-y")
    assert action_roles(True, True)[4:] == ("noop", "short+x", "short-x", "short+y", "short-y")
    assert action_roles(False, True)[4] == "short+x", "short pushes without the no-op start at row 4"
    assert [len(roles_of_size(n)) for n in (4, 5, 8, 9)] == [4, 5, 8, 9]
    with pytest.raises(ValueError, match="6 actions matches no action set"):
        roles_of_size(6)


@pytest.mark.parametrize(("noop", "fine"), [(True, False), (False, True), (True, True)])
def test_a_widened_four_action_module_keeps_its_logits_and_greedy_actions(noop: bool, fine: bool) -> None:
    old = load_policy(FOUR)
    assert old.n_actions == 4
    task = TASK.replace(noop_action=noop, fine_actions=fine)
    wide = widen_actions(old, task, offset=1.5)
    assert wide.n_actions == task.n_actions
    obs = _robot_obs(task)
    before, after = old.logits(obs), wide.logits(obs)  # (R, 4), (R, A)
    np.testing.assert_allclose(after[:, :4], before, atol=1e-5)
    roles = action_roles(noop, fine)
    if fine:
        start = roles.index("short+x")
        np.testing.assert_allclose(after[:, start : start + 4], before - 1.5, atol=1e-5)
    if noop:
        np.testing.assert_allclose(after[:, 4], before.mean(1) - 1.5, atol=1e-5)
    np.testing.assert_array_equal(wide.compute_actions(obs), old.compute_actions(obs))
    # Sampling: a short push starts at e^-1.5 of its full push's odds.
    if fine:
        p = np.exp(after - after.max(1, keepdims=True))
        np.testing.assert_allclose(p[:, start] / p[:, 0], np.exp(-1.5), rtol=1e-4)


def test_a_noop_module_widened_to_nine_actions_keeps_its_noop_row(noop_module: Path) -> None:
    old = load_policy(noop_module)
    assert old.n_actions == 5
    task = TASK.replace(noop_action=True, fine_actions=True)
    wide = widen_actions(old, task)
    obs = _robot_obs(task)
    before, after = old.logits(obs), wide.logits(obs)
    np.testing.assert_allclose(after[:, :5], before, atol=1e-5)
    np.testing.assert_allclose(after[:, 5:], before[:, :4] - 2.0, atol=1e-5)
    np.testing.assert_array_equal(wide.compute_actions(obs), old.compute_actions(obs))


def test_widening_refuses_a_narrower_set_and_a_negative_offset(noop_module: Path) -> None:
    noop = load_policy(noop_module)
    with pytest.raises(ValueError, match=r"lacks \['noop'\]; a module can only gain actions"):
        widen_actions(noop, TASK.replace(fine_actions=True))
    with pytest.raises(ValueError, match=r"offset=-1.0 is out of range \[0, inf\)"):
        widen_actions(load_policy(FOUR), TASK.replace(noop_action=True), offset=-1.0)
    assert starting_policy(TASK.replace(noop_action=True, fine_actions=True), FOUR).n_actions == 9


def test_imitate_continues_a_four_action_module_with_short_pushes(tmp_path: Path) -> None:
    out = tmp_path / "wide"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "rllib_encircle.cli",
            "imitate",
            "--init",
            str(FOUR),
            "--actions",
            "fine",
            "--robots",
            "3",
            "--target-speed",
            "0.6",
            "--episodes",
            "4",
            "--rounds",
            "1",
            "--epochs",
            "1",
            "--label-temperature",
            "0.3",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    clone = load_policy(out)
    assert clone.n_actions == 9
    config = json.loads((out / "config.json").read_text())
    assert config["env"]["fine_actions"] is True and config["env"]["noop_action"] is True
    assert json.loads((out / "imitation.json").read_text())["init"] == str(FOUR.resolve())
