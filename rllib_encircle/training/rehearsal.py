"""Task rehearsal: some training episodes replay the tasks of earlier curriculum stages.

A curriculum that trains only the current stage forgets the earlier ones: our n = 5 policy, grown from
a module at 98.6 % at n = 3, succeeds 4.4 % at n = 3 (docs/results.md, "Generalization"). With
``curriculum.rehearsal: p`` each training episode takes, with probability p, the task of an earlier stage
(uniformly among them) and otherwise the current stage's. Evaluation is unaffected: the curriculum
evaluates the current stage only.

:class:`RehearsingEnv` is the env PPO trains on (``TRAIN_ENV_ID``): the reward-scaled ``encircle_v0``
with a rehearsal draw at every reset. The curriculum pushes the current task with ``set_task`` and the
earlier ones with ``set_rehearsal``; the initial ones come in RLlib's ``env_config``::

    env_config = {**EnvConfig fields, "reward_scale": 0.1,
                  "rehearsal": {"tasks": [{"n_robots": 2, "n_obstacles": 2, "target_speed": 0.0}, ...],
                                "probability": 0.4}}
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rllib_encircle.sim.world import Task
from rllib_encircle.training.scaled_env import RewardScaledEnv

TRAIN_ENV_ID = "encircle_v0_reward_scaled"
"""The training env's registry id (unchanged since it registered the plain RewardScaledEnv, so the runs
written then resume: Tune keeps the id in each trial's config)."""
REHEARSAL_KEY = "rehearsal"
"""Key of the rehearsal (``{"tasks": [...], "probability": p}``) in RLlib's env_config."""
_SEED_SALT = 0x5EED
"""Mixed into a reset's seed for the rehearsal draws, so they do not repeat the world's own stream."""


def task_dict(task: Any) -> dict[str, Any]:
    """``{"n_robots", "n_obstacles", "target_speed"}`` of a ``Task`` or ``EnvConfig`` (plain data)."""
    return {"n_robots": task.n_robots, "n_obstacles": task.n_obstacles, "target_speed": task.target_speed}


class RehearsingEnv(RewardScaledEnv):
    """The training env: :class:`RewardScaledEnv` whose episodes sometimes replay an earlier task.

    Attributes:
        task: the task of the current stage (what ``set_task`` set; new episodes draw from it and the
            rehearsal tasks).
        episode_task: the task of the episode running now (or the one that just ended).
    """

    def __init__(self, config: Mapping[str, Any] | None = None) -> None:
        fields = dict(config or {})
        rehearsal = fields.pop(REHEARSAL_KEY, None) or {}
        super().__init__(fields)
        self._rehearsal: list[Task] = []
        self._probability = 0.0
        self._rng = np.random.default_rng()
        self.episode_task: Task = self.world.task
        if rehearsal:
            if not isinstance(rehearsal, Mapping) or set(rehearsal) != {"tasks", "probability"}:
                raise ValueError(f"{REHEARSAL_KEY} must be a mapping with keys 'tasks' and 'probability'")
            self.set_rehearsal(rehearsal["tasks"], rehearsal["probability"])

    def set_rehearsal(self, tasks: Sequence[Mapping[str, Any]], probability: float) -> None:
        """From the next reset on, start an episode with one of ``tasks`` (uniformly) with ``probability``.

        Raises:
            ValueError: a probability outside [0, 1), or a task this env cannot run (both named).
        """
        if isinstance(probability, bool) or not isinstance(probability, (int, float)) or not 0 <= probability < 1:
            raise ValueError(f"rehearsal probability={probability!r} is out of range [0, 1)")
        checked = []
        for i, task in enumerate(tasks):
            try:
                env = self.config.replace(**dict(task))
            except (TypeError, ValueError) as err:
                raise ValueError(f"rehearsal task [{i}]: {err}") from None
            checked.append(Task(env.n_robots, env.n_obstacles, env.target_speed))
        self._rehearsal, self._probability = checked, float(probability)

    @property
    def rehearsal(self) -> tuple[list[Task], float]:
        """(the earlier stages' tasks, the probability that an episode takes one of them)."""
        return list(self._rehearsal), self._probability

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start an episode with the current task, or with probability p with a rehearsal task."""
        if seed is not None:
            self._rng = np.random.default_rng((seed, _SEED_SALT))
        stage_task = self.world.task
        episode_task = stage_task
        if self._rehearsal and self._rng.random() < self._probability:
            episode_task = self._rehearsal[int(self._rng.integers(len(self._rehearsal)))]
        self.world.task = episode_task
        try:
            out = super().reset(seed=seed, options=options)
        finally:
            self.world.task = stage_task  # running episodes keep theirs; the stage's task stays the default
        self.episode_task = episode_task
        return out


def register() -> None:
    """Register :data:`TRAIN_ENV_ID` with Ray Tune's env registry (idempotent)."""
    from ray.tune.registry import register_env

    register_env(TRAIN_ENV_ID, lambda env_config: RehearsingEnv(env_config))


register()
