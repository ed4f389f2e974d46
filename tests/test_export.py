"""``encircle export``: the robot's pieces as ONNX graphs run in ONNX Runtime, equal to torch; safetensors; refusals.

Also ``encircle bench robot``, which times one robot's decision through the exported graphs.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rllib_encircle.cli import main
from rllib_encircle.onboard.robot import Robot, TorchPieces
from rllib_encircle.onboard.robot_policy import RobotPolicy
from rllib_encircle.onboard.team import team_step
from rllib_encircle.onboard.weights import load_robot_policy
from rllib_encircle.policies.checkpoint_info import task_config
from rllib_encircle.policies.learned import load_policy
from rllib_encircle.sim.observe import own_sensing
from rllib_encircle.sim.world import EncircleWorld

pytest.importorskip("onnxruntime")  # the export extra; the dev extra installs it and CI runs these tests
from rllib_encircle.onboard.onnx_export import MANIFEST, OnnxPieces  # noqa: E402

PRETRAINED = Path(__file__).resolve().parents[1] / "rllib_encircle" / "pretrained"


def greedy_steps(path: Path, n: int, steps: int, seed: int):
    """(sensing, heard, active) of the steps of one greedy episode of the shipped module at n robots."""
    policy = load_policy(path)
    config = task_config(n, 3, 0.0, checkpoint=str(path))
    world = EncircleWorld(config, num_worlds=1, seed=seed)
    obs = world.reset()
    out = []
    for _ in range(steps):
        active = world.state.robot_active
        out.append(({k: v[0] for k, v in own_sensing(world.state, world.geometry, config).items()},
                    world.geometry.comm[0].copy(), active[0].copy()))  # fmt: skip
        actions = np.zeros(active.shape, np.int64)
        actions[active] = policy.compute_actions({k: v[active] for k, v in obs.items()})
        result = world.step(actions)
        if result.terminated[0] or result.truncated[0]:
            break
        obs = result.obs
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", ["table1_paper", "table1_best", "nearby"])
def test_exported_graphs_in_onnx_runtime_equal_torch(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], request: pytest.FixtureRequest, name: str
) -> None:
    """GAT and four actions; GATv2, nine actions, relative obstacles and the nearby-robot LSTM; that at random
    weights with an LSTM half as wide."""
    source = request.getfixturevalue("nearby_module_dir") if name == "nearby" else PRETRAINED / name
    out, weights = tmp_path / "onnx", tmp_path / "robot.safetensors"
    argv = ["export", str(source), "--onnx", str(out), "--safetensors", str(weights)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "ONNX Runtime vs torch" in printed and "reloaded" in printed
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["round_files"] == ["round.onnx", "round.onnx"]  # K = 3, rounds share one layer
    assert manifest["nearby_slots"] == (0 if name == "table1_paper" else 4)
    assert sorted(p.name for p in out.iterdir()) == ["decide.onnx", "encode.onnx", "robot.json", "round.onnx"]
    onnx = OnnxPieces(out)
    torch_pieces = TorchPieces(load_robot_policy(weights))  # the torch runtime from the file alone
    reference = TorchPieces(RobotPolicy.from_module(load_policy(source).module))
    exact = TorchPieces(RobotPolicy.from_module(load_policy(source).module).double())
    worst = 0.0
    for n in (3, 8, 10):
        for sensing, heard, active in greedy_steps(source, n, steps=12, seed=n):
            slots = len(heard)
            a = team_step([Robot(onnx, i) for i in range(slots)], sensing, heard, active)[active]
            b = team_step([Robot(torch_pieces, i) for i in range(slots)], sensing, heard, active)[active]
            c = team_step([Robot(reference, i) for i in range(slots)], sensing, heard, active)[active]
            d = team_step([Robot(exact, i) for i in range(slots)], sensing, heard, active)[active]
            assert np.array_equal(b, c)  # the safetensors file holds the module's weights exactly
            assert np.array_equal(a.argmax(1), b.argmax(1))
            worst = max(worst, float(np.abs(a - d).max()))  # ONNX Runtime's float32 against the exact logits
    assert worst < 1e-5


def run_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.strip().splitlines()[-1]


def test_export_refuses_bad_input_before_writing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    module = str(PRETRAINED / "table1_best")
    a_file = tmp_path / "file"
    a_file.write_text("x")
    cases = [
        (["export", module], "nothing to write"),
        (["export", module, "--onnx", str(a_file)], "argument --onnx: "),
        (["export", module, "--safetensors", str(tmp_path)], "argument --safetensors: "),
        (["export", str(tmp_path / "missing"), "--onnx", str(tmp_path / "o")], "argument MODULE: "),
        (["export", module, "--onnx", str(tmp_path / "o2"), "--obstacle-slots", "0"], "--obstacle-slots"),
    ]
    for argv, expected in cases:
        assert expected in run_error(capsys, argv), argv
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]  # nothing was written


@pytest.mark.slow
def test_bench_robot_times_one_decision(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "robot.json"
    argv = ["bench", "robot", "--checkpoint", str(PRETRAINED / "table1_best"), "--decisions", "30", "--warmup", "3"]
    assert main([*argv, "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["neighbours_heard"] >= 1 and data["rounds"] == 3
    for runtime in ("onnxruntime", "torch"):
        figures = data["figures"][runtime]
        assert 0 < figures["median_us"] <= figures["p99_us"]
    assert "onnxruntime" in capsys.readouterr().out
