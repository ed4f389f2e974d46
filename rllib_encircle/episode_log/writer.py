"""Record one episode of one world to an MCAP file, step by step, so that no file is ever silently corrupt.

:class:`EpisodeRecorder` takes the simulator's ``WorldState`` after reset and after every step (plus
the ``StepResult`` and the actions), so anything that steps an ``EncircleWorld`` — ``encircle
rollout``, an evaluation loop, a training callback — can record with it::

    world = EncircleWorld(config, num_worlds=1, seed=0)
    obs = world.reset()
    with EpisodeRecorder(out_dir / meta.file_name, config, meta) as recorder:
        recorder.record_reset(world.state)
        while not recorder.done:
            actions = ...                            # (B, N) ints
            result = world.step(actions)
            recorder.record_step(world.state, result, actions)

A caller that keeps no ``StepResult`` (an RLlib callback sees the env's ``world.state`` and the
actions) passes ``result=None``: rewards and Definition 1 are recomputed from the post-step state,
exactly as the simulator computes them.

The file is written as ``NAME.mcap.part`` and renamed to ``NAME.mcap`` only once the episode has
ended and the MCAP summary is written and synced to disk. So:

- every ``NAME.mcap`` is a complete episode;
- an episode interrupted by an exception (Ctrl-C's KeyboardInterrupt included) is finished on the
  way out as a readable MCAP file that keeps the ``.part`` name and says ``ended_by=interrupted`` in
  its outcome (``encircle rollout`` turns SIGINT and SIGTERM into such an exception between two steps,
  see ``rllib_encircle.rollout.catch_stop_signals``);
- a process killed outright leaves a truncated ``.part`` file without summary or footer.

``encircle mcap info`` reports both as INCOMPLETE (never OK); a ``.mcap`` file cut short would be BAD.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_protobuf.schema import register_schema

from rllib_encircle import __version__
from rllib_encircle.episode_log.metadata import (
    METADATA_CONFIG,
    METADATA_EPISODE,
    METADATA_OUTCOME,
    SUFFIX,
    EpisodeMeta,
    Outcome,
    config_to_metadata,
)
from rllib_encircle.episode_log.metrics import StepNumbers, episode_metrics
from rllib_encircle.episode_log.scene import scene_update
from rllib_encircle.episode_log.schema import (
    ENCODING,
    TOPIC_EPISODE,
    TOPIC_METRICS,
    TOPIC_SCENE,
    EpisodeInfo,
    EpisodeMetrics,
    sim_time_ns,
    step_duration_ns,
    timestamp,
)
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.geometry import TeamGeometry, team_geometry
from rllib_encircle.sim.state import WorldState
from rllib_encircle.sim.world import StepResult

PART_SUFFIX = ".part"
"""Suffix of a file still being written (or left by an interrupted episode)."""
COMPRESSIONS: dict[str, CompressionType] = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}
DEFAULT_CHUNK_SIZE = 256 * 1024
"""Uncompressed bytes per chunk: an 8-robot, 50-step episode (about 370 KiB before compression) makes two."""
LIBRARY = f"rllib_encircle/{__version__}"
"""Header ``library`` field (no version of the mcap package, so the bytes depend on our code only)."""


def part_path(path: str | os.PathLike[str]) -> Path:
    """Where the file for ``path`` lives while it is written: ``NAME.mcap.part``."""
    path = Path(path)
    return path.with_name(path.name + PART_SUFFIX)


def _key_values(record: dict[str, str]) -> list[dict[str, str]]:
    return [{"key": key, "value": value} for key, value in record.items()]


def _fsync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (best effort: some file systems refuse to open a folder)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


class EpisodeRecorder:
    """Writes one episode of world ``meta.world_index`` to ``path`` (see the module docstring).

    Call :meth:`record_reset` once, then :meth:`record_step` after every step until :attr:`done`,
    then :meth:`close` (the context manager closes, or on an exception aborts).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        config: EnvConfig,
        meta: EpisodeMeta | None = None,
        *,
        compression: str = "zstd",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        mirror: Callable[[str, bytes, int], None] | None = None,
    ) -> None:
        """Open ``NAME.mcap.part`` next to ``path`` and write the header and the metadata.

        Args:
            path: the finished file's path; it must end in ``.mcap`` and its folder must exist.
            config: the episode's config (radii, rho, dt; written as metadata).
            meta: who wrote the episode (default ``EpisodeMeta()``).
            compression: chunk compression, one of ``zstd``, ``lz4``, ``none``.
            chunk_size: uncompressed bytes per chunk (>= 1024).
            mirror: also called with (topic, message bytes, simulation time in ns) for every message written,
                e.g. :meth:`~rllib_encircle.episode_log.live.LiveView.mirror`.

        Raises:
            ValueError: a bad path suffix, compression or chunk size.
        """
        self.path = Path(path)
        if self.path.suffix != SUFFIX:
            raise ValueError(f"path={str(path)!r} must end in {SUFFIX!r}")
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression={compression!r} is not one of {tuple(COMPRESSIONS)}")
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1024:
            raise ValueError(f"chunk_size={chunk_size!r} is out of range [1024, inf)")
        self.config = config
        self.mirror = mirror
        self.meta = EpisodeMeta() if meta is None else meta
        self.part_path = part_path(self.path)
        step_duration_ns(config.dt)  # fail now, not at the first step, on a dt below 1 ns
        self.outcome: Outcome | None = None

        self._file = open(self.part_path, "wb")  # noqa: SIM115  (closed by close/abort)
        try:
            self._writer = McapWriter(
                self._file,
                chunk_size=chunk_size,
                compression=COMPRESSIONS[compression],
                enable_crcs=True,
                enable_data_crcs=True,
            )
            self._writer.start(profile="", library=LIBRARY)
            self._channels = {
                topic: self._writer.register_channel(
                    topic=topic, message_encoding=ENCODING, schema_id=register_schema(self._writer, kind)
                )
                for topic, kind in (
                    (TOPIC_SCENE, SceneUpdate),
                    (TOPIC_METRICS, EpisodeMetrics),
                    (TOPIC_EPISODE, EpisodeInfo),
                )
            }
            self._episode_record = self.meta.to_metadata()
            self._config_record = config_to_metadata(config)
            self._writer.add_metadata(METADATA_EPISODE, self._episode_record)
            self._writer.add_metadata(METADATA_CONFIG, self._config_record)
            self._file.flush()  # a writer killed later still leaves a .part that says which episode it was
        except BaseException:
            self._file.close()
            raise

        self._step: int | None = None  # last recorded step, None before the reset
        self._done = False
        self._last_time_ns = 0
        self._encircled = False
        self._collision_steps = 0
        self._robot_collisions = 0
        self._reward_sum = 0.0
        self._terminated = False

    @property
    def done(self) -> bool:
        """The recorded episode has ended (encircled or time limit): time to :meth:`close`."""
        return self._done

    @property
    def steps(self) -> int:
        """Steps recorded after the reset (0 before the first step)."""
        return 0 if self._step is None else self._step

    @property
    def closed(self) -> bool:
        """:meth:`close` or :meth:`abort` has run."""
        return self.outcome is not None

    def record_reset(self, state: WorldState) -> None:
        """Record the state right after reset (step 0) of world ``meta.world_index``.

        Args:
            state: the simulator's state, B worlds.

        Raises:
            RuntimeError: the reset was already recorded, or the recorder is closed.
            ValueError: that world is not at step 0.
        """
        self._check_open()
        if self._step is not None:
            raise RuntimeError("record_reset was already called; start a new EpisodeRecorder for a new episode")
        world = self._world(state)
        if int(world.steps[0]) != 0:
            raise ValueError(f"world {self.meta.world_index} is at step {int(world.steps[0])}, expected 0 after reset")
        time_ns = self._write_state(world, None)
        info = EpisodeInfo(episode=_key_values(self._episode_record), config=_key_values(self._config_record))
        info.timestamp.CopyFrom(timestamp(time_ns))
        self._write(TOPIC_EPISODE, info, time_ns)
        self._step = 0

    def record_step(self, state: WorldState, result: StepResult | None, actions: np.ndarray) -> None:
        """Record the state after one step of world ``meta.world_index``.

        Args:
            state: the simulator's state after the step (before any reset of finished worlds).
            result: what that step returned, or None to recompute rewards and Definition 1 from
                ``state`` (they depend on the post-step state only; for callers that kept no result).
            actions: (B, N) actions of that step, or (N,) for this world only.

        Raises:
            RuntimeError: no reset was recorded, the episode already ended, or the recorder is closed.
            ValueError: the world's step counter is not one more than the last recorded step.
        """
        self._check_open()
        if self._step is None:
            raise RuntimeError("record_reset must be called before record_step")
        if self._done:
            raise RuntimeError(f"the episode ended at step {self._step}; close this recorder and start a new one")
        world = self._world(state)
        if int(world.steps[0]) != self._step + 1:
            raise ValueError(
                f"world {self.meta.world_index} is at step {int(world.steps[0])}, expected {self._step + 1} "
                "(one step after the last recorded one; was it reset?)"
            )
        geom = team_geometry(world, self.config)
        if result is None:
            acts = np.asarray(actions)
            numbers = StepNumbers.from_state(
                world, geom, self.config, acts[self.meta.world_index] if acts.ndim == 2 else acts
            )
        else:
            numbers = StepNumbers.from_result(result, actions, self.meta.world_index)
        active = world.robot_active[0]
        colliding = int(numbers.collided[active].sum())
        team_reward = float(numbers.reward[active].mean())
        self._write_state(world, numbers, geom)
        # Bookkeeping right after the writes, so that an interruption leaves counts that match the messages.
        self._step += 1
        self._encircled = numbers.encircled
        self._collision_steps += colliding > 0
        self._robot_collisions += colliding
        self._reward_sum += team_reward
        self._terminated = numbers.terminated
        self._done = numbers.terminated or numbers.truncated

    def close(self) -> Outcome:
        """Write the outcome and the summary, sync, and rename ``NAME.mcap.part`` to ``NAME.mcap``.

        An episode that has not ended (:attr:`done` is False) is finished with ``ended_by=closed_early``
        and keeps the ``.part`` name. Closing twice returns the first outcome.

        Returns:
            The outcome written.
        """
        if self.outcome is not None:
            return self.outcome
        if not self._done:
            return self._finish("closed_early")
        return self._finish("encircled" if self._terminated else "time_limit")

    def abort(self) -> Outcome:
        """Finish the file as an interrupted episode (``ended_by=interrupted``), keeping the ``.part`` name."""
        if self.outcome is not None:
            return self.outcome
        return self._finish("interrupted")

    def __enter__(self) -> EpisodeRecorder:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        if kind is None:
            self.close()
            return
        try:
            self.abort()
        except Exception:  # the original error matters more; the .part name already says "incomplete"
            self._file.close()

    # -- internals -------------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self.outcome is not None:
            raise RuntimeError(f"the recorder of {str(self.path)!r} is closed")

    def _world(self, state: WorldState) -> WorldState:
        b = self.meta.world_index
        if not 0 <= b < state.num_worlds:
            raise ValueError(f"meta.world_index={b} is out of range for a state of {state.num_worlds} worlds")
        return state.select(b)

    def _write(self, topic: str, message: Any, time_ns: int) -> None:
        self._write_bytes(topic, message.SerializeToString(), time_ns)

    def _write_bytes(self, topic: str, data: bytes, time_ns: int) -> None:
        self._writer.add_message(channel_id=self._channels[topic], log_time=time_ns, publish_time=time_ns, data=data)
        if self.mirror is not None:
            self.mirror(topic, data, time_ns)

    def _write_state(self, world: WorldState, numbers: StepNumbers | None, geom: TeamGeometry | None = None) -> int:
        """Write the scene and metrics of one world (B = 1) at its step; return the log time."""
        time_ns = sim_time_ns(int(world.steps[0]), self.config.dt)
        geom = team_geometry(world, self.config) if geom is None else geom
        scene = scene_update(world, self.config, geom, time_ns).SerializeToString()
        metrics = episode_metrics(world, geom, self.config, numbers, time_ns).SerializeToString()
        # Both messages are built before either is written: the window in which an exception could
        # split a step is two add_message calls.
        self._write_bytes(TOPIC_SCENE, scene, time_ns)
        self._write_bytes(TOPIC_METRICS, metrics, time_ns)
        self._last_time_ns = time_ns
        return time_ns

    def _finish(self, ended_by: str) -> Outcome:
        length = self.steps
        outcome = Outcome(
            ended_by=ended_by,
            success=self._encircled,
            length=length,
            collided=self._collision_steps > 0,
            collision_steps=self._collision_steps,
            robot_collisions=self._robot_collisions,
            mean_per_step_reward=self._reward_sum / length if length else float("nan"),
        )
        self.outcome = outcome
        try:
            record = outcome.to_metadata()
            if self._step is not None:  # the /episode topic starts at the reset
                info = EpisodeInfo(
                    episode=_key_values(self._episode_record),
                    config=_key_values(self._config_record),
                    outcome=_key_values(record),
                )
                info.timestamp.CopyFrom(timestamp(self._last_time_ns))
                self._write(TOPIC_EPISODE, info, self._last_time_ns)
            self._writer.add_metadata(METADATA_OUTCOME, record)
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
        finally:
            self._file.close()
        if outcome.complete:
            os.replace(self.part_path, self.path)
            _fsync_dir(self.path.parent)
        return outcome
