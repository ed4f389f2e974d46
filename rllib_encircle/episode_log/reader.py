"""Read an episode file back: metadata, every decoded message, and the world states they show.

Messages are decoded with the schemas stored in the file (``mcap_protobuf``'s decoder), not with this
package's classes, so a file that reads here reads anywhere.

Example:
    >>> import tempfile, numpy as np
    >>> from pathlib import Path
    >>> from rllib_encircle.sim import EncircleWorld, EnvConfig
    >>> from rllib_encircle.episode_log import EpisodeRecorder
    >>> config = EnvConfig(n_robots=2, n_obstacles=1, max_steps=3)
    >>> world = EncircleWorld(config, num_worlds=1, seed=0)
    >>> _ = world.reset()
    >>> scratch = tempfile.TemporaryDirectory()
    >>> folder = Path(scratch.name)
    >>> with EpisodeRecorder(folder / "one.mcap", config) as recorder:
    ...     recorder.record_reset(world.state)
    ...     while not recorder.done:
    ...         actions = np.zeros((1, 8), dtype=int)
    ...         result = world.step(actions)
    ...         recorder.record_step(world.state, result, actions)
    >>> episode = read_episode(folder / "one.mcap")
    >>> len(episode.scenes), episode.outcome.length, episode.outcome.ended_by
    (4, 3, 'time_limit')
    >>> scratch.cleanup()
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from rllib_encircle.episode_log.metadata import (
    METADATA_CONFIG,
    METADATA_EPISODE,
    METADATA_OUTCOME,
    EpisodeMeta,
    Outcome,
    config_from_metadata,
)
from rllib_encircle.episode_log.scene import TARGET_ID
from rllib_encircle.episode_log.schema import TOPIC_EPISODE, TOPIC_METRICS, TOPIC_SCENE
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.state import WorldState


@dataclass
class Episode:
    """A decoded episode file (T = steps after the reset).

    Attributes:
        path: the file.
        meta: the ``episode`` metadata.
        config: the exact EnvConfig of the episode.
        outcome: the ``outcome`` metadata (None if the file has none).
        metadata: every metadata record, name -> key -> value.
        scenes: T + 1 decoded ``foxglove.SceneUpdate`` messages, reset first.
        metrics: T + 1 decoded ``encircle.EpisodeMetrics`` messages, reset first.
        infos: the decoded ``encircle.EpisodeInfo`` messages (two in a complete file).
        log_times: topic -> log times (ns) of its messages, in file order.
    """

    path: Path
    meta: EpisodeMeta
    config: EnvConfig
    outcome: Outcome | None
    metadata: dict[str, dict[str, str]]
    scenes: list[Any] = field(repr=False)
    metrics: list[Any] = field(repr=False)
    infos: list[Any] = field(repr=False)
    log_times: dict[str, list[int]] = field(repr=False)

    def states(self) -> list[WorldState]:
        """The world state of every step (B = 1 each, reset first), rebuilt from the messages.

        Positions and obstacles come from the scene's cylinders, velocities and step counts from the
        metrics; padding sizes from the config.
        """
        return [self._state(scene, metrics) for scene, metrics in zip(self.scenes, self.metrics, strict=True)]

    def _state(self, scene: Any, metrics: Any) -> WorldState:
        config = self.config
        state = WorldState.zeros(1, config.max_robots, config.max_obstacles)
        state.steps[0] = metrics.step
        state.target_speed[0] = config.target_speed
        state.target_vel[0] = (metrics.target_vx, metrics.target_vy)
        for entity in scene.entities:
            kind, _, slot = entity.id.rpartition("_")
            if entity.id == TARGET_ID:
                state.target_pos[0] = _centre(entity)
            elif kind == "robot":
                state.robot_pos[0, int(slot)] = _centre(entity)
                state.robot_active[0, int(slot)] = True
            elif kind == "obstacle":
                state.obstacle_pos[0, int(slot)] = _centre(entity)
                state.obstacle_active[0, int(slot)] = True
        for robot in metrics.robots:
            state.robot_vel[0, robot.index] = (robot.vx, robot.vy)
        return state

    def robot_series(self, name: str) -> np.ndarray:
        """(T + 1, N) values of ``RobotMetrics`` field ``name`` by step and slot (NaN for absent robots)."""
        values = np.full((len(self.metrics), self.config.max_robots), np.nan)
        for t, metrics in enumerate(self.metrics):
            for robot in metrics.robots:
                values[t, robot.index] = getattr(robot, name)
        return values


def _centre(entity: Any) -> tuple[float, float]:
    position = entity.cylinders[0].pose.position
    return position.x, position.y


def read_metadata(path: str | os.PathLike[str]) -> dict[str, dict[str, str]]:
    """Every metadata record of an MCAP file, name -> key -> value (later records of a name win)."""
    with open(path, "rb") as stream:
        return {record.name: dict(record.metadata) for record in make_reader(stream).iter_metadata()}


def read_episode(path: str | os.PathLike[str]) -> Episode:
    """Read and decode a whole episode file, checking chunk CRCs.

    Raises:
        ValueError: the file lacks the ``episode`` or ``config`` metadata, or they do not parse.
        mcap.exceptions.McapError: the file is not a readable MCAP file.
    """
    path = Path(path)
    with open(path, "rb") as stream:
        reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
        metadata = {record.name: dict(record.metadata) for record in reader.iter_metadata()}
        decoded: dict[str, list[Any]] = {TOPIC_SCENE: [], TOPIC_METRICS: [], TOPIC_EPISODE: []}
        log_times: dict[str, list[int]] = {topic: [] for topic in decoded}
        for _, channel, message, value in reader.iter_decoded_messages(log_time_order=False):
            decoded.setdefault(channel.topic, []).append(value)
            log_times.setdefault(channel.topic, []).append(message.log_time)
    for name in (METADATA_EPISODE, METADATA_CONFIG):
        if name not in metadata:
            raise ValueError(f"{str(path)!r} has no {name!r} metadata record; it has {sorted(metadata)}")
    outcome = Outcome.from_metadata(metadata[METADATA_OUTCOME]) if METADATA_OUTCOME in metadata else None
    return Episode(
        path=path,
        meta=EpisodeMeta.from_metadata(metadata[METADATA_EPISODE]),
        config=config_from_metadata(metadata[METADATA_CONFIG]),
        outcome=outcome,
        metadata=metadata,
        scenes=decoded[TOPIC_SCENE],
        metrics=decoded[TOPIC_METRICS],
        infos=decoded[TOPIC_EPISODE],
        log_times=log_times,
    )
