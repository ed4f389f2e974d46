"""The live view: ``encircle rollout --live`` serves the episode files' messages over Foxglove's WebSocket protocol.

A real WebSocket client (``websockets``) connects on the loopback address with the Foxglove SDK subprotocol, reads
the server's advertisements, subscribes to /scene and /metrics and decodes the binary message frames. What it
receives must be the very messages written to the episode files, byte for byte.
"""

from __future__ import annotations

import asyncio
import json
import socket
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from rllib_encircle.episode_log.live import LiveView
from rllib_encircle.episode_log.schema import TOPIC_METRICS, TOPIC_SCENE, EpisodeMetrics

websockets = pytest.importorskip("websockets")  # the dev extra installs it; CI runs this test
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate  # noqa: E402

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01  # binary opcode of a message frame: opcode, subscription id (u32), log time (u64), payload


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def receive(port: int, topics: tuple[str, ...], until_idle: float) -> dict[str, list[bytes]]:
    """Connect, subscribe to ``topics``, and collect message payloads until none came for ``until_idle`` s."""
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], open_timeout=30) as ws:
        channels: dict[str, dict] = {}
        while not all(t in channels for t in topics):
            frame = json.loads(await asyncio.wait_for(ws.recv(), 30))
            if frame["op"] == "advertise":
                channels.update({c["topic"]: c for c in frame["channels"]})
        assert channels[TOPIC_SCENE]["schemaName"] == "foxglove.SceneUpdate"
        assert channels[TOPIC_SCENE]["encoding"] == "protobuf"
        subscriptions = {i + 1: t for i, t in enumerate(topics)}
        await ws.send(json.dumps({
            "op": "subscribe",
            "subscriptions": [{"id": i, "channelId": channels[t]["id"]} for i, t in subscriptions.items()],
        }))  # fmt: skip
        got: dict[str, list[bytes]] = {t: [] for t in topics}
        while True:
            try:
                frame = await asyncio.wait_for(ws.recv(), until_idle)
            except (asyncio.TimeoutError, websockets.exceptions.ConnectionClosed):  # idle, or the rollout ended
                return got
            if isinstance(frame, bytes):
                opcode, subscription, _log_time = struct.unpack_from("<BIQ", frame)
                assert opcode == MESSAGE_DATA
                got[subscriptions[subscription]].append(frame[13:])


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
        got = asyncio.run(receive(port, (TOPIC_SCENE, TOPIC_METRICS), until_idle=5.0))
        assert proc.wait(timeout=60) == 0
    finally:
        proc.kill()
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
