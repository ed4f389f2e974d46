"""The environment's faces: PettingZoo ``ParallelEnv`` and RLlib ``MultiAgentEnv`` (``encircle_v0``).

The RLlib face imports Ray, so it is loaded on first use: ``from rllib_encircle.envs.rllib_env import
EncircleMultiAgentEnv`` registers ``encircle_v0``.
"""

from __future__ import annotations

from typing import Any

from rllib_encircle.envs.pettingzoo_env import EncircleParallelEnv

ENV_ID = "encircle_v0"


def parallel_env(render_mode: str | None = None, **config: Any) -> EncircleParallelEnv:
    """A PettingZoo ``ParallelEnv`` of ``encircle_v0``; keyword arguments are ``EnvConfig`` fields."""
    return EncircleParallelEnv(render_mode=render_mode, **config)


__all__ = ["ENV_ID", "EncircleParallelEnv", "parallel_env"]
