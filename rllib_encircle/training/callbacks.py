"""Per-episode task metrics for RLlib: success, collision-free success, MPR, MEL, collisions, the task,
and with rehearsal, which episodes replayed an earlier stage and the success of those that did not.

They land in ``result["env_runners"][key]`` for training episodes and in
``result["evaluation"]["env_runners"][key]`` for evaluation episodes (keys in :data:`METRIC_KEYS`).
"""

from __future__ import annotations

from typing import Any

from ray.rllib.callbacks.callbacks import RLlibCallback

SUCCESS = "encircle_success"
"""1 if the target was encircled when the episode ended (the last infos' ``encircled``), else 0."""
COLLISION_FREE_SUCCESS = "encircle_collision_free_success"
"""1 if encircled and no robot collided at any step."""
COLLISION = "encircle_collision"
"""1 if any robot collided at any step."""
MPR = "encircle_mean_per_step_reward"
"""Unscaled episode return over all robots / (n robots x steps): the paper's MPR of one episode."""
MEL = "encircle_success_episode_length"
"""Length of successful episodes only (the paper's MEL); absent while none succeeded."""
EPISODE_LENGTH = "encircle_episode_length"
"""Length of every episode (steps)."""
REHEARSED = "encircle_rehearsed"
"""1 if the episode replayed an earlier curriculum stage's task (``curriculum.rehearsal``), else 0."""
STAGE_SUCCESS = "encircle_stage_success"
"""Success of the episodes that ran the current stage's task (not rehearsed): what the stage is judged on."""
N_ROBOTS, N_OBSTACLES, TARGET_SPEED = "encircle_n_robots", "encircle_n_obstacles", "encircle_target_speed"
"""The task the episode ran (team size n, obstacles m, target speed v_T)."""
METRIC_KEYS: tuple[str, ...] = (
    SUCCESS,
    COLLISION_FREE_SUCCESS,
    COLLISION,
    MPR,
    MEL,
    EPISODE_LENGTH,
    REHEARSED,
    STAGE_SUCCESS,
    N_ROBOTS,
    N_OBSTACLES,
    TARGET_SPEED,
)

_DATA = "encircle"  # key of our accumulators in episode.custom_data


class EncircleMetricsCallback(RLlibCallback):
    """Logs the metrics of :data:`METRIC_KEYS` once per finished episode (``reduce="mean"``).

    Collisions, rewards and steps are accumulated in ``on_episode_step`` into ``episode.custom_data``,
    which RLlib copies into the successor chunk when an episode spans two ``sample()`` calls, so the
    figures cover the whole episode and not only its last chunk. The window is the runner's
    ``metrics_num_episodes_for_smoothing``.
    """

    def on_episode_start(self, *, episode: Any, **kwargs: Any) -> None:
        """Reset the accumulators."""
        episode.custom_data[_DATA] = {"collided": False, "reward": 0.0, "steps": 0, "robots": 0}

    def on_episode_step(self, *, episode: Any, **kwargs: Any) -> None:
        """Add the last step's rewards and collisions (every live robot acts every step)."""
        data = episode.custom_data.setdefault(_DATA, {"collided": False, "reward": 0.0, "steps": 0, "robots": 0})
        infos = episode.get_infos(-1)
        # R_i = R_i^c + R^o + R^d from the unscaled terms in the infos (training may scale the rewards).
        data["reward"] += sum(sum(info["reward_terms"].values()) for info in infos.values() if "reward_terms" in info)
        data["steps"] += 1
        data["robots"] = max(data["robots"], len(infos))
        if not data["collided"]:
            data["collided"] = any(info.get("collided", False) for info in infos.values())

    def on_episode_end(
        self,
        *,
        episode: Any,
        env_runner: Any = None,
        metrics_logger: Any = None,
        env: Any = None,
        env_index: int = 0,
        **kwargs: Any,
    ) -> None:
        """Log success, collision-free success, collision, MPR, MEL, length and the task."""
        if metrics_logger is None:
            return
        data = episode.custom_data.get(_DATA, {"collided": False, "reward": 0.0, "steps": 0, "robots": 0})
        last = episode.get_infos(-1)
        success = bool(last) and all(info.get("encircled", False) for info in last.values())
        collided = bool(data["collided"])
        steps = max(int(data["steps"]), 1)
        robots = max(int(data["robots"]), 1)
        window = getattr(getattr(env_runner, "config", None), "metrics_num_episodes_for_smoothing", 100)

        def log(key: str, value: float) -> None:
            metrics_logger.log_value(key, value, reduce="mean", window=window)

        log(SUCCESS, float(success))
        log(COLLISION_FREE_SUCCESS, float(success and not collided))
        log(COLLISION, float(collided))
        log(MPR, data["reward"] / (robots * steps))
        log(EPISODE_LENGTH, float(steps))
        if success:
            log(MEL, float(steps))
        task = _task(env, env_index)
        rehearsed = _rehearsed(env, env_index)
        log(REHEARSED, float(rehearsed))
        if not rehearsed:
            log(STAGE_SUCCESS, float(success))
        log(N_ROBOTS, float(robots))
        if task is not None:
            log(N_OBSTACLES, float(task.n_obstacles))
            log(TARGET_SPEED, float(task.target_speed))


def _sub_env(env: Any, env_index: int) -> Any:
    """Sub-env ``env_index`` of a (vectorised) env, unwrapped."""
    sub_envs = getattr(env, "envs", None)
    target = sub_envs[env_index] if sub_envs is not None and env_index < len(sub_envs) else env
    return getattr(target, "unwrapped", target)


def _rehearsed(env: Any, env_index: int) -> bool:
    """Whether the episode that just ended in sub-env ``env_index`` ran another task than the stage's.

    Only the training env (``RehearsingEnv``) rehearses. An episode that started before a stage change
    and ended after it counts as rehearsed (once per sub-env and change).
    """
    target = _sub_env(env, env_index)
    episode_task = getattr(target, "episode_task", None)
    return episode_task is not None and episode_task != getattr(target, "task", episode_task)


def _task(env: Any, env_index: int) -> Any:
    """The ``Task`` of the episode that just ended in sub-env ``env_index`` of a (vectorised) env, or None.

    The training env (``RehearsingEnv``) keeps it as ``episode_task`` (RLlib's vector env resets a sub-env
    at the step after its episode ended, so this callback still sees it). Other envs: the task new
    episodes start with, which differs from the finished episode's only right after a curriculum change.
    """
    target = _sub_env(env, env_index)
    return getattr(target, "episode_task", getattr(target, "task", None))


class TorchThreadsCallback(RLlibCallback):
    """Sets torch's intra-op thread count in every process that builds callbacks (driver, env runners),
    and ``learner_threads`` in the algorithm's process once it is built.

    RLlib instantiates the callbacks in the algorithm's process (which hosts the learner when
    ``num_learners=0``) and in every env runner, so ``__init__`` is the one hook that runs in each. On
    a small, shared machine torch's default (one thread per core) made the learner's small-batch
    updates 25-45x slower than one thread when another process held a core (threads spin-waiting).
    """

    def __init__(self, torch_threads: int = 1, learner_threads: int | None = None) -> None:
        super().__init__()
        import torch

        self.learner_threads = learner_threads
        if torch.get_num_threads() != torch_threads:
            torch.set_num_threads(torch_threads)

    def on_algorithm_init(self, *, algorithm: Any, **kwargs: Any) -> None:
        """In the algorithm's process (the learner's): ``learner_threads`` if given.

        PPO samples and learns in turn, so while the learner updates, the env runners' cores are idle.
        """
        import torch

        if self.learner_threads is not None and torch.get_num_threads() != self.learner_threads:
            torch.set_num_threads(self.learner_threads)
