"""Record greedy episodes of the policy being trained as MCAP files, from an RLlib callback.

:class:`EpisodeRecordingCallback` runs in ``on_train_result`` on the driver (the process that holds the
algorithm), so it works the same in :func:`rllib_encircle.training.trainer.train` and under
``tune.Tuner``. On iterations that close an evaluation round (every ``evaluation.interval``
iterations; every ``record.interval``-th round of those) it wraps the driver's copy of the shared
module (``algorithm.get_module``, synced after every update, the module the trainer's "sim"
evaluation uses) as a greedy :class:`~rllib_encircle.policies.learned.LearnedPolicy` and records
``record.episodes`` episodes with :func:`rllib_encircle.rollout.rollout_episodes` into
``<trial dir>/episodes/``::

    episodes/train_s000_e00000300.mcap    iteration 3, stage 0, episode 0 of that round
    episodes/train_s000_e00000301.mcap    iteration 3, stage 0, episode 1

Episode numbers are ``iteration * EPISODE_SLOTS + k``, so rounds never overwrite each other and a listing
sorts by run, stage, iteration, episode. Seeds: each round's files carry the evaluation round's seed
(:func:`eval_round_seed`, the trainer's formula); episode ``e`` is reset with ``episode_seed(seed, e)``, as
every rollout file. The evaluation itself steps up to 100 worlds from one generator, so its layouts
cannot be reproduced one world at a time: the recorded episodes are reproducible on their own, not
copies of the evaluation's first episodes.

The trial dir is the one given to :func:`~rllib_encircle.training.config.build_ppo_config` (``train``
passes its ``out_dir``), else ``algorithm.logdir``: under Tune the trial's working dir, from which each
finished file is copied to the trial's storage dir at once
(:func:`~rllib_encircle.training.persist.persist_to_trial`), so a killed run keeps every episode it
recorded; without Tune a temp dir RLlib makes under ``~/ray_results``.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

from ray.rllib.callbacks.callbacks import RLlibCallback

from rllib_encircle.episode_log.live import LiveView
from rllib_encircle.policies.learned import LearnedPolicy
from rllib_encircle.rollout import rollout_episodes
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.training.config import MAX_RECORD_EPISODES
from rllib_encircle.training.persist import persist_to_trial

EPISODES_DIR = "episodes"
"""Folder of the recordings inside the trial dir."""
RUN = "train"
"""Run name of the recordings (the files' first field)."""
EPISODE_SLOTS = MAX_RECORD_EPISODES
"""Episode numbers per iteration: ``record.episodes`` is at most this."""
MAX_ITERATION = 99_999_999 // EPISODE_SLOTS
"""The last iteration whose episodes fit the file names' 8 digits; later ones are not recorded."""
STAGE_KEYS = ("curriculum/stage", ("curriculum", "stage"))
"""Where a curriculum puts its stage in the result (flat or nested); absent: stage 0."""
RESULT_KEY = "episode_recording"
"""``result[RESULT_KEY]``: ``{"episodes": files written this iteration, "time_s": seconds spent}``."""

logger = logging.getLogger(__name__)


def eval_round_seed(seed: int, iteration: int) -> int:
    """The seed of the greedy evaluation after training iteration ``iteration`` of a run seeded ``seed``.

    The trainer's "sim" evaluation seeds its rounds with this function.

    Example:
        >>> eval_round_seed(0, 3), eval_round_seed(2, 3)
        (3, 200009)
    """
    return seed * 100_003 + iteration


def recording_due(iteration: int, eval_interval: int, record_interval: int) -> bool:
    """True if iteration ``iteration`` (from 1) ends an evaluation round that is recorded.

    Rounds end every ``eval_interval`` iterations (0: no rounds, nothing recorded); every
    ``record_interval``-th round is recorded.

    Example:
        >>> [i for i in range(1, 13) if recording_due(i, eval_interval=2, record_interval=3)]
        [6, 12]
    """
    if eval_interval <= 0 or iteration <= 0 or iteration % eval_interval:
        return False
    return (iteration // eval_interval) % record_interval == 0


def stage_of(result: dict[str, Any]) -> int:
    """The curriculum stage in ``result`` (``curriculum/stage``, flat or nested), else 0."""
    flat, (section, key) = STAGE_KEYS
    value = result.get(flat)
    if value is None and isinstance(result.get(section), dict):
        value = result[section].get(key)
    return 0 if value is None else int(value)


class EpisodeRecordingCallback(RLlibCallback):
    """Records the first ``episodes`` greedy episodes of every ``interval``-th evaluation round.

    Registered by ``build_ppo_config`` only when ``record.enabled`` (so "off" adds nothing to any hook).
    RLlib also builds the callbacks in every env runner; ``__init__`` only stores its arguments there.
    """

    def __init__(
        self,
        env: EnvConfig | list[EnvConfig],
        episodes: int,
        interval: int,
        eval_interval: int,
        seed: int,
        module_id: str,
        trial_dir: str | None = None,
        live_port: int | None = None,
    ) -> None:
        """Store what a recording needs.

        Args:
            env: the task the evaluation runs, or one per curriculum stage (``TrainConfig.stage_envs()``;
                the result's ``curriculum.stage`` picks one).
            episodes: K episodes per recorded round, in [1, EPISODE_SLOTS].
            interval: record every this many evaluation rounds.
            eval_interval: an evaluation round ends every this many iterations (0: never).
            seed: the run's seed (``TrainConfig.seed``).
            module_id: the module to record.
            trial_dir: where ``episodes/`` goes; None: ``algorithm.logdir``.
            live_port: also serve the episodes to Foxglove on 127.0.0.1 at this port (``episode_log.live``),
                from this process, started at the first recording; None: no live view.
        """
        super().__init__()
        self.env = env
        self.episodes = episodes
        self.interval = interval
        self.eval_interval = eval_interval
        self.seed = seed
        self.module_id = module_id
        self.trial_dir = trial_dir
        self.live_port = live_port
        self._view: LiveView | None = None
        self._view_failed = False

    def live_view(self) -> LiveView | None:
        """The live view, started on first use; None when not asked for, or when its port could not be bound
        (logged once: a recording does not stop a training)."""
        if self.live_port is None or self._view_failed:
            return None
        if self._view is None:
            try:
                self._view = LiveView(port=self.live_port)
            except OSError as err:
                self._view_failed = True
                logger.warning("no live view: %s", err)
                return None
            logger.warning("live view of the recorded episodes at %s", self._view.url)
        return self._view

    def on_train_result(self, *, algorithm: Any, metrics_logger: Any = None, result: dict, **kwargs: Any) -> None:
        """Record K episodes if this iteration ends a recorded evaluation round; note it in ``result``."""
        iteration = int(result.get("training_iteration", 0))
        written, t0 = 0, time.perf_counter()
        if recording_due(iteration, self.eval_interval, self.interval):
            if iteration > MAX_ITERATION:
                logger.warning("iteration %d is past %d: its episodes are not recorded", iteration, MAX_ITERATION)
            else:
                written = len(self.record(algorithm, iteration, stage_of(result)))
        result[RESULT_KEY] = {"episodes": written, "time_s": time.perf_counter() - t0}

    def record(self, algorithm: Any, iteration: int, stage: int) -> list[Path]:
        """Record this round's K episodes of ``algorithm``'s current module.

        Returns:
            The files written, in order.
        """

        folder = Path(self.trial_dir if self.trial_dir is not None else algorithm.logdir) / EPISODES_DIR
        module = algorithm.get_module(self.module_id)  # the driver's copy, synced after every update
        try:
            results = rollout_episodes(
                LearnedPolicy(module),
                self.env[min(stage, len(self.env) - 1)] if isinstance(self.env, list) else self.env,
                folder,
                self.episodes,
                seed=eval_round_seed(self.seed, iteration),
                run=RUN,
                stage=stage,
                first_episode=iteration * EPISODE_SLOTS,
                policy_label=f"training module {self.module_id!r} after iteration {iteration}",
                policy_kind="training",
                mirror=None if (view := self.live_view()) is None else view.mirror,
            )
        finally:
            module.train()  # LearnedPolicy put it in eval mode; leave it as found
        for result in results:
            persist_to_trial(algorithm, result.path)
        return [r.path for r in results]
