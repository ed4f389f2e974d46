"""Policies that act on robot observations: a scripted baseline, a random one, and trained ones.

Every policy implements :class:`~rllib_encircle.policies.base.Policy`: R robot observations in,
R discrete actions out. Build a built-in one by name with :func:`make_policy`; load a trained one with
:func:`rllib_encircle.policies.learned.load_policy`; read what a checkpoint was trained on with
:mod:`rllib_encircle.policies.checkpoint_info`.
"""

from __future__ import annotations

from rllib_encircle.policies.base import BlindPolicy, Policy
from rllib_encircle.policies.random_policy import RandomPolicy
from rllib_encircle.policies.registry import POLICY_NAMES, make_policy
from rllib_encircle.policies.scripted import ScriptedParams, ScriptedPolicy

__all__ = [
    "POLICY_NAMES",
    "BlindPolicy",
    "Policy",
    "RandomPolicy",
    "ScriptedParams",
    "ScriptedPolicy",
    "make_policy",
]
