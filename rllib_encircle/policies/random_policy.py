"""Uniformly random actions: the floor every other policy must clear."""

from __future__ import annotations

import numpy as np

from rllib_encircle.policies.base import check_observations
from rllib_encircle.sim.config import EnvConfig


class RandomPolicy:
    """Draws each robot's action uniformly from [0, n_actions), from its own seeded generator.

    Example:
        >>> from rllib_encircle.sim import EncircleWorld
        >>> config = EnvConfig(n_robots=3)
        >>> obs = EncircleWorld(config, seed=0).reset()
        >>> RandomPolicy(config, seed=0).compute_actions({k: v[0] for k, v in obs.items()}).shape
        (8,)
    """

    def __init__(self, config: EnvConfig, seed: int | None = 0) -> None:
        self.config = config
        self.rng = np.random.default_rng(seed)

    def compute_actions(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """(R,) int64 actions, one per observation row."""
        r = check_observations(obs, self.config)
        return self.rng.integers(0, self.config.n_actions, size=r, dtype=np.int64)
