"""``encircle rollout``, ``encircle mcap info`` and ``encircle mcap render`` on real files, broken ones included."""

from __future__ import annotations

import os
import re
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from mcap.exceptions import McapError
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from PIL import Image

from rllib_encircle.cli import main
from rllib_encircle.episode_log import PART_SUFFIX, read_episode
from rllib_encircle.episode_log.check import check_file
from rllib_encircle.episode_log.replay import GAP_PX, LABEL_BAND
from rllib_encircle.episode_log.schema import TOPIC_METRICS
from rllib_encircle.policies import make_policy
from rllib_encircle.rollout import rollout_episodes
from rllib_encircle.sim import EnvConfig
from tests.mcap_files import write_foreign_mcap

FOOTER_BYTES = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, summary_crc
MAGIC_BYTES = 8


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Three complete episode files of the scripted policy."""
    config = EnvConfig(n_robots=4, n_obstacles=2, max_steps=20)
    folder = tmp_path_factory.mktemp("rollout")
    return [r.path for r in rollout_episodes(make_policy("scripted", config), config, folder, 3, seed=1)]


def info(capsys: pytest.CaptureFixture[str], *paths: Path, quiet: bool = False) -> tuple[int, str]:
    code = main(["mcap", "info", *map(str, paths), *(["--quiet"] if quiet else [])])
    return code, capsys.readouterr().out


def damaged(tmp_path: Path, source: Path, name: str, change: Callable[[bytearray], None]) -> Path:
    data = bytearray(source.read_bytes())
    change(data)
    path = tmp_path / name
    path.write_bytes(bytes(data))
    return path


def summary_start(data: bytes | bytearray) -> int:
    footer = len(data) - MAGIC_BYTES - FOOTER_BYTES
    return struct.unpack_from("<Q", data, footer + 9)[0]


def test_mcap_info_accepts_complete_files(files: list[Path], capsys: pytest.CaptureFixture[str]) -> None:
    code, out = info(capsys, *files)
    assert code == 0, out
    assert out.count(": OK") == 3 and "3 ok, 0 incomplete, 0 bad" in out
    for topic, schema in (("/scene", "foxglove.SceneUpdate"), ("/metrics", "encircle.EpisodeMetrics")):
        assert topic in out and schema in out
    assert "zstd" in out and "policy=scripted" in out and "n_robots=4" in out


def test_mcap_info_rejects_a_truncated_file(files: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    for cut in (0.5, 0.99):
        path = damaged(
            tmp_path, files[0], f"cut{cut}.mcap", lambda d, c=cut: d.__delitem__(slice(int(len(d) * c), None))
        )
        code, out = info(capsys, path)
        assert code == 1 and ": BAD" in out and "truncated" in out, out


def test_mcap_info_rejects_corrupt_bytes(files: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    def flip_in_chunk(d: bytearray) -> None:
        d[len(d) // 3] ^= 0xFF

    def flip_in_summary(d: bytearray) -> None:
        d[summary_start(d) + 1 + 8 + 2 + 4] ^= 0x01  # a letter of the first summary schema's name

    for name, change, words in (("chunk.mcap", flip_in_chunk, "BAD"), ("summary.mcap", flip_in_summary, "summary CRC")):
        code, out = info(capsys, damaged(tmp_path, files[0], name, change))
        assert code == 1 and words in out, out


def test_mcap_info_rejects_foreign_and_non_mcap_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    foreign = write_foreign_mcap(tmp_path / "foreign.mcap")
    text = tmp_path / "notes.mcap"
    text.write_text("not an mcap file\n")
    code, out = info(capsys, foreign, text)
    assert code == 1 and out.count(": BAD") == 2, out
    assert "unexpected topic '/things'" in out and "missing topics" in out and "MCAP magic" in out


def test_mcap_info_reports_an_interrupted_part_file_as_incomplete(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    config = EnvConfig(n_robots=3, n_obstacles=1)

    class Stop(Exception):
        pass

    class StopAfter:
        """A policy that raises on its 5th call, mid-episode."""

        def __init__(self) -> None:
            self.calls, self.inner = 0, make_policy("scripted", config)

        def compute_actions(self, obs: dict[str, np.ndarray]) -> np.ndarray:
            self.calls += 1
            if self.calls == 5:
                raise Stop
            return self.inner.compute_actions(obs)

    with pytest.raises(Stop):
        rollout_episodes(StopAfter(), config, tmp_path, 3, run="cut")
    listing = sorted(p.name for p in tmp_path.iterdir())
    assert listing == ["cut_s000_e00000000.mcap" + PART_SUFFIX], listing
    code, out = info(capsys, tmp_path / listing[0])
    assert code == 1 and ": INCOMPLETE" in out and "ended_by=interrupted after 4 steps" in out, out


def test_mcap_info_runs_as_a_program(files: list[Path], tmp_path: Path) -> None:
    bad = damaged(tmp_path, files[0], "bad.mcap", lambda d: d.__delitem__(slice(len(d) // 2, None)))
    command = [sys.executable, "-m", "rllib_encircle.cli", "mcap", "info", "--quiet", str(files[0]), str(bad)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert done.returncode == 1, done.stderr
    assert done.stdout.splitlines() == [f"{files[0]}: OK", f"{bad}: BAD", "1 ok, 0 incomplete, 1 bad"]


def render(*args: str | Path) -> int:
    return main(["mcap", "render", *map(str, args)])


def test_mcap_render_draws_a_frame_a_strip_a_gif_and_a_trajectory(files: list[Path], tmp_path: Path, capsys) -> None:
    episode = read_episode(files[0])
    strip, gif, trajectory = tmp_path / "strip.png", tmp_path / "sub" / "movie.gif", tmp_path / "path.png"
    assert render(files[0], "--out", strip, "--frames", "4", "--size", "64") == 0
    with Image.open(strip) as image:
        assert image.size == (4 * 64 + 3 * GAP_PX, 64 + LABEL_BAND)
    assert render(files[0], "--mode", "gif", "--out", gif, "--size", "48") == 0
    with Image.open(gif) as image:
        assert image.n_frames == len(episode.scenes) and image.size == (48, 48)
    assert render(files[0], "--mode", "trajectory", "--out", trajectory, "--size", "96") == 0
    with Image.open(trajectory) as image:
        assert image.size == (96, 96)
    # One frame: the last state by default, any by --step.
    last, first = tmp_path / "last.png", tmp_path / "first.png"
    assert render(files[0], "--mode", "png", "--out", last, "--size", "80") == 0
    assert render(files[0], "--mode", "png", "--out", first, "--size", "80", "--step", "0") == 0
    with Image.open(last) as end, Image.open(first) as start:
        assert end.size == start.size == (80, 80)
        assert np.asarray(end).tolist() != np.asarray(start).tolist(), "the robots moved"
    assert f"wrote {last} (state {len(episode.scenes) - 1} of {len(episode.scenes)})" in capsys.readouterr().out
    with pytest.raises(SystemExit) as stop:
        render(files[0], "--mode", "png", "--out", first, "--step", str(len(episode.scenes)))
    assert stop.value.code == 2 and "argument --step" in capsys.readouterr().err
    # The default output sits beside the file.
    assert render(files[1], "--size", "32", "--frames", "2") == 0
    assert files[1].with_name(files[1].name.replace(".mcap", ".strip.png")).exists()
    capsys.readouterr()


def test_mcap_render_refuses_a_truncated_file_and_a_bad_out(files: list[Path], tmp_path: Path, capsys) -> None:
    cut = damaged(tmp_path, files[0], "cut.mcap", lambda d: d.__delitem__(slice(len(d) // 2, None)))
    with pytest.raises(SystemExit) as stop:  # an input error since fe336ac: one line, exit status 2
        render(cut)
    err = capsys.readouterr().err
    assert stop.value.code == 2 and f"argument FILE: {cut} is not a complete episode file" in err, err
    for out, words in ((tmp_path, "is a folder"), ("/proc/x/strip.png", "cannot write")):
        with pytest.raises(SystemExit) as stop:
            render(files[0], "--out", out)
        err = capsys.readouterr().err
        assert stop.value.code == 2 and "argument --out" in err and words in err, err


def test_rollout_cli_writes_k_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "episodes"
    argv = ["rollout", "--policy", "scripted", "--robots", "3", "--obstacles", "1", "--episodes", "3"]
    assert main([*argv, "--out", str(out), "--seed", "2", "--run", "my run", "--stage", "4"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == [f"my-run_s004_e0000000{k}.mcap" for k in range(3)]
    printed = capsys.readouterr().out
    assert printed.count("wrote ") == 3 and "3 files in" in printed
    for name in names:
        assert check_file(out / name).ok
        episode = read_episode(out / name)
        assert episode.meta.policy == "scripted" and episode.meta.seed == 2 and episode.meta.stage == 4
        assert episode.config.n_robots == 3 and episode.config.n_obstacles == 1


def run_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2, f"expected a usage error for {argv}"
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.strip().splitlines()[-1]


def test_rollout_cli_errors_name_the_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = ["--out", str(tmp_path / "o")]
    a_file = tmp_path / "file"
    a_file.write_text("")
    cases = [
        (["--checkpoint", str(tmp_path / "missing"), *out], ["--checkpoint", "does not exist"]),
        (["--checkpoint", str(a_file), *out], ["--checkpoint", "is a file"]),
        (["--policy", "random", "--checkpoint", str(a_file), *out], ["--checkpoint", "not allowed"]),
        (["--out", str(a_file)], ["--out", "not a folder"]),
        (["--out", "/proc/x/episodes"], ["--out", "cannot write in", "/proc"]),
        (["--robots", "1", *out], ["--robots", "[2, 64]"]),
        (["--stage", "1000", *out], ["--stage", "[0, 999]"]),
        (["--policy", "scripted"], ["--out"]),
    ]
    for argv, words in cases:
        line = run_error(capsys, ["rollout", *argv])
        for word in words:
            assert word in line, f"expected {word!r} in {line!r}"
    assert not (tmp_path / "o").exists(), "a refused command must not create the folder"


KILL_AT_A_CHUNK = """
import os, signal, sys
from pathlib import Path
from rllib_encircle.episode_log import PART_SUFFIX
from rllib_encircle.policies import make_policy
from rllib_encircle.rollout import rollout_episodes
from rllib_encircle.sim import EnvConfig

out = Path(sys.argv[1])
config = EnvConfig(n_robots=8, n_obstacles=2)
finished, sizes = [], []

def check():  # record_episode calls it after every recorded step
    if not finished:
        return
    (part,) = out.glob("*.mcap" + PART_SUFFIX)
    sizes.append(part.stat().st_size)
    if sizes[-1] > sizes[0]:  # a chunk of this episode's steps has reached the file
        print(f"killing {part.name} after step {len(sizes)} at {sizes[-1]} bytes", flush=True)
        os.kill(os.getpid(), signal.SIGKILL)

rollout_episodes(make_policy("random", config), config, out, 3, run="kill", policy_label="random",
                 policy_kind="random", on_episode=finished.append, check=check)
"""
"""A child that records random-policy episodes (8 robots, 50 steps: two chunks each) with the real
``rollout_episodes`` and SIGKILLs itself from its ``check`` hook in episode 1, right after that episode's
first chunk reached the disk: the kill lands mid-episode in every run, with whole chunks on disk before it."""


def readable_messages(path: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log time, data) of every message mcap's stream reader reads, CRCs checked, up to a cut if any."""
    topics: dict[int, str] = {}
    found = []
    with open(path, "rb") as stream:
        try:
            for record in StreamReader(stream, validate_crcs=True).records:
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                elif isinstance(record, Message):
                    found.append((topics[record.channel_id], record.log_time, record.data))
        except Exception:  # the cut of a killed writer's file
            pass
    return found


def test_a_sigkill_mid_episode_leaves_complete_files_and_one_truncated_part_with_the_flushed_steps(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = EnvConfig(n_robots=8, n_obstacles=2)
    policy = make_policy("random", config)
    reference = rollout_episodes(
        policy, config, tmp_path / "reference", 2, run="kill", policy_label="random", policy_kind="random"
    )
    out = tmp_path / "run"
    out.mkdir()
    child = subprocess.run(
        [sys.executable, "-c", KILL_AT_A_CHUNK, str(out)], capture_output=True, text=True, timeout=120
    )
    assert child.returncode == -signal.SIGKILL, f"expected death by SIGKILL, got {child.returncode}: {child.stderr}"
    said = re.fullmatch(r"killing (\S+) after step (\d+) at (\d+) bytes\n", child.stdout)
    assert said is not None, f"the child did not reach its kill point: {child.stdout!r} {child.stderr}"
    part_name, killed_after, size_at_kill = said[1], int(said[2]), int(said[3])
    names = sorted(p.name for p in out.iterdir())
    expected = ["kill_s000_e00000000.mcap", "kill_s000_e00000001.mcap" + PART_SUFFIX]
    assert names == expected and part_name == expected[1], f"expected {expected} (killed in {expected[1]}), got {names}"

    # The episode finished before the kill is complete: the very bytes an uninterrupted run writes.
    done, part = out / names[0], out / names[1]
    assert done.read_bytes() == reference[0].path.read_bytes(), "the finished file differs from an uninterrupted run's"
    episode = read_episode(done)
    assert episode.outcome is not None and episode.outcome.ended_by == "time_limit" and episode.outcome.length == 50
    assert len(episode.scenes) == len(episode.metrics) == 51
    code, printed = info(capsys, done)
    assert code == 0 and printed.startswith(f"{done}: OK"), printed

    # The killed episode: a .part cut short, which the tool flags and whose flushed steps it still reads.
    assert 0 < killed_after < 50 and part.stat().st_size == size_at_kill
    with pytest.raises(McapError):  # no summary or footer: it never reads as a whole episode
        read_episode(part)
    code, printed = info(capsys, part)
    assert code == 1 and printed.startswith(f"{part}: INCOMPLETE"), printed
    assert "truncated: no footer or closing magic" in printed and "episode=1" in printed, printed
    readable = re.search(r"(\d+) messages readable before the cut", printed)
    assert readable is not None, printed
    prefix = readable_messages(part)
    assert len(prefix) == int(readable[1]), f"info counts {readable[1]} readable messages, mcap reads {len(prefix)}"
    whole = readable_messages(reference[1].path)
    assert prefix == whole[: len(prefix)], "the readable messages are not the first ones of the same episode"
    metrics_steps = sum(topic == TOPIC_METRICS for topic, _, _ in prefix) - 1  # the reset has metrics too
    assert 1 <= metrics_steps <= killed_after, f"{metrics_steps} whole steps readable, killed after {killed_after}"


def start_rollout(out: Path) -> subprocess.Popen[str]:
    """``encircle rollout`` of many long episodes in a child process."""
    command = [sys.executable, "-m", "rllib_encircle.cli", "rollout", "--policy", "random", "--robots", "8"]
    command += ["--episodes", "500", "--out", str(out), "--run", "term"]
    return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def wait_for_files(out: Path, count: int, child: subprocess.Popen[str], timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if out.is_dir() and len(list(out.glob("*.mcap"))) >= count:
            return
        if child.poll() is not None:
            pytest.fail(f"rollout ended early: {child.stderr.read() if child.stderr else ''}")
        time.sleep(0.05)
    child.kill()
    pytest.fail(f"fewer than {count} files after {timeout} s")


def test_a_sigterm_finishes_the_episode_in_progress_as_one_readable_interrupted_part(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # When the signal lands does not change what is left: the handler only sets a flag, the rollout stops
    # after the step in progress (or, between two episodes, after the next one's first step), so there is
    # always exactly one .part, finished on the way out.
    out = tmp_path / "run"
    child = start_rollout(out)
    try:
        wait_for_files(out, 2, child)  # both exist only once the CLI's signal handlers are in place
        os.kill(child.pid, signal.SIGTERM)
        code = child.wait(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert code == 128 + signal.SIGTERM
    assert child.stderr is not None and "interrupted by signal SIGTERM" in child.stderr.read()
    finished = sorted(out.glob("*.mcap"))
    parts = sorted(out.glob("*.mcap" + PART_SUFFIX))
    assert len(finished) >= 2 and len(parts) == 1, (finished, parts)
    for path in finished:
        report = check_file(path)
        assert report.ok, f"{path.name}: {report.problems} {report.incomplete}"
    (part,) = parts
    expected = f"term_s000_e{len(finished):08d}.mcap{PART_SUFFIX}"
    assert part.name == expected, f"expected the episode after the last finished one, {expected}, got {part.name}"
    episode = read_episode(part)
    assert episode.outcome is not None and episode.outcome.ended_by == "interrupted"
    assert 1 <= episode.outcome.length < 50 and len(episode.metrics) == episode.outcome.length + 1
    code, printed = info(capsys, part)
    assert code == 1 and ": INCOMPLETE" in printed, printed
    assert f"ended_by=interrupted after {episode.outcome.length} steps" in printed, printed
