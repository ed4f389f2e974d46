"""The policy protocol shared by scripted, random and learned controllers, and helpers on observations.

Build a built-in policy by name with :func:`rllib_encircle.policies.registry.make_policy`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.observe import OBS_KEYS, observation_shapes


@runtime_checkable
class Policy(Protocol):
    """Maps R robot observations to R discrete actions.

    ``obs`` holds the per-robot layout of ``sim/observe.py`` with one leading batch axis R: R robot
    observations, possibly from different worlds (e.g. ``obs["robots"]`` is (R, N_max, 5)). Each row is
    one robot's own view, so a decentralised policy treats the rows independently.
    """

    def compute_actions(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """(R,) int actions in [0, n_actions) for the R observations in ``obs``."""
        ...


def check_observations(obs: dict[str, np.ndarray], config: EnvConfig) -> int:
    """Check that ``obs`` is a batch of per-robot observations for ``config``; return R.

    Raises:
        ValueError: a key is missing or an array does not have shape (R, *per-robot shape).
    """
    missing = [key for key in OBS_KEYS if key not in obs]
    if missing:
        raise ValueError(f"observation is missing keys {missing}; expected {list(OBS_KEYS)}")
    r = obs["robots"].shape[0]
    for key, shape in observation_shapes(config).items():
        if obs[key].shape != (r, *shape):
            raise ValueError(f"obs[{key!r}] must have shape (R, *{shape}) with R = {r}, got {obs[key].shape}")
    return r


def hide_obstacles(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A copy of per-robot observations in which no robot sees any obstacle (mask and states zeroed).

    What a policy does on it against what it does on ``obs`` tells whether, and where, it uses obstacles.
    """
    hidden = dict(obs)
    hidden["obstacle_mask"] = np.zeros_like(obs["obstacle_mask"])
    hidden["obstacles"] = np.zeros_like(obs["obstacles"])
    return hidden


class BlindPolicy:
    """A policy whose robots see no obstacle: each observation goes through :func:`hide_obstacles` first.

    Beside the policy as it is, it tells whether the policy steers around the obstacles it sees: one that
    does collides with them far more often blind.
    """

    def __init__(self, policy: Policy) -> None:
        self.policy = policy

    def compute_actions(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """(R,) actions of the wrapped policy on ``obs`` with every obstacle hidden."""
        return self.policy.compute_actions(hide_obstacles(obs))

    def __repr__(self) -> str:
        return f"BlindPolicy({self.policy!r})"
