"""PPO training of the shared encirclement policy: config, metrics callback and the train loop.

``TrainConfig`` and ``build_ppo_config`` live in :mod:`rllib_encircle.training.config`; the metrics
callback in :mod:`~rllib_encircle.training.callbacks`; ``train`` and the ``encircle train`` arguments in
:mod:`~rllib_encircle.training.trainer`. Ray is imported only when a PPOConfig is built or training runs.
"""

from __future__ import annotations

from rllib_encircle.training.config import (
    MODULE_ID,
    EvalParams,
    PPOParams,
    RunnerParams,
    StopParams,
    TrainConfig,
    build_ppo_config,
)

__all__ = [
    "MODULE_ID",
    "EvalParams",
    "PPOParams",
    "RunnerParams",
    "StopParams",
    "TrainConfig",
    "build_ppo_config",
]
