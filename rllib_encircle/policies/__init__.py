"""Policies that act on robot observations: a scripted baseline, a random one, and (later) learned ones.

Every policy implements :class:`~rllib_encircle.policies.base.Policy`: R robot observations in,
R discrete actions out. Build one by name with :func:`make_policy`.
"""

from __future__ import annotations

from rllib_encircle.policies.base import POLICY_NAMES, Policy, make_policy
from rllib_encircle.policies.random_policy import RandomPolicy
from rllib_encircle.policies.scripted import ScriptedParams, ScriptedPolicy

__all__ = ["POLICY_NAMES", "Policy", "RandomPolicy", "ScriptedParams", "ScriptedPolicy", "make_policy"]
