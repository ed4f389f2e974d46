"""Run a policy for K episodes and record each one as an MCAP file (``encircle rollout``).

Episode k of a run is reset with its own seed, :func:`episode_seed` (seed, k), so any one file can be
rerun alone: ``EncircleWorld(config, num_worlds=1, seed=meta.episode_seed).reset()`` gives its first
state. Files are named ``{run}_s{stage:03d}_e{episode:08d}.mcap`` (see
:class:`~rllib_encircle.episode_log.EpisodeMeta`).

Example:
    >>> import tempfile
    >>> from rllib_encircle.policies import make_policy
    >>> config = EnvConfig(n_robots=3, n_obstacles=1, max_steps=5)
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     results = rollout_episodes(make_policy("scripted", config), config, folder, episodes=2)
    >>> [r.path.name for r in results]
    ['rollout_s000_e00000000.mcap', 'rollout_s000_e00000001.mcap']
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import FrameType

import numpy as np

from rllib_encircle.episode_log.metadata import EpisodeMeta, Outcome
from rllib_encircle.episode_log.writer import EpisodeRecorder
from rllib_encircle.evaluation import flatten_robots
from rllib_encircle.policies.base import Policy
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.world import EncircleWorld


class Interrupted(BaseException):
    """A SIGINT or SIGTERM stopped a rollout (a BaseException, like KeyboardInterrupt)."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"interrupted by signal {signal.Signals(signum).name}")
        self.signum = signum


class StopSignals:
    """Remembers a SIGINT or SIGTERM so that the rollout stops between two steps (see :func:`catch_stop_signals`)."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def handle(self, signum: int, frame: FrameType | None) -> None:
        """Signal handler: remember the first signal; a second one stops at once."""
        if self.signum is not None:
            raise Interrupted(signum)
        self.signum = signum

    def check(self) -> None:
        """Raise :class:`Interrupted` if a signal arrived."""
        if self.signum is not None:
            raise Interrupted(self.signum)


@contextlib.contextmanager
def catch_stop_signals() -> Iterator[StopSignals]:
    """Catch SIGINT and SIGTERM while the block runs (main thread only); pass ``.check`` to the rollout.

    Python's default SIGTERM ends the process without unwinding, which would leave a truncated
    ``.part`` file, and a KeyboardInterrupt can land between two messages of a step. Here a signal
    only sets a flag; the rollout raises :class:`Interrupted` after the step in progress, and the open
    recorder finishes the file on the way out with whole steps only.
    """
    stop = StopSignals()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    previous = {sig: signal.signal(sig, stop.handle) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def episode_seed(seed: int, episode: int) -> int:
    """The simulator seed of episode ``episode`` of a run seeded ``seed`` (a uint64).

    Example:
        >>> episode_seed(0, 0) == episode_seed(0, 0) != episode_seed(0, 1)
        True
    """
    return int(np.random.SeedSequence([seed, episode]).generate_state(1, np.uint64)[0])


@dataclass(frozen=True)
class RolloutResult:
    """One recorded episode: its file and how it ended."""

    path: Path
    outcome: Outcome


def record_episode(
    world: EncircleWorld,
    policy: Policy,
    path: str | os.PathLike[str],
    meta: EpisodeMeta,
    *,
    compression: str = "zstd",
    check: Callable[[], None] | None = None,
    mirror: Callable[[str, bytes, int], None] | None = None,
) -> Outcome:
    """Reset ``world`` (B = 1) with ``meta.episode_seed``, run ``policy`` to the episode's end, record it.

    ``check`` is called after every recorded step; an exception it raises aborts the episode (the file
    keeps its ``.part`` name, finished as ``ended_by=interrupted``).

    Returns:
        The outcome; the file is at ``path`` once complete (see ``EpisodeRecorder``).
    """
    if world.num_worlds != 1:
        raise ValueError(f"world must have num_worlds=1, got {world.num_worlds}")
    obs = world.reset(seed=meta.episode_seed)
    with EpisodeRecorder(path, world.config, meta, compression=compression, mirror=mirror) as recorder:
        recorder.record_reset(world.state)
        while not recorder.done:
            rows = world.state.robot_active  # (1, N) robots that act
            actions = np.zeros(rows.shape, np.int64)
            actions[rows] = policy.compute_actions(flatten_robots(obs, rows))  # (R,) -> (1, N)
            result = world.step(actions)
            recorder.record_step(world.state, result, actions)
            obs = result.obs
            if check is not None:
                check()
    assert recorder.outcome is not None  # closed by the context manager
    return recorder.outcome


def rollout_episodes(
    policy: Policy,
    config: EnvConfig,
    out_dir: str | os.PathLike[str],
    episodes: int,
    *,
    seed: int = 0,
    run: str = "rollout",
    stage: int = 0,
    first_episode: int = 0,
    policy_label: str = "scripted",
    policy_kind: str = "scripted",
    compression: str = "zstd",
    on_episode: Callable[[RolloutResult], None] | None = None,
    check: Callable[[], None] | None = None,
    mirror: Callable[[str, bytes, int], None] | None = None,
) -> list[RolloutResult]:
    """Record ``episodes`` episodes of ``policy``, one file each, in ``out_dir``.

    Args:
        policy: acts for every robot.
        config: the task and every constant.
        out_dir: folder for the files (created if missing).
        episodes: K >= 1.
        seed: the run's seed; episode k is reset with ``episode_seed(seed, k)``.
        run: run name for the files (letters, digits, '-').
        stage: curriculum stage for the files.
        first_episode: number of the first episode (files are numbered from it).
        policy_label: the ``policy`` metadata ("scripted", "random" or the checkpoint path).
        policy_kind: one of ``POLICY_KINDS``.
        compression: chunk compression (``zstd``, ``lz4`` or ``none``).
        on_episode: called after each finished episode (e.g. to print progress).
        check: called after every step, e.g. ``StopSignals.check`` of :func:`catch_stop_signals`.
        mirror: gets every message written as well (``EpisodeRecorder``'s ``mirror``; a live view).

    Returns:
        One result per episode, in order.

    Raises:
        ValueError: ``episodes`` below 1, or a bad run name, stage or episode number.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes={episodes!r} is out of range [1, inf)")
    # Check the names and numbers of the last file before making the folder.
    EpisodeMeta(run=run, stage=stage, episode=first_episode + episodes - 1, seed=seed, policy_kind=policy_kind)
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    world = EncircleWorld(config, num_worlds=1)
    results = []
    for k in range(first_episode, first_episode + episodes):
        meta = EpisodeMeta(
            run=run,
            stage=stage,
            episode=k,
            seed=seed,
            episode_seed=episode_seed(seed, k),
            policy=policy_label,
            policy_kind=policy_kind,
        )
        path = folder / meta.file_name
        outcome = record_episode(world, policy, path, meta, compression=compression, check=check, mirror=mirror)
        result = RolloutResult(path=path, outcome=outcome)
        results.append(result)
        if on_episode is not None:
            on_episode(result)
    return results
