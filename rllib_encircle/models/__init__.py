"""The policy network (paper Sec. III): obstacle LSTM, encoders, GACM, heads, and the RLlib module.

The parts are plain ``nn.Module``s and import torch only. ``EncircleRLModule`` composes them for RLlib,
and ``module_spec()`` is what training code passes to ``PPOConfig.rl_module(rl_module_spec=...)``; both
import Ray, so they are loaded on first use (``from rllib_encircle.models import module_spec``).
"""

from __future__ import annotations

from typing import Any

from rllib_encircle.models.encoders import TeamEncoder, make_activation
from rllib_encircle.models.gacm import GACM, GACMLayer, masked_softmax
from rllib_encircle.models.heads import ActorHead, CriticHead
from rllib_encircle.models.obstacle_lstm import ObstacleLSTM

_RLLIB_NAMES = ("EncircleModelConfig", "EncircleRLModule", "module_spec")


def __getattr__(name: str) -> Any:
    """Load the Ray-dependent names lazily."""
    if name in _RLLIB_NAMES:
        from rllib_encircle.models import encircle_module

        return getattr(encircle_module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "GACM",
    "ActorHead",
    "CriticHead",
    "EncircleModelConfig",
    "EncircleRLModule",
    "GACMLayer",
    "ObstacleLSTM",
    "TeamEncoder",
    "make_activation",
    "masked_softmax",
    "module_spec",
]
