"""``encircle average``: the tensor-by-tensor mean of several modules' weights, as a module dir eval reads."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from rllib_encircle.cli import main
from rllib_encircle.evaluation import evaluate
from rllib_encircle.policies.learned import load_policy
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.training.average import AVERAGE_FILE, average_state, write_averaged

PRETRAINED = Path(__file__).resolve().parents[1] / "rllib_encircle" / "pretrained"
BEST = PRETRAINED / "moving_teacher_bisector_gatv2_n8_best" / "stage20_n8_m2_v0.6"
STRONG = PRETRAINED / "moving_teacher_bisector_gatv2_n8_strong" / "stage20_n8_m2_v0.6"
"""Two modules of one network: STRONG is the module the run that kept BEST started from."""
FOUR_ACTIONS = PRETRAINED / "stationary" / "stage00_n2_m2_v0.0"
"""Another network: the paper's attention and four actions."""


def _weights(module_dir: Path) -> dict[str, torch.Tensor]:
    return load_policy(module_dir).module.state_dict()


def _task(module_dir: Path) -> EnvConfig:
    return EnvConfig.from_kwargs(**json.loads((module_dir / "config.json").read_text())["env"])


def test_the_average_of_two_modules_is_their_mean_and_eval_reads_it(tmp_path: Path) -> None:
    out = write_averaged([BEST, STRONG], tmp_path / "avg")
    best, strong, averaged = _weights(BEST), _weights(STRONG), _weights(out)
    assert set(averaged) == set(best)
    differ = 0
    for key, value in averaged.items():
        expected = (best[key].double() + strong[key].double()) / 2
        assert value.dtype == best[key].dtype
        assert torch.allclose(value.double(), expected, atol=1e-7), key
        differ += int(not torch.equal(best[key], strong[key]))
    assert differ > 0, "the two modules differ, so the test can tell a mean from a copy"
    assert json.loads((out / AVERAGE_FILE).read_text())["sources"] == [str(BEST.resolve()), str(STRONG.resolve())]
    config = json.loads((out / "config.json").read_text())
    assert config["env"] == json.loads((BEST / "config.json").read_text())["env"] and "best" not in config
    # It acts: the averaged module encircles n = 8 at v_T = 0.6 as its sources do (both above 90 %).
    assert evaluate(load_policy(out), _task(BEST), episodes=50, seed=3).success_rate >= 0.8


def test_the_average_of_a_module_with_itself_is_that_module(tmp_path: Path) -> None:
    out = write_averaged([BEST, BEST, BEST], tmp_path / "same")
    best, averaged = _weights(BEST), _weights(out)
    assert all(torch.equal(averaged[k], best[k]) for k in best)
    env = _task(BEST)
    same = evaluate(load_policy(out), env, episodes=20, seed=1)
    assert same.success_rate == evaluate(load_policy(BEST), env, episodes=20, seed=1).success_rate


def test_average_state_refuses_other_networks_and_keeps_integer_tensors() -> None:
    a = {"w": torch.ones(2, 3), "steps": torch.tensor(7)}
    b = {"w": torch.zeros(2, 3), "steps": torch.tensor(7)}
    mean = average_state([a, b])
    assert torch.equal(mean["w"], torch.full((2, 3), 0.5)) and int(mean["steps"]) == 7
    with pytest.raises(ValueError, match=r"'w' has shape \(3, 2\), module 0's \(2, 3\)"):
        average_state([a, {"w": torch.zeros(3, 2), "steps": torch.tensor(7)}])
    with pytest.raises(ValueError, match=r"missing \['steps'\], extra \[\]"):
        average_state([a, {"w": torch.zeros(2, 3)}])
    with pytest.raises(ValueError, match="'steps' is not a floating tensor and differs"):
        average_state([a, {"w": torch.zeros(2, 3), "steps": torch.tensor(8)}])
    with pytest.raises(ValueError, match="at least 2 modules, got 1"):
        average_state([a])


def test_modules_with_another_action_set_are_refused_before_anything_is_written(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="env.noop_action differs between the modules"):
        write_averaged([BEST, FOUR_ACTIONS], tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_cli_writes_a_module_that_eval_reads(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "avg"
    assert main(["average", str(BEST), str(STRONG), "--out", str(out)]) == 0
    assert f"average of 2 modules: {out.resolve()}" in capsys.readouterr().out
    assert main(["eval", "--checkpoint", str(out), "--episodes", "10", "--json", str(tmp_path / "e.json")]) == 0
    assert json.loads((tmp_path / "e.json").read_text())["episodes"] == 10
    assert not list(tmp_path.glob(".*.tmp")), "the temp dir is renamed into place"


@pytest.mark.parametrize(
    ("sources", "message"),
    [
        ([BEST], "at least 2 modules, got 1"),
        ([BEST, "OUT"], "is one of the source module dirs"),
        ([BEST, "MISSING"], "MISSING"),
    ],
)
def test_cli_errors_say_what_is_wrong(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], sources: list, message: str
) -> None:
    out = tmp_path / "out"
    if "OUT" in sources:
        out = BEST
    names = [str(tmp_path / "MISSING") if s == "MISSING" else str(BEST) if s == "OUT" else str(s) for s in sources]
    with pytest.raises(SystemExit) as exit_info:
        main(["average", *names, "--out", str(out)])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
