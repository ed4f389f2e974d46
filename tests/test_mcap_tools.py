"""``encircle rollout``, ``encircle mcap info`` and ``encircle mcap render`` on real files, broken ones included."""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import Writer as McapWriter
from PIL import Image

from rllib_encircle.cli import main
from rllib_encircle.episode_log import PART_SUFFIX, read_episode
from rllib_encircle.episode_log.check import check_file
from rllib_encircle.episode_log.replay import GAP_PX, LABEL_BAND
from rllib_encircle.policies import make_policy
from rllib_encircle.rollout import rollout_episodes
from rllib_encircle.sim import EnvConfig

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
    foreign = tmp_path / "foreign.mcap"
    with open(foreign, "wb") as stream:
        writer = McapWriter(stream)
        writer.start()
        schema = writer.register_schema("Thing", "jsonschema", b"{}")
        channel = writer.register_channel("/things", "json", schema)
        writer.add_message(channel, log_time=1, publish_time=1, data=b"{}")
        writer.finish()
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
    assert render(cut) == 1
    assert "cannot read" in capsys.readouterr().err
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


def start_rollout(out: Path) -> subprocess.Popen[str]:
    """``encircle rollout`` of many long episodes in a child process."""
    command = [sys.executable, "-m", "rllib_encircle.cli", "rollout", "--policy", "random", "--robots", "8"]
    command += ["--episodes", "500", "--out", str(out), "--run", "kill"]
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


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_a_killed_rollout_leaves_complete_files_and_a_recognisable_part(
    tmp_path: Path, sig: signal.Signals, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    child = start_rollout(out)
    try:
        wait_for_files(out, 2, child)
        os.kill(child.pid, sig)
        code = child.wait(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    finished = sorted(out.glob("*.mcap"))
    parts = sorted(out.glob("*.mcap" + PART_SUFFIX))
    assert len(finished) >= 2 and len(parts) <= 1
    for path in finished:
        report = check_file(path)
        assert report.ok, f"{path.name}: {report.problems} {report.incomplete}"
    for path in parts:
        report = check_file(path)
        assert report.status == "incomplete", report
        # SIGTERM: finished on the way out, readable; SIGKILL: cut short, recognised as such.
        reason = "ended_by=interrupted" if sig == signal.SIGTERM else "truncated"
        assert any(reason in r for r in report.incomplete), report.incomplete
    if sig == signal.SIGTERM:
        assert code == 128 + signal.SIGTERM
        assert child.stderr is not None and "SIGTERM" in child.stderr.read()
    else:
        assert code == -signal.SIGKILL
    if parts:
        code, printed = info(capsys, *parts)
        assert code == 1 and ": INCOMPLETE" in printed, printed
