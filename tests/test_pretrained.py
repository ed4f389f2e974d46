"""The shipped modules: each has a complete model card, loads safely, and still does what its card says on
episodes no card, training or selection used."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from rllib_encircle.cli import main
from rllib_encircle.evaluation import evaluate
from rllib_encircle.policies.learned import load_policy
from rllib_encircle.sim.config import EnvConfig

PRETRAINED = Path(__file__).resolve().parents[1] / "rllib_encircle" / "pretrained"
MODULES = sorted(p.parent for p in PRETRAINED.glob("*/module_state.pkl"))
CARD_KEYS = {"name", "recipe", "command", "init", "uses_controller", "task", "figures", "text"}
FIGURE_KEYS = {"success_rate", "collision_free_success_rate", "episodes", "seed", "command"}
TEST_EPISODES = 200
TEST_SEED = 20261221
"""Not the cards' seed (7001): new layouts for the same task."""


def _card(module_dir: Path) -> dict:
    return json.loads((module_dir / "card.json").read_text())


def test_at_most_five_modules_each_with_a_complete_card() -> None:
    assert 1 <= len(MODULES) <= 5, f"the modules behind the README's tables, at most 5: {MODULES}"
    for module_dir in MODULES:
        card = _card(module_dir)
        assert set(card) >= CARD_KEYS and set(card["figures"]) >= FIGURE_KEYS, (module_dir.name, sorted(card))
        assert card["name"] == module_dir.name and card["init"] in ("random", *(m.name for m in MODULES))
        assert isinstance(card["uses_controller"], bool) and len(card["text"]) > 40
        assert set(card["task"]) == {"n_robots", "n_obstacles", "target_speed"}
        figures = card["figures"]
        assert 0.0 <= figures["collision_free_success_rate"] <= figures["success_rate"] <= 1.0
        assert figures["episodes"] >= 500 and f"--seed {figures['seed']}" in figures["command"]
    size = sum(f.stat().st_size for f in PRETRAINED.rglob("*") if f.is_file())
    assert size < 5 * 2**20, f"the wheel ships {size / 2**20:.1f} MiB of modules; keep it under 5"


@pytest.mark.parametrize("module_dir", MODULES, ids=lambda p: p.name)
def test_a_shipped_module_does_on_fresh_episodes_what_its_card_says(module_dir: Path) -> None:
    card, stage = _card(module_dir), json.loads((module_dir / "config.json").read_text())
    env = EnvConfig.from_kwargs(**stage["env"])
    assert {k: getattr(env, k) for k in card["task"]} == card["task"], "the card's task is the module's own"
    result = evaluate(load_policy(module_dir), env, episodes=TEST_EPISODES, seed=TEST_SEED)
    # 3 standard errors of the difference between a 200- and a 500-episode estimate
    for measured, key in (
        (result.success_rate, "success_rate"),
        (result.collision_free_success_rate, "collision_free_success_rate"),
    ):
        p = min(max(card["figures"][key], 1.0 / 500), 1.0 - 1.0 / 500)
        margin = 3.0 * (p * (1.0 - p) * (1.0 / TEST_EPISODES + 1.0 / 500)) ** 0.5
        assert abs(measured - card["figures"][key]) <= margin, (module_dir.name, key, measured, card["figures"])


@pytest.mark.parametrize("module_dir", MODULES, ids=lambda p: p.name)
def test_encircle_eval_takes_frame_and_actions_from_the_module(module_dir: Path, tmp_path: Path) -> None:
    env = json.loads((module_dir / "config.json").read_text())["env"]
    argv = ["eval", "--checkpoint", str(module_dir), "--robots", str(env["n_robots"]), "--episodes", "10"]
    assert main([*argv, "--json", str(tmp_path / "out.json")]) == 0
    assert json.loads((tmp_path / "out.json").read_text())["episodes"] == 10
    if env["noop_action"]:  # without its config.json the 9-action module does not fit a 4-action task
        bare = tmp_path / "bare"
        shutil.copytree(module_dir, bare)
        (bare / "config.json").unlink()
        with pytest.raises(SystemExit) as err:
            main(["eval", "--checkpoint", str(bare), "--robots", "2", "--episodes", "2", "--frame", "target"])
        assert err.value.code == 2
