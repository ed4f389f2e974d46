"""The policy protocol shared by scripted, random and learned controllers, and a factory by name."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.observe import OBS_KEYS, observation_shapes

POLICY_NAMES: tuple[str, ...] = ("scripted", "random")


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


def make_policy(name: str, config: EnvConfig, seed: int | None = 0) -> Policy:
    """A policy by name.

    Args:
        name: one of :data:`POLICY_NAMES` ("scripted", "random").
        config: the environment the policy acts in (frame, action count, dynamics, padding sizes).
        seed: seed of the policy's own generator (the scripted policy is deterministic and ignores it).

    Raises:
        ValueError: unknown ``name``.

    Example:
        >>> policy = make_policy("random", EnvConfig(), seed=0)
        >>> isinstance(policy, Policy)
        True
    """
    # Imported here so that base.py stays importable from the policy modules themselves.
    from rllib_encircle.policies.random_policy import RandomPolicy
    from rllib_encircle.policies.scripted import ScriptedPolicy

    if name == "scripted":
        return ScriptedPolicy(config)
    if name == "random":
        return RandomPolicy(config, seed=seed)
    raise ValueError(f"policy={name!r} is not one of {POLICY_NAMES}")
