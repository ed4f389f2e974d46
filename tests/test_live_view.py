"""The live view: ``encircle rollout --live`` serves the episode files' messages over Foxglove's WebSocket protocol.

A real WebSocket client (``websockets``) connects on the loopback address with the Foxglove SDK subprotocol, reads
the server's advertisements, subscribes to /scene and /metrics and decodes the binary message frames. What it
receives must be the very messages written to the episode files, byte for byte.
"""

from __future__ import annotations

import asyncio
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from rllib_encircle.episode_log.live import LiveView
from rllib_encircle.episode_log.schema import TOPIC_METRICS, TOPIC_SCENE, EpisodeMetrics

pytest.importorskip("websockets")  # the dev extra installs it; CI runs this test
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate  # noqa: E402

from tests.foxglove_client import free_port, receive  # noqa: E402


def file_messages(path: Path, topic: str) -> list[bytes]:
    with path.open("rb") as f:
        return [m.data for _, c, m in make_reader(f).iter_messages(topics=[topic])]


@pytest.mark.slow
def test_rollout_live_serves_the_files_messages_to_a_websocket_client(tmp_path: Path) -> None:
    port = free_port()
    out = tmp_path / "episodes"
    argv = ["rollout", "--robots", "3", "--episodes", "2", "--seed", "4", "--out", str(out), "--live",
            "--live-port", str(port), "--live-speed", "0", "--live-wait", "60"]  # fmt: skip
    proc = subprocess.Popen([sys.executable, "-m", "rllib_encircle.cli", *argv], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        assert f"ws://127.0.0.1:{port}" in proc.stdout.readline()  # the server is up before any episode
        channels, got = asyncio.run(receive(port, (TOPIC_SCENE, TOPIC_METRICS), until_idle=5.0))
        assert proc.wait(timeout=60) == 0
    finally:
        proc.kill()
    assert channels[TOPIC_SCENE]["schemaName"] == "foxglove.SceneUpdate"
    assert channels[TOPIC_SCENE]["encoding"] == "protobuf"
    files = sorted(out.glob("*.mcap"))
    assert len(files) == 2
    for topic in (TOPIC_SCENE, TOPIC_METRICS):
        assert got[topic] == [m for f in files for m in file_messages(f, topic)]  # every message, in order
    scene = SceneUpdate()
    scene.ParseFromString(got[TOPIC_SCENE][-1])
    assert sum(e.id.startswith("robot") for e in scene.entities) == 3
    metrics = EpisodeMetrics()
    metrics.ParseFromString(got[TOPIC_METRICS][-1])
    assert len(metrics.robots) == 3 and metrics.step > 0


def test_live_view_refuses_a_port_in_use() -> None:
    with LiveView(port=0) as first, pytest.raises(OSError, match=f"127.0.0.1:{first.port}"):
        LiveView(port=first.port)


def test_rollout_live_options_need_live(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    from rllib_encircle.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["rollout", "--out", str(tmp_path / "x"), "--live-port", "9"])
    assert exit_info.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1].endswith("the --live-* options need --live")
    assert not (tmp_path / "x").exists()
