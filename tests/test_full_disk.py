"""A full disk while writing an episode file, a module dir or an algorithm checkpoint leaves the last good one readable.

The disk is made "full" for real, at the OS level, in a child process: ``RLIMIT_FSIZE`` (with ``SIGXFSZ``
ignored, as Python does anyway) makes the kernel refuse any write past ``limit`` bytes of a file with
``EFBIG``. A writer meets that on the same path as ``ENOSPC``: a ``write`` that stops short, then an
``OSError``. Only the soft limit is lowered (the hard one stays), so a child can raise it back. No tmpfs and
no root: the tests run as any user.
"""

from __future__ import annotations

import errno
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import pytest
import torch
from mcap.reader import make_reader

from rllib_encircle.cli import main
from rllib_encircle.episode_log import PART_SUFFIX, read_episode
from rllib_encircle.episode_log.check import check_file
from rllib_encircle.policies.learned import load_policy
from rllib_encircle.policies.safe_load import CheckpointRefused, load_module

PRETRAINED = Path(__file__).resolve().parents[1] / "rllib_encircle" / "pretrained"
OLD_MODULE = PRETRAINED / "table1_best"
NEW_MODULE = PRETRAINED / "table2_best"
FILE_TOO_LARGE = os.strerror(errno.EFBIG)


def file_size_limit(limit: int) -> Callable[[], None]:
    """A ``preexec_fn``: the child may not make any file longer than ``limit`` bytes (soft limit only)."""

    def apply() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of death by SIGXFSZ
        _, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, hard))

    return apply


def chunk_ends(path: Path) -> list[int]:
    """Byte offset at which each chunk of an MCAP file ends, from its summary."""
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None, f"{path} has no summary"
    return sorted(c.chunk_start_offset + c.chunk_length for c in summary.chunk_indexes)


@pytest.mark.parametrize(
    ("task", "fits", "where"),
    [
        # Seed 3's episodes grow longer (11, 13, 18 steps), so do their one-chunk files: the third is refused.
        (["--robots", "4", "--seed", "3"], 2, "at-close"),
        # A 12-step episode, then a 50-step one whose first chunk, larger than the first file, goes out mid-episode.
        (["--robots", "6", "--seed", "0"], 1, "during-steps"),
    ],
    ids=["at-close", "during-steps"],
)
def test_a_full_disk_stops_a_rollout_with_one_line_and_leaves_the_finished_files_whole(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], task: list[str], fits: int, where: str
) -> None:
    argv = ["rollout", "--policy", "scripted", "--episodes", "3", *task]
    assert main([*argv, "--out", str(tmp_path / "reference")]) == 0  # the same files, with room to spare
    capsys.readouterr()
    reference = sorted((tmp_path / "reference").iterdir())
    sizes = [p.stat().st_size for p in reference]
    limit = max(sizes[:fits])  # the first `fits` files fit exactly, the next one does not
    refused = reference[fits]
    assert sizes[fits] > limit, f"file {fits} must be larger than the ones before it: sizes {sizes}"
    ends = chunk_ends(refused)
    if where == "during-steps":  # a second chunk means the first was written before the episode ended
        assert len(ends) > 1 and ends[0] > limit, f"expected the first of several chunks past {limit}: {ends}"
    else:
        assert len(ends) == 1, f"expected one chunk, written at close: {ends}"

    out = tmp_path / "run"
    command = [sys.executable, "-m", "rllib_encircle.cli", *argv, "--out", str(out)]
    child = subprocess.run(
        command, preexec_fn=file_size_limit(limit), capture_output=True, text=True, timeout=120, check=False
    )
    part = out / (refused.name + PART_SUFFIX)
    assert child.returncode == 1, f"expected exit status 1, got {child.returncode}: {child.stderr}"
    assert child.stderr == f"encircle rollout: error: cannot write {part}: {FILE_TOO_LARGE}\n", child.stderr
    assert child.stdout.count("wrote ") == fits, child.stdout

    names = sorted(p.name for p in out.iterdir())
    assert names == [p.name for p in reference[:fits]] + [part.name], f"expected {fits} files and one .part: {names}"
    for good in reference[:fits]:
        copy = out / good.name
        assert copy.read_bytes() == good.read_bytes(), f"{good.name} differs from the run with room to spare"
        episode = read_episode(copy)
        assert episode.outcome is not None and episode.outcome.complete
        assert len(episode.metrics) == episode.outcome.length + 1
    code = main(["mcap", "info", *(str(out / p.name) for p in reference[:fits])])
    printed = capsys.readouterr().out
    assert code == 0 and printed.count(": OK") == fits, printed

    # The refused file keeps its .part name: cut at the limit, flagged, never a complete-looking .mcap.
    assert part.stat().st_size <= limit < sizes[fits]
    report = check_file(part)
    assert report.status == "incomplete", (report.problems, report.incomplete)
    assert any("truncated" in reason for reason in report.incomplete), report.incomplete
    code = main(["mcap", "info", str(part)])
    printed = capsys.readouterr().out
    assert code == 1 and printed.startswith(f"{part}: INCOMPLETE"), printed


WRITE_MODULE = """
import sys
from rllib_encircle.offline.module_dir import write_module_dir
from rllib_encircle.policies.safe_load import CheckpointRefused, load_module

source, target = sys.argv[1:]
try:
    write_module_dir(load_module(source), target, {"config.json": open(source + "/config.json").read()})
except OSError as err:
    print(f"refused: errno {err.errno}")
    sys.exit(3)
"""
"""A child that writes the module dir ``source`` over ``target`` with ``write_module_dir``."""


def weights(module_dir: Path) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in load_module(module_dir).state_dict().items()}


def test_a_full_disk_while_rewriting_a_module_dir_leaves_the_old_one_whole(tmp_path: Path) -> None:
    target = tmp_path / "module"
    shutil.copytree(OLD_MODULE, target)
    before = weights(target)
    new_weights = NEW_MODULE / "module_state.pkl"
    limit = new_weights.stat().st_size // 2  # the new weights file is cut halfway; the small files fit
    assert (target / "module_state.pkl").stat().st_size > limit, "the old dir must not fit the limit either"

    command = [sys.executable, "-c", WRITE_MODULE, str(NEW_MODULE), str(target)]
    child = subprocess.run(
        command, preexec_fn=file_size_limit(limit), capture_output=True, text=True, timeout=120, check=False
    )
    assert child.returncode == 3 and child.stdout == f"refused: errno {errno.EFBIG}\n", (child.stdout, child.stderr)

    assert sorted(p.name for p in tmp_path.iterdir()) == ["module"], "no temporary dir is left beside it"
    assert sorted(p.name for p in target.iterdir()) == sorted(p.name for p in OLD_MODULE.iterdir())
    for name in ("module_state.pkl", "config.json"):
        assert (target / name).read_bytes() == (OLD_MODULE / name).read_bytes(), f"{name} changed"
    module = load_policy(target).module
    after = {k: v.detach() for k, v in module.state_dict().items()}
    assert after.keys() == before.keys() and len(after) > 10
    for name, tensor in before.items():
        torch.testing.assert_close(after[name], tensor, rtol=0, atol=0)
    assert any(not torch.equal(tensor, after[name]) for name, tensor in weights(NEW_MODULE).items()), (
        "the new module must differ from the old one, or the test proves nothing"
    )


SAVE_CHECKPOINTS = """
import json, resource, signal, sys
from pathlib import Path

import ray
import torch
from ray.rllib.algorithms.algorithm import Algorithm

from rllib_encircle.training.config import MODULE_ID, TrainConfig
from rllib_encircle.training.ppo_config import build_ppo_config

folder = Path(sys.argv[1])
TINY = {
    "ppo": {"train_batch_size_per_learner": 200, "minibatch_size": 128, "num_epochs": 1},
    "evaluation": {"interval": 0},
    "record": {"enabled": False},
    "env_runners": {"num_env_runners": 0},
}


def module_weights(algo):
    return {k: torch.as_tensor(v).clone() for k, v in algo.learner_group.get_weights([MODULE_ID])[MODULE_ID].items()}


ray.init(address="local", num_cpus=1, include_dashboard=False, log_to_driver=False)
try:
    algo = build_ppo_config(TrainConfig.from_dict(TINY)).build_algo()
    algo.train()
    algo.save_to_path(str(folder / "A"))
    torch.save(module_weights(algo), folder / "A_weights.pt")
    algo.train()
    torch.save(module_weights(algo), folder / "B_weights.pt")
    module_file = folder / "A" / "learner_group" / "learner" / "rl_module" / MODULE_ID / "module_state.pkl"
    limit = module_file.stat().st_size // 2  # B's weights are cut halfway; its small files fit

    # Only around the save: Ray's log files, which this process also appends to, keep growing otherwise.
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, hard))
    try:
        algo.save_to_path(str(folder / "B"))
    except OSError as err:
        refused = err.errno
    else:
        refused = None
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    algo.stop()

    restored = Algorithm.from_checkpoint(str(folder / "A"))
    torch.save(module_weights(restored), folder / "A_restored.pt")
    restored.stop()
finally:
    ray.shutdown()
print(json.dumps({"refused": refused, "limit": limit}))
"""
"""A child that trains our tiny PPO, saves checkpoint A, trains on and saves B under a file-size limit,
then restores A with RLlib; it dumps the learner's module weights next to them."""


def test_a_full_disk_while_saving_an_algorithm_checkpoint_leaves_the_previous_one_restorable(tmp_path: Path) -> None:
    ray_tmp = tempfile.mkdtemp(prefix="rt-", dir="/tmp")  # private and short: Ray's socket paths live in it
    try:
        child = subprocess.run(
            [sys.executable, "-c", SAVE_CHECKPOINTS, str(tmp_path)],
            env={**os.environ, "RAY_TMPDIR": ray_tmp},
            capture_output=True,
            text=True,
            timeout=240,
            check=False,
        )
    finally:
        shutil.rmtree(ray_tmp, ignore_errors=True)
    assert child.returncode == 0, child.stderr[-4000:]
    said = json.loads(child.stdout.strip().splitlines()[-1])
    assert said["refused"] == errno.EFBIG, f"expected save_to_path(B) to fail with EFBIG, got {said}"

    saved = torch.load(tmp_path / "A_weights.pt")
    later = torch.load(tmp_path / "B_weights.pt")
    assert any(not torch.equal(saved[k], later[k]) for k in saved), "training between A and B changed nothing"
    restored = torch.load(tmp_path / "A_restored.pt")  # by Algorithm.from_checkpoint, after the failed save
    module = load_policy(tmp_path / "A").module  # by our loader, in this process, without Ray
    loaded = {k: v.detach() for k, v in module.state_dict().items()}
    assert saved.keys() == restored.keys() == loaded.keys() and len(saved) > 10
    for name, tensor in saved.items():
        torch.testing.assert_close(restored[name], tensor, rtol=0, atol=0, msg=f"{name}: RLlib's restore of A")
        torch.testing.assert_close(loaded[name], tensor, rtol=0, atol=0, msg=f"{name}: load_policy of A")

    # RLlib writes B in place, so B is left half-written, its weights cut at the limit: our loader refuses it.
    b_weights = tmp_path / "B" / "learner_group" / "learner" / "rl_module" / "shared" / "module_state.pkl"
    assert b_weights.stat().st_size <= said["limit"]
    with pytest.raises(CheckpointRefused, match="not a readable module checkpoint file"):
        load_policy(tmp_path / "B")
