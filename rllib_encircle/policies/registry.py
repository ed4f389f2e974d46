"""The built-in policies by name: :func:`make_policy` and :data:`POLICY_NAMES`.

Kept apart from :mod:`~rllib_encircle.policies.base`, which the policies themselves import, so that the
factory can import every policy at the top without an import circle.
"""

from __future__ import annotations

from rllib_encircle.policies.base import Policy
from rllib_encircle.policies.random_policy import RandomPolicy
from rllib_encircle.policies.scripted import KEEP_CLEAR, ScriptedParams, ScriptedPolicy
from rllib_encircle.sim.config import EnvConfig

POLICY_NAMES: tuple[str, ...] = ("scripted", "scripted_clear", "random")
"""The names :func:`make_policy` knows."""


def make_policy(name: str, config: EnvConfig, seed: int | None = 0) -> Policy:
    """A built-in policy by name.

    Args:
        name: one of :data:`POLICY_NAMES`: "scripted", "scripted_clear" (the controller with
            :data:`~rllib_encircle.policies.scripted.KEEP_CLEAR`), "random".
        config: the environment the policy acts in (frame, action count, dynamics, padding sizes).
        seed: seed of the policy's own generator (the scripted policy is deterministic and ignores it).

    Raises:
        ValueError: unknown ``name``.

    Example:
        >>> policy = make_policy("random", EnvConfig(), seed=0)
        >>> isinstance(policy, Policy)
        True
    """
    if name == "scripted":
        return ScriptedPolicy(config)
    if name == "scripted_clear":
        return ScriptedPolicy(config, ScriptedParams(**KEEP_CLEAR))
    if name == "random":
        return RandomPolicy(config, seed=seed)
    raise ValueError(f"policy={name!r} is not one of {POLICY_NAMES}")
