"""Bad inputs, tried as a user types them: each is refused before any work with one line and exit code 2.

Every row of :data:`CASES` runs ``encircle ...`` (the CLI's ``main``) with stderr captured at the file
descriptor, so that Ray's and RLlib's own log lines count too, and asserts that

- the exit code is 2 and stderr is exactly one line, ``encircle COMMAND: error: ...``, with no traceback;
- the line names the culprit (the option, field or file: the row's ``words``);
- nothing was written: the working folder and the kit of input files are byte for byte as before, no
  output path a row names exists afterwards, and no Ray session was started (none in the case's own
  Ray temp dir, and Ray not initialised).

The kit (:func:`kit`) holds the inputs: copies of a shipped module damaged one way each, recipes broken one
way each, and episode files (a complete one, a truncated one, one of another program, a text file).
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import ray
import yaml

from rllib_encircle.cli import main
from rllib_encircle.policies import make_policy
from rllib_encircle.rollout import rollout_episodes
from rllib_encircle.sim import EnvConfig
from tests.mcap_files import write_foreign_mcap

ROOT = Path(__file__).resolve().parents[1]
MODULE = ROOT / "rllib_encircle" / "pretrained" / "table1_best"
QUICKSTART = ROOT / "tune_configs" / "quickstart.yaml"


@dataclass(frozen=True)
class Case:
    """One bad input: ``argv`` after ``encircle`` ({kit} and {out} filled in), words the line must hold."""

    name: str
    argv: str
    words: tuple[str, ...]


CASES: tuple[Case, ...] = (
    # --- command-line options
    Case("eval_one_robot", "eval --robots 1", ("--robots", "[2, 64]")),
    Case("eval_too_many_robots", "eval --robots 65", ("--robots", "[2, 64]")),
    Case("eval_robots_that_cannot_spawn", "eval --robots 64 --obstacles 64 --episodes 1", ("--robots", "overlap-free")),
    Case("eval_no_episodes", "eval --episodes 0", ("--episodes",)),
    Case("eval_negative_speed", "eval --target-speed -0.5", ("--target-speed",)),
    Case("eval_negative_seed", "eval --seed -1", ("--seed",)),
    Case("eval_unknown_policy", "eval --policy nosuch", ("--policy", "nosuch")),
    Case("eval_policy_and_checkpoint", "eval --policy scripted --checkpoint {kit}/good", ("--checkpoint", "--policy")),
    Case("eval_unknown_frame", "eval --frame sideways", ("--frame", "sideways")),
    Case("eval_message_loss_above_one", "eval --message-loss 1.5", ("--message-loss",)),
    Case("eval_negative_radio_range", "eval --comm-range -1", ("--comm-range",)),
    Case("eval_json_is_a_folder", "eval --episodes 1 --json {kit}", ("--json", "is a folder")),
    Case("eval_json_unwritable", "eval --episodes 1 --json /proc/x/y.json", ("--json", "/proc")),
    Case("eval_render_unwritable", "eval --episodes 1 --render /proc/x.png", ("--render", "/proc")),
    Case("eval_unknown_option", "eval --team-size 3", ("--team-size",)),
    Case("eval_shield_param_without_shield", "eval --shield-param robot_margin=0.02", ("--shield-param", "--shield")),
    Case("eval_shield_margin_too_wide", "eval --shield --shield-param robot_margin=1", ("robot_margin", "[0.0, 0.1]")),
    Case("rollout_out_unwritable", "rollout --episodes 1 --out /proc/forbidden", ("--out", "/proc")),
    Case("rollout_out_is_a_file", "rollout --episodes 1 --out {kit}/notes.txt", ("--out", "not a folder")),
    Case("rollout_no_episodes", "rollout --episodes 0 --out {out}/eps", ("--episodes",)),
    Case("results_json_unwritable", "results grid --paper table3 --json /proc/x.json", ("--json", "/proc")),
    Case("ceiling_json_unwritable", "results ceiling --layouts 1 --json /proc/x.json", ("--json", "/proc")),
    Case("ceiling_one_robot", "results ceiling --robots 1", ("--robots", "[2, 16]")),
    Case("plot_not_a_run", "plot {kit}/notes.txt", ("notes.txt",)),
    Case("export_unwritable_onnx", "export {kit}/good --onnx /proc/onnx", ("--onnx", "/proc")),
    Case("export_unwritable_safetensors", "export {kit}/good --safetensors /proc/x.st", ("--safetensors", "/proc")),
    Case("export_missing_module", "export {kit}/nothing --onnx {out}/onnx", ("MODULE", "does not exist")),
    Case("imitate_out_unwritable", "imitate --out /proc/clone", ("--out", "/proc")),
    Case("train_out_unwritable", "train --config {quickstart} --out /proc/run", ("--out", "/proc")),
    Case("train_out_and_storage", "train --config {quickstart} --out {out}/a --storage {out}", ("--out", "--storage")),
    Case("train_set_not_a_number", "train --config {quickstart} --out {out}/r --set ppo.lr=abc", ("ppo.lr", "abc")),
    Case("train_set_unknown_section", "train --config {quickstart} --out {out}/r --set nosuch.key=1", ("nosuch.key",)),
    Case("train_resume_not_a_run", "train --resume {kit}", ("--resume", "not a run folder")),
    # --- recipe files (YAML)
    Case("yaml_missing", "train --config {kit}/missing.yaml --out {out}/r", ("missing.yaml",)),
    Case("yaml_empty", "train --config {kit}/empty.yaml --out {out}/r", ("empty.yaml", "empty")),
    Case("yaml_duplicate_key", "train --config {kit}/duplicate.yaml --out {out}/r", ("duplicate.yaml", "'lr'")),
    Case("yaml_syntax", "train --config {kit}/broken.yaml --out {out}/r", ("broken.yaml", "not valid YAML")),
    Case("yaml_a_list", "train --config {kit}/list.yaml --out {out}/r", ("list.yaml", "mapping")),
    Case("yaml_unknown_section", "train --config {kit}/section.yaml --out {out}/r", ("section.yaml", "ppp")),
    Case("yaml_bad_value", "train --config {kit}/lr.yaml --out {out}/r", ("lr.yaml", "ppo.lr")),
    Case("yaml_minibatch", "train --config {kit}/minibatch.yaml --out {out}/r", ("minibatch.yaml", "minibatch_size")),
    Case("yaml_stage_field", "train --config {kit}/stage.yaml --out {out}/r", ("stage.yaml", "n_robot")),
    Case("yaml_rllib_refuses", "train --config {kit}/fragment.yaml --out {out}/r", ("RLlib", "rollout_fragment")),
    Case("yaml_cannot_place", "train --config {kit}/runners.yaml --out {out}/r", ("num_env_runners",)),
    # --- module folders
    Case("module_missing", "eval --checkpoint {kit}/nothing", ("--checkpoint", "does not exist")),
    Case("module_a_file", "eval --checkpoint {kit}/notes.txt", ("--checkpoint", "is a file")),
    Case("module_empty_folder", "eval --checkpoint {kit}/empty_dir", ("--checkpoint", "no RLModule checkpoint")),
    Case("module_hostile_pickle", "eval --checkpoint {kit}/hostile", ("module_state.pkl", "system")),
    Case("module_truncated_pickle", "eval --checkpoint {kit}/truncated", ("module_state.pkl", "truncated")),
    Case("module_state_not_arrays", "eval --checkpoint {kit}/strings", ("module_state.pkl", "not an array")),
    Case("module_another_class", "eval --checkpoint {kit}/other_class", ("class_and_ctor_args.pkl",)),
    Case("module_wrong_shapes", "eval --checkpoint {kit}/shapes", ("do not fit",)),
    Case("module_config_not_json", "eval --checkpoint {kit}/config_json", ("config.json", "not valid JSON")),
    Case("module_config_noop_yes", "eval --checkpoint {kit}/noop_yes", ("config.json", "noop_action")),
    Case("module_config_frame", "eval --checkpoint {kit}/frame", ("config.json", "env.frame")),
    Case("module_card_not_json", "eval --checkpoint {kit}/card", ("card.json", "not valid JSON")),
    Case("module_metadata_a_list", "eval --checkpoint {kit}/metadata", ("metadata.json", "not a JSON object")),
    Case("export_damaged_module", "export {kit}/strings --onnx {out}/onnx", ("module_state.pkl",)),
    # --- episode files (MCAP)
    Case("mcap_info_missing", "mcap info {kit}/nothing.mcap", ("nothing.mcap", "does not exist")),
    Case("mcap_info_a_folder", "mcap info {kit}", ("is a folder",)),
    Case("mcap_render_missing", "mcap render {kit}/nothing.mcap --out {out}/x.png", ("nothing.mcap",)),
    Case("mcap_render_text", "mcap render {kit}/notes.mcap --out {out}/x.png", ("notes.mcap", "magic")),
    Case("mcap_render_truncated", "mcap render {kit}/cut.mcap --out {out}/x.png", ("cut.mcap",)),
    Case("mcap_render_foreign", "mcap render {kit}/foreign.mcap --out {out}/x.png", ("foreign.mcap",)),
    Case("mcap_render_out_unwritable", "mcap render {kit}/good.mcap --out /proc/x.png", ("--out", "/proc")),
    Case("mcap_render_unknown_mode", "mcap render {kit}/good.mcap --mode movie", ("--mode", "movie")),
)


def _write_yaml(path: Path, data: object) -> None:
    path.write_text(yaml.safe_dump(data), encoding="utf-8")


def _damaged_module(kit: Path, name: str) -> Path:
    folder = kit / name
    shutil.copytree(MODULE, folder)
    return folder


class _Payload:
    """Unpickling it would run ``touch MARKER`` (refused before it runs: the kit stays as it was)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple:
        return (os.system, (f"touch {self.marker}",))


@pytest.fixture(scope="module")
def kit(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The input files of :data:`CASES`, made once."""
    kit = tmp_path_factory.mktemp("kit")
    shutil.copytree(MODULE, kit / "good")
    (kit / "notes.txt").write_text("not a run, not a module\n")
    (kit / "empty_dir").mkdir()

    state = pickle.loads((MODULE / "module_state.pkl").read_bytes())  # the shipped weights: plain arrays
    (_damaged_module(kit, "hostile") / "module_state.pkl").write_bytes(pickle.dumps(_Payload(kit / "pwned")))
    data = (MODULE / "module_state.pkl").read_bytes()
    (_damaged_module(kit, "truncated") / "module_state.pkl").write_bytes(data[: len(data) // 2])
    strings = {key: "weights" for key in state}
    (_damaged_module(kit, "strings") / "module_state.pkl").write_bytes(pickle.dumps(strings))
    other = {"class": dict, "ctor_args_and_kwargs": ((), {})}
    (_damaged_module(kit, "other_class") / "class_and_ctor_args.pkl").write_bytes(pickle.dumps(other))
    key = next(k for k, v in state.items() if v.ndim == 2)
    state_shapes = {**state, key: np.zeros((3, 3), np.float32)}
    (_damaged_module(kit, "shapes") / "module_state.pkl").write_bytes(pickle.dumps(state_shapes))
    (_damaged_module(kit, "config_json") / "config.json").write_text('{"env": {"frame": ')
    config = json.loads((MODULE / "config.json").read_text())
    for name, field, value in (("noop_yes", "noop_action", "yes"), ("frame", "frame", "sideways")):
        changed = {**config, "env": {**config["env"], field: value}}
        (_damaged_module(kit, name) / "config.json").write_text(json.dumps(changed))
    (_damaged_module(kit, "card") / "card.json").write_text("{")
    (_damaged_module(kit, "metadata") / "metadata.json").write_text("[1, 2]")

    (kit / "empty.yaml").write_text("")
    (kit / "duplicate.yaml").write_text("ppo:\n  lr: 0.001\n  lr: 0.002\n")
    (kit / "broken.yaml").write_text("ppo: [\n")
    _write_yaml(kit / "list.yaml", [{"ppo": {"lr": 0.001}}])
    _write_yaml(kit / "section.yaml", {"ppp": {"lr": 0.001}})
    _write_yaml(kit / "lr.yaml", {"ppo": {"lr": -1.0}})
    _write_yaml(kit / "minibatch.yaml", {"ppo": {"minibatch_size": 100_000}})
    _write_yaml(kit / "stage.yaml", {"curriculum": {"stages": [{"n_robot": 3}]}})
    _write_yaml(kit / "fragment.yaml", {"env_runners": {"rollout_fragment_length": 1000}})
    _write_yaml(kit / "runners.yaml", {"env_runners": {"num_env_runners": 64}})

    config_env = EnvConfig(n_robots=3, n_obstacles=1, max_steps=10)
    episodes = kit / "episodes"
    (good,) = rollout_episodes(make_policy("scripted", config_env), config_env, episodes, 1, seed=1)
    shutil.move(good.path, kit / "good.mcap")
    episodes.rmdir()
    whole = (kit / "good.mcap").read_bytes()
    (kit / "cut.mcap").write_bytes(whole[: len(whole) // 2])
    (kit / "notes.mcap").write_text("not an episode\n")
    write_foreign_mcap(kit / "foreign.mcap")
    return kit


def _tree(folder: Path) -> dict[str, str]:
    """Every path under ``folder`` -> the sha256 of its bytes ("dir" for a folder)."""
    tree = {}
    for path in sorted(folder.rglob("*")):
        digest = "dir" if path.is_dir() else hashlib.sha256(path.read_bytes()).hexdigest()
        tree[str(path.relative_to(folder))] = digest
    return tree


def test_the_table_covers_forty_bad_inputs_across_cli_yaml_modules_and_mcap() -> None:
    assert len(CASES) >= 40 and len({c.name for c in CASES}) == len(CASES)
    kinds = {c.name.split("_")[0] for c in CASES}
    assert {"eval", "train", "yaml", "module", "mcap"} <= kinds, kinds


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_a_bad_input_is_refused_with_one_line_naming_it_and_nothing_written(
    case: Case, kit: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    work, out, ray_tmp = tmp_path / "work", tmp_path / "out", tmp_path / "ray"
    for folder in (work, out, ray_tmp):
        folder.mkdir()
    argv = case.argv.format(kit=kit, out=out, quickstart=QUICKSTART).split()
    kit_before, work_before = _tree(kit), _tree(work)
    monkeypatch.chdir(work)
    monkeypatch.setenv("RAY_TMPDIR", str(ray_tmp))
    capfd.readouterr()
    try:
        status = main(argv)
    except SystemExit as stop:
        status = stop.code
    stderr = capfd.readouterr().err
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert status == 2, f"exit {status}, expected 2:\n{stderr[-2000:]}"
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{stderr[-2000:]}"
    (line,) = lines
    command = argv[0] if argv[0] not in ("mcap", "results") else " ".join(argv[:2])
    assert line.startswith(f"encircle {command}: error: "), line
    missing = [word for word in case.words if word not in line]
    assert not missing, f"the line does not name {missing}: {line}"
    assert _tree(kit) == kit_before, "an input file changed (or a payload ran)"
    assert _tree(work) == work_before == {}, f"written in the working folder: {sorted(_tree(work))}"
    assert _tree(out) == {}, f"written under the output folder: {sorted(_tree(out))}"
    assert not list(ray_tmp.rglob("session_*")) and not ray.is_initialized(), "a Ray session was started"
