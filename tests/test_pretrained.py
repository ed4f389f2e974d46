"""The shipped pretrained modules load safely and still do what docs/RESULTS.md says they do."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rllib_encircle.evaluation import evaluate
from rllib_encircle.policies.learned import SampledPolicy, load_policy
from rllib_encircle.sim.config import EnvConfig

PRETRAINED = Path(__file__).resolve().parents[1] / "rllib_encircle" / "pretrained"
STAGES = sorted(p for p in PRETRAINED.glob("*/stage*") if p.is_dir())
PASS_MARGIN = 0.08
"""A stage passed at >= 90 % on 100 episodes; on 200 new ones it must still reach 90 % minus this margin,
evaluated as it passed (greedy, or sampled where its config.json says ``"explore": true``)."""


def test_there_are_pretrained_modules() -> None:
    assert STAGES, f"no pretrained stage under {PRETRAINED}"


@pytest.mark.parametrize("stage_dir", STAGES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_pretrained_stage_encircles_its_task(stage_dir: Path) -> None:
    stage = json.loads((stage_dir / "config.json").read_text())
    env = EnvConfig.from_kwargs(**stage["env"])
    assert stage_dir.name.startswith("stage") and f"_n{env.n_robots}_" in stage_dir.name
    policy = load_policy(stage_dir)
    if stage.get("explore", False):  # passed on sampled-action evaluation: tested the same way
        policy = SampledPolicy(policy, seed=5)
    result = evaluate(policy, env, episodes=200, seed=20261213)
    assert result.success_rate >= 0.9 - PASS_MARGIN, (stage_dir.name, result.success_rate)


@pytest.mark.parametrize("stage_dir", STAGES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_encircle_eval_takes_frame_and_actions_from_the_stage(stage_dir: Path, tmp_path: Path) -> None:
    import shutil

    from rllib_encircle.cli import main

    env = json.loads((stage_dir / "config.json").read_text())["env"]
    argv = ["eval", "--checkpoint", str(stage_dir), "--robots", str(env["n_robots"]), "--episodes", "10"]
    assert main([*argv, "--json", str(tmp_path / "out.json")]) == 0
    assert json.loads((tmp_path / "out.json").read_text())["episodes"] == 10
    if env["noop_action"]:  # without its config.json the 5-action module does not fit a 4-action task
        bare = tmp_path / "bare"
        shutil.copytree(stage_dir, bare)
        (bare / "config.json").unlink()
        with pytest.raises(SystemExit) as err:
            main(["eval", "--checkpoint", str(bare), "--robots", "2", "--episodes", "2", "--frame", "target"])
        assert err.value.code == 2
