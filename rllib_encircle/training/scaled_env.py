"""``encircle_v0`` with its rewards multiplied by a constant, for PPO's value function (training only).

The paper's rewards are about -0.2 to -2 per step, so 50-step returns start near -40 to -90. A value
head initialised at 0 needs hundreds of Adam steps just to reach that offset, and until then its
explained variance stays at 0 and the advantages carry no baseline. Scaling the reward by a constant
leaves the optimal policy unchanged and brings returns to a few units. Infos (``reward_terms``) keep the
unscaled terms, which is what the metrics callback reports.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rllib_encircle.envs.rllib_env import EncircleMultiAgentEnv

REWARD_SCALE_KEY = "reward_scale"
"""Key of the scale in the env_config RLlib passes; every other key is an EnvConfig field (training
registers the subclass :class:`~rllib_encircle.training.rehearsal.RehearsingEnv`)."""


class RewardScaledEnv(EncircleMultiAgentEnv):
    """:class:`EncircleMultiAgentEnv` whose step rewards are multiplied by ``env_config["reward_scale"]``."""

    def __init__(self, config: Mapping[str, Any] | None = None) -> None:
        fields = dict(config or {})
        scale = fields.pop(REWARD_SCALE_KEY, 1.0)
        if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not 0.0 < scale <= 100.0:
            raise ValueError(f"{REWARD_SCALE_KEY}={scale!r} is out of range (0, 100]")
        super().__init__(fields)
        self.reward_scale = float(scale)

    def step(self, action_dict: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:  # type: ignore[override]
        """As the base env, with every reward times ``reward_scale``."""
        obs, rewards, terminateds, truncateds, infos = super().step(action_dict)
        return obs, {a: r * self.reward_scale for a, r in rewards.items()}, terminateds, truncateds, infos
