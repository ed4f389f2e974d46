"""A real Foxglove WebSocket client for tests: connect on the loopback address with the SDK's subprotocol,
read the advertisements, subscribe, and collect the binary message frames' payloads."""

from __future__ import annotations

import asyncio
import json
import socket
import struct
import time

import websockets

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01  # binary opcode of a message frame: opcode, subscription id (u32), log time (u64), payload


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def receive(
    port: int, topics: tuple[str, ...], until_idle: float, at_most: int | None = None, connect_for: float = 30.0
) -> tuple[dict[str, dict], dict[str, list[bytes]]]:
    """Connect (retrying for ``connect_for`` s while no server listens), subscribe to ``topics``, and collect
    payloads until none came for ``until_idle`` s, the server closed, or ``at_most`` arrived on the first topic.

    Returns:
        (the advertised channels by topic, the payloads by topic in arrival order).
    """
    deadline = time.monotonic() + connect_for
    while True:
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], open_timeout=30)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.2)
    async with ws:
        channels: dict[str, dict] = {}
        while not all(t in channels for t in topics):
            frame = json.loads(await asyncio.wait_for(ws.recv(), 60))
            if frame["op"] == "advertise":
                channels.update({c["topic"]: c for c in frame["channels"]})
        subscriptions = {i + 1: t for i, t in enumerate(topics)}
        await ws.send(json.dumps({
            "op": "subscribe",
            "subscriptions": [{"id": i, "channelId": channels[t]["id"]} for i, t in subscriptions.items()],
        }))  # fmt: skip
        got: dict[str, list[bytes]] = {t: [] for t in topics}
        while at_most is None or len(got[topics[0]]) < at_most:
            try:
                frame = await asyncio.wait_for(ws.recv(), until_idle)
            except (asyncio.TimeoutError, websockets.exceptions.ConnectionClosed):  # idle, or the server ended
                break
            if isinstance(frame, bytes):
                opcode, subscription, _log_time = struct.unpack_from("<BIQ", frame)
                assert opcode == MESSAGE_DATA
                got[subscriptions[subscription]].append(frame[13:])
        return channels, got
