"""``write_module_dir``: a module dir written whole, read back identical, and never half-written under its name."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from rllib_encircle.evaluation import evaluate
from rllib_encircle.offline.module_dir import write_module_dir
from rllib_encircle.policies.learned import load_policy
from rllib_encircle.policies.safe_load import load_module
from rllib_encircle.sim.config import EnvConfig

PRETRAINED = Path(__file__).resolve().parents[1] / "rllib_encircle" / "pretrained"
N8_V02 = PRETRAINED / "table1_best"
N8 = PRETRAINED / "table2_best"


def weights(module_dir: Path) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in load_module(module_dir).state_dict().items()}


def test_written_dir_reads_back_the_same_weights_files_and_episodes(tmp_path: Path) -> None:
    config = (N8 / "config.json").read_text()
    out = write_module_dir(load_module(N8), tmp_path / "copy", {"config.json": config, "note.json": "{}\n"})
    assert out == (tmp_path / "copy").resolve()
    source, copy = weights(N8), weights(out)
    assert source.keys() == copy.keys() and len(source) > 10
    for name, tensor in source.items():
        torch.testing.assert_close(copy[name], tensor, rtol=0, atol=0)
    assert (out / "config.json").read_text() == config and (out / "note.json").read_text() == "{}\n"
    env = EnvConfig.from_kwargs(**json.loads(config)["env"])
    a = evaluate(load_policy(N8), env, episodes=20, seed=3).success
    b = evaluate(load_policy(out), env, episodes=20, seed=3).success
    np.testing.assert_array_equal(a, b)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["copy"], "no temporary dirs are left"


def test_rewriting_replaces_the_old_dir_whole(tmp_path: Path) -> None:
    target = tmp_path / "nested" / "module"
    write_module_dir(load_module(N8), target, {"config.json": (N8 / "config.json").read_text(), "stale.txt": "x"})
    write_module_dir(load_module(N8_V02), target, {"config.json": (N8_V02 / "config.json").read_text()})
    assert not (target / "stale.txt").exists(), "files of the old dir do not survive"
    for name, tensor in weights(N8_V02).items():
        torch.testing.assert_close(weights(target)[name], tensor, rtol=0, atol=0)
    assert sorted(p.name for p in target.parent.iterdir()) == ["module"]


def test_a_write_that_fails_midway_leaves_the_old_dir_as_it_was(tmp_path: Path) -> None:
    target = tmp_path / "module"
    write_module_dir(load_module(N8_V02), target, {"config.json": (N8_V02 / "config.json").read_text()})
    before = weights(target)
    with pytest.raises(TypeError):  # the second file's text is not a str: the write stops after the weights
        write_module_dir(load_module(N8), target, {"config.json": "{}", "bad.json": None})  # type: ignore[dict-item]
    after = weights(target)
    assert before.keys() == after.keys()
    for name, tensor in before.items():
        torch.testing.assert_close(after[name], tensor, rtol=0, atol=0)
    assert (target / "config.json").read_text() == (N8_V02 / "config.json").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["module"], "the temporary dir is removed"


@pytest.mark.parametrize("name", ["", "../config.json", "sub/config.json", ".", ".."])
def test_file_names_must_be_plain(tmp_path: Path, name: str) -> None:
    with pytest.raises(ValueError, match="module dir file name must be a plain file name"):
        write_module_dir(load_module(N8_V02), tmp_path / "module", {name: "{}"})
    assert not (tmp_path / "module").exists(), "nothing is written before the names are checked"
