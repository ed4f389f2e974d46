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
DOCUMENTED_SUCCESS = {
    "stationary/stage00_n2_m2_v0.0": 0.980,
    "stationary_noop/stage00_n2_m2_v0.0": 0.928,
    "stationary_noop/stage01_n3_m2_v0.0": 0.920,
    "stationary_sampled/stage00_n2_m2_v0.0": 0.928,
    "stationary_sampled/stage01_n3_m2_v0.0": 0.986,
    "stationary_sampled/stage02_n4_m2_v0.0": 0.842,
    "stationary_rehearsal/stage03_n5_m2_v0.0": 0.820,
    "generalization/stage00_n2_m2_v0.4": 0.952,
    "generalization/stage01_n3_m2_v0.4": 0.904,
    "imitation/stage00_n2_m2_v0.0": 0.998,
    "imitation/stage01_n3_m2_v0.0": 0.988,
    "imitation/stage02_n4_m2_v0.0": 0.986,
    "imitation/stage03_n5_m2_v0.0": 0.984,
    "imitation/stage04_n6_m2_v0.0": 0.970,
    "imitation/stage05_n7_m2_v0.0": 0.964,
    "imitation/stage06_n8_m2_v0.0": 0.922,
    "stationary_teacher/stage06_n8_m2_v0.0": 0.956,
    "moving_imitation/stage00_n2_m2_v0.2": 1.000,
    "moving_imitation/stage01_n3_m2_v0.2": 0.994,
    "moving_imitation/stage02_n4_m2_v0.2": 0.992,
    "moving_imitation/stage03_n5_m2_v0.2": 0.976,
    "moving_imitation/stage04_n6_m2_v0.2": 0.944,
    "moving_imitation/stage05_n7_m2_v0.2": 0.918,
    "moving_teacher/stage06_n8_m2_v0.2": 0.926,
    "moving_teacher/stage07_n2_m2_v0.4": 1.000,
    "moving_teacher/stage08_n3_m2_v0.4": 0.994,
    "moving_teacher/stage09_n4_m2_v0.4": 0.952,
    "moving_teacher/stage10_n5_m2_v0.4": 0.926,
    "moving_teacher/stage11_n6_m2_v0.4": 0.864,
    "moving_teacher/stage12_n7_m2_v0.4": 0.870,
    "moving_teacher/stage14_n2_m2_v0.6": 0.998,
    "moving_teacher/stage15_n3_m2_v0.6": 0.974,
    "moving_teacher/stage16_n4_m2_v0.6": 0.926,
    "moving_teacher_wide/stage07_n2_m2_v0.4": 0.998,
    "moving_teacher_wide/stage08_n3_m2_v0.4": 0.974,
    "moving_teacher_wide/stage09_n4_m2_v0.4": 0.928,
    "moving_teacher_wide/stage10_n5_m2_v0.4": 0.916,
    "moving_teacher_fine/stage14_n2_m2_v0.6": 0.998,
    "moving_teacher_fine/stage15_n3_m2_v0.6": 0.990,
    "moving_teacher_fine/stage16_n4_m2_v0.6": 0.990,
    "moving_teacher_fine/stage17_n5_m2_v0.6": 0.978,
    "moving_teacher_fine/stage18_n6_m2_v0.6": 0.912,
    "moving_teacher_bisector/stage14_n2_m2_v0.6": 1.000,
    "moving_teacher_bisector/stage15_n3_m2_v0.6": 1.000,
    "moving_teacher_bisector/stage16_n4_m2_v0.6": 0.990,
    "moving_teacher_bisector/stage17_n5_m2_v0.6": 0.984,
    "moving_teacher_bisector/stage19_n7_m2_v0.6": 0.858,
    "moving_teacher_bisector/stage20_n8_m2_v0.6": 0.716,
    "moving_teacher_bisector_gatv2/stage13_n8_m2_v0.4": 0.982,
    "moving_teacher_bisector_gatv2/stage18_n6_m2_v0.6": 0.948,
    "moving_teacher_bisector_gatv2/stage19_n7_m2_v0.6": 0.928,
    "moving_teacher_bisector_gatv2/stage20_n8_m2_v0.6": 0.894,
    "moving_teacher_bisector_gatv2_s0/stage06_n8_m2_v0.2": 0.998,
    "moving_teacher_bisector_gatv2_s0/stage13_n8_m2_v0.4": 0.986,
    "moving_teacher_bisector_gatv2_s0/stage20_n8_m2_v0.6": 0.886,
    "moving_teacher_bisector_gatv2_n8_touch/stage20_n8_m2_v0.6": 0.906,
    "moving_teacher_bisector_gatv2_n8_touch2/stage20_n8_m2_v0.6": 0.948,
    "moving_teacher_bisector_gatv2_n8_strong/stage20_n8_m2_v0.6": 0.942,
    "moving_teacher_bisector_gatv2_n8_best/stage20_n8_m2_v0.6": 0.952,
    "generalization_imitation/stage00_n2_m2_v0.4": 1.000,
    "generalization_imitation/stage01_n3_m2_v0.4": 0.986,
    "generalization_imitation/stage02_n4_m2_v0.4": 0.980,
    "generalization_imitation/stage03_n5_m2_v0.4": 0.946,
    "generalization_fine/stage00_n2_m2_v0.4": 1.000,
    "generalization_fine/stage01_n3_m2_v0.4": 0.994,
    "generalization_fine/stage02_n4_m2_v0.4": 0.994,
    "generalization_fine/stage03_n5_m2_v0.4": 0.968,
    "generalization_bisector/stage00_n2_m2_v0.4": 1.000,
    "generalization_bisector/stage01_n3_m2_v0.4": 1.000,
    "generalization_bisector/stage02_n4_m2_v0.4": 1.000,
    "generalization_bisector/stage03_n5_m2_v0.4": 0.994,
    "generalization_bisector_n5_longer/stage03_n5_m2_v0.4": 1.000,
    "generalization_bisector_gatv2/stage00_n2_m2_v0.4": 1.000,
    "generalization_bisector_gatv2/stage01_n3_m2_v0.4": 1.000,
    "generalization_bisector_gatv2/stage02_n4_m2_v0.4": 0.998,
    "generalization_bisector_gatv2/stage03_n5_m2_v0.4": 0.998,
}
"""S% of each shipped module on 500 episodes of its task, seed 0, evaluated as its stage passed (greedy, or
sampled where config.json says ``"explore": true``): the figures of docs/RESULTS.md and
``rllib_encircle/pretrained/README.md``. A stage passes at >= 90 % on only 100 episodes, so a module's
true rate can sit below 90 % (stationary_sampled n = 4 passed with 90/100 and scores 84.2 % on 500)."""
TEST_EPISODES = 200


def test_there_are_pretrained_modules() -> None:
    assert STAGES, f"no pretrained stage under {PRETRAINED}"
    names = {f"{p.parent.name}/{p.name}" for p in STAGES}
    assert names == set(DOCUMENTED_SUCCESS), "every shipped module has its documented figure, and only those"


@pytest.mark.parametrize("stage_dir", STAGES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_pretrained_stage_encircles_its_task(stage_dir: Path) -> None:
    stage = json.loads((stage_dir / "config.json").read_text())
    env = EnvConfig.from_kwargs(**stage["env"])
    assert stage_dir.name.startswith("stage") and f"_n{env.n_robots}_" in stage_dir.name
    policy = load_policy(stage_dir)
    if stage.get("explore", False):  # passed on sampled-action evaluation: tested the same way
        policy = SampledPolicy(policy, seed=5)
    result = evaluate(policy, env, episodes=TEST_EPISODES, seed=20261213)
    # New episodes: the rate may differ from the documented one by chance; 3 standard errors of the
    # difference between a 200- and a 500-episode estimate is 0.03-0.09 here.
    documented = DOCUMENTED_SUCCESS[f"{stage_dir.parent.name}/{stage_dir.name}"]
    p = min(documented, 1.0 - 1.0 / 500)  # 500 of 500 is no proof of a rate of 1: at most one miss in 500
    margin = 3.0 * (p * (1.0 - p) * (1.0 / TEST_EPISODES + 1.0 / 500)) ** 0.5
    assert result.success_rate >= documented - margin, (stage_dir.name, result.success_rate, documented, margin)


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
