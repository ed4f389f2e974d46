"""``encircle sharpen``: every logit times the factor, greedy actions kept, sampled episodes closer to greedy."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rllib_encircle.cli import main
from rllib_encircle.evaluation import evaluate
from rllib_encircle.policies.learned import SampledPolicy, load_policy
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.world import EncircleWorld
from rllib_encircle.training.sharpen import SHARPEN_FILE, check_factor, write_sharpened

PRETRAINED = Path(__file__).resolve().parents[1] / "rllib_encircle" / "pretrained"
N8 = PRETRAINED / "moving_teacher_bisector_gatv2_s0" / "stage20_n8_m2_v0.6"


def stage_env(module_dir: Path) -> EnvConfig:
    """The task a shipped stage module was trained on."""
    return EnvConfig.from_kwargs(**json.loads((module_dir / "config.json").read_text())["env"])


def robot_rows(env: EnvConfig, seed: int) -> dict[str, np.ndarray]:
    """The (B * n, ...) robot observations of 4 fresh worlds."""
    obs = EncircleWorld(env, seed=seed, num_worlds=4).reset()
    return {key: value.reshape(-1, *value.shape[2:]) for key, value in obs.items()}


@pytest.mark.parametrize("factor", [0.5, 4.0])
def test_logits_scale_by_the_factor_and_greedy_actions_stay(tmp_path: Path, factor: float) -> None:
    out = write_sharpened(N8, tmp_path / "sharp", factor)
    source, sharp = load_policy(N8), load_policy(out)
    rows = robot_rows(stage_env(N8), seed=5)
    before, after = source.logits(rows), sharp.logits(rows)  # (32, 9)
    assert before.shape == (32, 9)
    np.testing.assert_allclose(after, factor * before, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(sharp.compute_actions(rows), source.compute_actions(rows))
    record = json.loads((out / SHARPEN_FILE).read_text())
    assert record == {"source": str(N8.resolve()), "factor": factor}
    assert json.loads((out / "config.json").read_text()) == json.loads((N8 / "config.json").read_text())


def test_sharpening_lifts_sampled_success_at_n8_and_keeps_greedy(tmp_path: Path) -> None:
    """The n = 8, v_T = 0.6 module: 500 episodes give 5.6 % sampled, 73.8 % sampled x4, 88.6 % greedy."""
    env = stage_env(N8)
    out = write_sharpened(N8, tmp_path / "sharp", 4.0)
    source, sharp = load_policy(N8), load_policy(out)
    soft = evaluate(SampledPolicy(source, seed=0), env, episodes=100, seed=0).success_rate
    sharper = evaluate(SampledPolicy(sharp, seed=0), env, episodes=100, seed=0).success_rate
    greedy = evaluate(source, env, episodes=100, seed=0)
    assert soft < 0.2 and sharper > soft + 0.4
    np.testing.assert_array_equal(evaluate(sharp, env, episodes=100, seed=0).success, greedy.success)


@pytest.mark.parametrize("bad", [0.0, -1.0, 101.0, math.inf, math.nan, True])
def test_bad_factors_are_refused_with_the_range(bad: float) -> None:
    with pytest.raises(ValueError, match=r"factor.*\(0, 100\]"):
        check_factor(bad)


def test_cli_writes_a_module_that_eval_reads(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "n8_x4"
    assert main(["sharpen", str(N8), "--out", str(out), "--factor", "4"]) == 0
    assert f"sharpened x4: {out.resolve()}" in capsys.readouterr().out
    assert main(["eval", "--checkpoint", str(out), "--episodes", "20", "--json", str(tmp_path / "e.json")]) == 0
    result = json.loads((tmp_path / "e.json").read_text())
    assert result["episodes"] == 20
    assert not list(tmp_path.glob(".*.tmp")), "the temp dir is renamed into place"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--factor", "0"], "--factor=0.0 is out of range (0, 100]"),
        (["--factor", "abc"], "--factor must be a number in (0, 100], got 'abc'"),
        (["--factor", "2", "--out", "SOURCE"], "is the source module dir"),
    ],
)
def test_cli_errors_name_the_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    out = ["--out", str(tmp_path / "x")] if "--out" not in argv else []
    args = ["sharpen", str(N8), *out, *[str(N8) if a == "SOURCE" else a for a in argv]]
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
