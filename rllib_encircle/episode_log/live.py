"""A live view: the episode files' scene, metrics and episode messages served over Foxglove's WebSocket protocol.

:class:`LiveView` starts a ``foxglove-sdk`` WebSocket server with the three topics of an episode file (``/scene``,
``/metrics``, ``/episode``, the same protobuf schemas) and publishes the bytes an
:class:`~rllib_encircle.episode_log.writer.EpisodeRecorder` writes, handed to it as the recorder's ``mirror``. In
Foxglove: *Open connection* → *Foxglove WebSocket* → ``ws://127.0.0.1:8765``, then import
``foxglove/encircle_layout.json``.

Messages go out from a thread of its own, paced at ``speed`` × real time by their simulation times (log times are
the wall clock at sending, so Foxglove's live timeline moves forward across episodes), so the producer never
waits for the viewer: ``encircle rollout --live`` calls :meth:`LiveView.drain` at its end, a training run does
not. When more than ``backlog`` messages wait, the oldest are dropped. The server listens on 127.0.0.1 unless
told otherwise: it has no authentication.
"""

from __future__ import annotations

import collections
import threading
import time
from typing import Any

from foxglove.websocket import ChannelView, Client, ServerListener
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap_protobuf.schema import build_file_descriptor_set

import foxglove
from rllib_encircle.episode_log.schema import (
    ENCODING,
    TOPIC_EPISODE,
    TOPIC_METRICS,
    TOPIC_SCENE,
    EpisodeInfo,
    EpisodeMetrics,
)

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
DEFAULT_BACKLOG = 10_000
SERVER_NAME = "rllib-encircle"


class _Subscriptions(ServerListener):
    """The server's listener: counts subscriptions to /scene, and wakes who waits for the first."""

    def __init__(self) -> None:
        self.scene = threading.Event()
        self.count = 0

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self.count += 1
        if channel.topic == TOPIC_SCENE:
            self.scene.set()

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        self.count -= 1


class LiveView:
    """A Foxglove WebSocket server publishing episode messages as they are recorded (see the module docstring).

    Example:
        >>> view = LiveView(port=0)  # any free port
        >>> view.port > 0
        True
        >>> view.close()
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        speed: float = 1.0,
        backlog: int = DEFAULT_BACKLOG,
    ) -> None:
        """Start the server and the sending thread.

        Args:
            host: address to listen on (127.0.0.1: this machine only).
            port: TCP port; 0 picks a free one (see :attr:`port`).
            speed: pace of the messages, × real time by their simulation times; 0 sends at once.
            backlog: most messages waiting to be sent; older ones are dropped beyond it.

        Raises:
            OSError: the port cannot be bound (the message names it).
            ValueError: a negative speed or a backlog below 1.
        """
        if speed < 0:
            raise ValueError(f"speed={speed!r} must be >= 0")
        if backlog < 1:
            raise ValueError(f"backlog={backlog!r} must be >= 1")
        self.speed = speed
        self._context = foxglove.Context()
        self._listener = _Subscriptions()
        try:
            self._server = foxglove.start_server(
                name=SERVER_NAME, host=host, port=port, context=self._context, server_listener=self._listener
            )
        except RuntimeError as err:  # the SDK reports a bind failure as a RuntimeError
            raise OSError(f"cannot serve the live view on {host}:{port} ({err})") from None
        self.host = host
        self._channels = {
            topic: foxglove.Channel(
                topic,
                schema=foxglove.Schema(
                    name=kind.DESCRIPTOR.full_name,
                    encoding=ENCODING,
                    data=build_file_descriptor_set(kind).SerializeToString(),
                ),
                message_encoding=ENCODING,
                context=self._context,
            )
            for topic, kind in (
                (TOPIC_SCENE, SceneUpdate),
                (TOPIC_METRICS, EpisodeMetrics),
                (TOPIC_EPISODE, EpisodeInfo),
            )
        }
        self._queue: collections.deque[tuple[str, bytes, int]] = collections.deque(maxlen=backlog)
        self._wake = threading.Condition()
        self._closing = False
        self._idle = threading.Event()
        self._idle.set()
        self.sent = 0
        self._thread = threading.Thread(target=self._send_loop, name="encircle-live-view", daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        """The TCP port the server listens on."""
        return int(self._server.port)

    @property
    def url(self) -> str:
        """The address to open in Foxglove."""
        return f"ws://{self.host}:{self.port}"

    def wait_for_viewer(self, timeout: float | None) -> bool:
        """Block until a client subscribes to /scene or ``timeout`` seconds pass; True if one did."""
        return self._listener.scene.wait(timeout)

    def mirror(self, topic: str, data: bytes, sim_time_ns: int) -> None:
        """Queue one serialized message of ``topic`` with its simulation time (an ``EpisodeRecorder`` mirror)."""
        if topic not in self._channels:
            raise ValueError(f"topic {topic!r} is not one of {sorted(self._channels)}")
        with self._wake:
            self._queue.append((topic, data, sim_time_ns))
            self._idle.clear()
            self._wake.notify()

    def drain(self, timeout: float | None = None) -> bool:
        """Block until every queued message was sent (or ``timeout`` seconds); True if the queue is empty."""
        return self._idle.wait(timeout)

    def close(self, linger: float = 1.0) -> None:
        """Stop the sending thread (messages still queued are dropped) and the server.

        Args:
            linger: seconds to keep the server up first while a client is subscribed, so that the frames the SDK
                still buffers for it go out (it has no flush).
        """
        with self._wake:
            self._closing = True
            self._wake.notify()
        self._thread.join(timeout=5.0)
        if linger > 0 and self._listener.count > 0 and self.sent:
            time.sleep(linger)
        self._server.stop()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _send_loop(self) -> None:
        last_sim: int | None = None
        last_wall = 0.0
        while True:
            with self._wake:
                while not self._queue and not self._closing:
                    self._idle.set()
                    self._wake.wait()
                if self._closing:
                    self._idle.set()
                    return
                topic, data, sim_ns = self._queue.popleft()
            if self.speed > 0 and last_sim is not None and sim_ns > last_sim:  # pace by simulation time
                due = last_wall + (sim_ns - last_sim) / 1e9 / self.speed
                pause = due - time.monotonic()
                if pause > 0:
                    time.sleep(min(pause, 1.0))
            if last_sim is None or sim_ns != last_sim:
                last_sim, last_wall = sim_ns, time.monotonic()
            self._channels[topic].log(data, log_time=time.time_ns())
            self.sent += 1
