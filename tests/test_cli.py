"""The ``encircle`` command line, run in-process (main) and as a program (--help)."""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from rllib_encircle import __version__
from rllib_encircle.cli import build_parser, main
from rllib_encircle.cli.common import eval_config
from rllib_encircle.envs.common import action_space, observation_space
from rllib_encircle.evaluation import JSON_KEYS
from rllib_encircle.models.encircle_module import EncircleRLModule
from rllib_encircle.sim import EnvConfig

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "rllib_encircle" / "pretrained" / "table1_paper"


def run_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """Run ``main(argv)``, expect a usage error, and return its last stderr line."""
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code not in (0, None), f"expected a non-zero exit for {argv}"
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.strip().splitlines()[-1]


def test_eval_writes_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sub" / "metrics.json"
    argv = ["eval", "--policy", "scripted", "--robots", "3", "--obstacles", "1", "--episodes", "20"]
    assert main([*argv, "--seed", "1", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert set(data) == set(JSON_KEYS)
    assert data["episodes"] == 20
    assert data["config"]["n_robots"] == 3 and data["config"]["n_obstacles"] == 1
    assert 0.0 <= data["collision_free_success_rate"] <= data["success_rate"] <= 1.0
    assert data["success_rate"] > 0.5
    printed = capsys.readouterr().out
    assert "S%" in printed and "MEL" in printed


def test_eval_raises_max_robots_for_large_teams(tmp_path: Path) -> None:
    out = tmp_path / "big.json"
    argv = ["eval", "--policy", "random", "--robots", "12", "--obstacles", "0", "--episodes", "2", "--json", str(out)]
    assert main([*argv, "--frame", "target", "--target-speed", "0.4"]) == 0
    config = json.loads(out.read_text())["config"]
    assert config["n_robots"] == 12 and config["max_robots"] == 12
    assert config["frame"] == "target" and config["target_speed"] == 0.4


def test_actions_choose_the_action_set_of_a_built_in_policy(tmp_path: Path) -> None:
    argv = ["eval", "--robots", "3", "--obstacles", "1", "--episodes", "4", "--seed", "1"]
    for name, fields in (("four", (False, False, 4)), ("noop", (True, False, 5)), ("fine", (True, True, 9))):
        assert main([*argv, "--actions", name, "--json", str(tmp_path / f"{name}.json")]) == 0
        config = EnvConfig.from_kwargs(**json.loads((tmp_path / f"{name}.json").read_text())["config"])
        assert (config.noop_action, config.fine_actions, config.n_actions) == fields
    assert main([*argv, "--json", str(tmp_path / "default.json")]) == 0
    assert json.loads((tmp_path / "default.json").read_text())["config"]["noop_action"] is False, "the paper's four"


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--actions", "five"], ["--actions", "'four'", "'fine'"]),
        (["--robots", "1"], ["--robots", "[2, 64]"]),
        (["--robots", "65"], ["--robots", "[2, 64]"]),
        (["--episodes", "-5"], ["--episodes", "[1,"]),
        (["--target-speed", "-0.1"], ["--target-speed", "[0.0, 10.0]"]),
        (["--robots", "two"], ["--robots", "int"]),
        (["--policy", "learned"], ["--policy", "scripted"]),
    ],
)
def test_bad_values_give_a_one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str], words: list[str]):
    line = run_error(capsys, ["eval", *argv])
    for word in words:
        assert word in line, f"expected {word!r} in the error line, got {line!r}"


def test_scripted_settings_reach_the_policy(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["eval", "--robots", "4", "--obstacles", "2", "--target-speed", "0.4", "--episodes", "6", "--seed", "2"]
    assert main([*argv, "--json", str(tmp_path / "default.json")]) == 0
    assert main([*argv, "--scripted-param", "approach_rate=1", "--scripted-param", "herd=false",
                 "--json", str(tmp_path / "slow.json")]) == 0  # fmt: skip
    default, slow = (json.loads((tmp_path / f"{name}.json").read_text()) for name in ("default", "slow"))
    assert slow["mean_per_step_reward"] != default["mean_per_step_reward"], "other gains, other episodes"
    assert "scripted (approach_rate=1, herd=False)" in capsys.readouterr().out, "the table names the settings"


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--scripted-param", "approach_rat=8"], ["unknown --scripted-param keys", "approach_rat", "approach_rate"]),
        (["--scripted-param", "approach_rate=0"], ["--scripted-param.approach_rate=0", "(0.0, inf)"]),
        (["--scripted-param", "horizon=9"], ["--scripted-param.horizon=9", "[1, 5]"]),
        (["--scripted-param", "herd=1"], ["--scripted-param.herd", "bool"]),
        (["--scripted-param", "approach_rate"], ["--scripted-param", "KEY=VALUE"]),
        (["--scripted-param", "approach_rate=fast"], ["--scripted-param.approach_rate", "must be a number", "'fast'"]),
        (["--scripted-param", "approach_rate=1/2"], ["--scripted-param", "a number, true, false or a word"]),
        (["--scripted-param", "slot_rule=odd"], ["--scripted-param.slot_rule", "['even', 'bisector']", "'odd'"]),
        (["--policy", "random", "--scripted-param", "approach_rate=8"], ["--scripted-param", "'random'"]),
        (
            [
                "--checkpoint",
                str(SHIPPED),
                "--scripted-param",
                "horizon=2",
            ],
            ["--scripted-param", "not a --checkpoint"],
        ),
    ],
)
def test_bad_scripted_settings_give_a_one_line_error(
    capsys: pytest.CaptureFixture[str], argv: list[str], words: list[str]
) -> None:
    line = run_error(capsys, ["eval", "--episodes", "1", *argv])
    for word in words:
        assert word in line, f"expected {word!r} in the error line, got {line!r}"


def test_config_errors_name_the_option() -> None:
    args = argparse.Namespace(
        robots=3, obstacles=2, target_speed=-1.0, frame="world", obstacle_on_circle=0.0, actions=None
    )
    with pytest.raises(ValueError, match="--target-speed"):
        eval_config(args)
    args = argparse.Namespace(
        robots=3, obstacles=2, target_speed=0.0, frame="world", obstacle_on_circle=1.5, actions=None
    )
    with pytest.raises(ValueError, match=r"argument --obstacle-on-circle: obstacle_on_circle=1.5 is out of range"):
        eval_config(args)


def test_help_lists_eval() -> None:
    top = subprocess.run([sys.executable, "-m", "rllib_encircle.cli", "--help"], capture_output=True, text=True)
    assert top.returncode == 0, top.stderr
    assert "eval" in top.stdout and "evaluate a policy" in top.stdout
    sub = subprocess.run([sys.executable, "-m", "rllib_encircle.cli", "eval", "--help"], capture_output=True, text=True)
    assert sub.returncode == 0, sub.stderr
    for option in ("--policy", "--robots", "--obstacles", "--target-speed", "--episodes", "--json", "--render"):
        assert option in sub.stdout
    for option in ("--report", "--hide-obstacles"):
        assert option in sub.stdout


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0 and capsys.readouterr().out.strip() == f"encircle {__version__}"


COMMANDS = {
    "eval": "evaluate a policy",
    "rollout": "MCAP files",
    "train": "PPO",
    "imitate": "scripted controller",
    "results": "paper",
    "plot": "evaluation success",
    "mcap": "episode MCAP files",
    "export": "one robot's policy",
    "bench": "benchmarks",
}
"""Every subcommand and a phrase its line in ``encircle --help`` says."""
NESTED = {
    "mcap": ("info", "render"),
    "bench": ("env", "model", "train", "robot", "controller", "waiting"),
    "results": ("run", "grid", "robustness"),
}


def test_every_command_explains_itself(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["--help"])
    top = capsys.readouterr().out
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    helps = {choice.dest: choice.help or "" for choice in sub._choices_actions}
    assert list(helps) == list(COMMANDS), "encircle --help lists every subcommand, in order"
    for name, phrase in COMMANDS.items():
        assert re.search(rf"^    {name}\s", top, re.M) and phrase in helps[name], (name, helps[name])
    names = [[name] for name in COMMANDS] + [[outer, inner] for outer, inners in NESTED.items() for inner in inners]
    for argv in names:
        with pytest.raises(SystemExit) as stop:
            main([*argv, "--help"])
        text = capsys.readouterr().out
        assert stop.value.code == 0 and text.startswith(f"usage: encircle {' '.join(argv)}"), (argv, text[:80])
        description = text.split("\n\n")[1]
        assert len(description.split()) >= 8, f"encircle {' '.join(argv)} --help says too little: {description!r}"


def test_eval_prints_collision_free_success_first(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "m.json"
    assert (
        main(["eval", "--robots", "3", "--obstacles", "1", "--episodes", "12", "--seed", "4", "--json", str(out)]) == 0
    )
    data = json.loads(out.read_text())
    rows = [ln.split("|") for ln in capsys.readouterr().out.splitlines() if "|" in ln]
    names = [name.strip() for name, _ in rows]
    assert names[:5] == ["collision-free S%", "S%", "MPR", "MEL", "collision %"], names
    values = {name.strip(): value.strip() for name, value in rows}
    assert values["collision-free S%"] == f"{100 * data['collision_free_success_rate']:.1f}"
    assert values["S%"] == f"{100 * data['success_rate']:.1f}"
    assert values["MPR"] == f"{data['mean_per_step_reward']:.3f}"


@pytest.mark.parametrize(
    ("option", "path", "words"),
    [
        ("--json", "/proc/x/y.json", "cannot write '/proc/x/y.json'"),
        ("--json", "{tmp}", "is a folder"),
        ("--json", "{tmp}/file/y.json", "is not a folder"),
        ("--render", "/proc/x/first.png", "cannot write"),
        ("--render", "{tmp}", "is a folder"),
    ],
)
def test_bad_output_paths_are_refused_before_evaluating(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    option: str,
    path: str,
    words: str,
) -> None:
    (tmp_path / "file").write_text("")
    ran = []
    monkeypatch.setattr("rllib_encircle.cli.eval.evaluate", lambda *a, **k: ran.append(a))
    line = run_error(capsys, ["eval", "--episodes", "2", option, path.format(tmp=tmp_path)])
    assert line.startswith(f"encircle eval: error: argument {option}: ") and words in line, line
    assert ran == [], "no evaluation ran"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"], "nothing was left behind"


def test_render_saves_a_png(tmp_path: Path) -> None:
    pytest.importorskip("rllib_encircle.render")
    out = tmp_path / "first.png"
    assert main(["eval", "--robots", "3", "--obstacles", "1", "--episodes", "2", "--render", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_eval_of_a_saved_module_uses_the_same_table_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    config = EnvConfig()
    module = EncircleRLModule(observation_space=observation_space(config), action_space=action_space(config))
    module.save_to_path(tmp_path / "module")
    out = tmp_path / "learned.json"
    argv = ["eval", "--checkpoint", str(tmp_path / "module"), "--robots", "12", "--obstacles", "1"]
    assert main([*argv, "--episodes", "4", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "S%" in printed and "MEL" in printed and str(tmp_path / "module") in printed
    data = json.loads(out.read_text())
    assert set(data) == set(JSON_KEYS) and data["episodes"] == 4 and data["config"]["n_robots"] == 12


def test_eval_checkpoint_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    line = run_error(capsys, ["eval", "--checkpoint", str(tmp_path / "nowhere"), "--episodes", "2"])
    assert "--checkpoint" in line and "does not exist" in line
    line = run_error(capsys, ["eval", "--checkpoint", str(tmp_path), "--policy", "random"])
    assert "not allowed" in line


def test_a_checkpoint_brings_its_training_frame(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = EnvConfig(frame="target")
    module = EncircleRLModule(observation_space=observation_space(config), action_space=action_space(config))
    checkpoint = tmp_path / "run" / "checkpoint_000001"
    module.save_to_path(checkpoint)
    (tmp_path / "run" / "config.json").write_text(json.dumps({"env": {"frame": "target"}}))
    assert main(["eval", "--checkpoint", str(checkpoint), "--robots", "2", "--episodes", "2"]) == 0
    assert "frame=target" in capsys.readouterr().out
    line = run_error(capsys, ["eval", "--checkpoint", str(checkpoint), "--episodes", "2", "--frame", "world"])
    assert "--frame" in line and "trained with frame='target'" in line


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("{not json", ["config.json is not valid JSON"]),
        ('{"env": []}', ["config.json: 'env' must be a mapping"]),
        ('{"env": {"frame": "polar"}}', ["config.json: env.frame must be one of", "'polar'"]),
        ('{"env": {"noop_action": "yes"}}', ["config.json: env.noop_action must be true or false", "'yes'"]),
    ],
)
def test_a_broken_config_json_beside_a_module_is_refused_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, words: list[str]
) -> None:
    """A module must not run in silence in another frame or action set than it was trained in."""
    import shutil

    module = tmp_path / "module"
    shutil.copytree(Path(__file__).resolve().parents[1] / "rllib_encircle" / "pretrained" / "table3_best", module)
    (module / "config.json").write_text(text)
    for command in (["eval"], ["rollout", "--out", str(tmp_path / "out")], ["results", "grid", "--paper", "table3"]):
        message = run_error(capsys, [*command, "--checkpoint", str(module), "--episodes", "2"])
        assert all(w in message for w in words) and str(module) in message, message
    assert not (tmp_path / "out").exists(), "nothing written"


def test_a_reader_that_closes_the_pipe_early_gets_no_traceback() -> None:
    """``encircle eval ... | head -1``: the writer finds the pipe closed and stops quietly (SIGPIPE's status)."""
    argv = [
        sys.executable,
        "-m",
        "rllib_encircle.cli",
        "eval",
        "--policy",
        "scripted",
        "--robots",
        "2",
        "--episodes",
        "2",
    ]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # before it has written anything: its first write finds no reader
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141 and "Traceback" not in err, err


@pytest.mark.parametrize(
    ("sets", "words"),
    [
        (["env_runners.num_env_runners=8"], ["env_runners.num_env_runners=8", "Ray could never place them"]),
        (["learners.num_learners=3"], ["learners.num_learners=3", "Ray could never place them"]),
        (["env_runners.num_envs_per_env_runner=0"], ["env_runners.num_envs_per_env_runner=0", "[1, 4096]"]),
        (["env_runners.runner=fast"], ["env_runners.runner must be one of", "'fast'"]),
        (["learners.num_gpus_per_learner=1"], ["learners.num_gpus_per_learner=1", "this machine has 0"]),
    ],
)
def test_runner_and_learner_settings_that_cannot_work_are_refused_before_ray_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], sets: list[str], words: list[str]
) -> None:
    import ray

    out = tmp_path / "run"
    argv = ["train", "--config", str(Path(__file__).resolve().parents[1] / "tune_configs" / "quickstart.yaml")]
    for item in sets:
        argv += ["--set", item]
    line = run_error(capsys, [*argv, "--out", str(out)])
    assert all(w in line for w in words), line
    assert not out.exists() and not ray.is_initialized(), "refused before Ray starts or anything is written"
