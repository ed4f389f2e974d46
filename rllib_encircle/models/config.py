"""The policy network's sizes and options: ``EncircleModelConfig``, the keys of the module's ``model_config``.

Plain Python (no torch, no Ray), so that a training config validates its ``model`` section without loading
either. Defaults are the paper's network (Sec. IV-B).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

ATTENTIONS: tuple[str, ...] = ("gat", "gatv2")
"""GACM attention logits: the paper's eq. (4), or GATv2's dynamic attention."""
SIGMAS: tuple[str, ...] = ("elu", "tanh", "relu", "silu")
"""sigma of eq. (4) on the aggregated message."""
ACTIVATION_NAMES: tuple[str, ...] = ("tanh", "relu", "elu", "silu")
"""Nonlinearities after FC layers."""


@dataclass(frozen=True)
class EncircleModelConfig:
    """Sizes of the policy network; defaults are the paper's (Sec. IV-B). Keys of ``model_config``."""

    target_hidden: int = 20
    """Size of s̃^T, the Encoder FC's output on the target state s^T (4)."""
    obstacle_hidden: int = 10
    """Size of s̃^o, the obstacle LSTM's hidden state."""
    process_hidden: int = 32
    """Size of s̃^jn, the Process FC's output on [s_i^r, s̃^T, s̃^o]."""
    broadcast_hidden: int = 128
    """Size of h, the Broadcast FC's output, and the GACM width (W is this × this)."""
    gacm_rounds: int = 3
    """K, communication rounds (hops) of GACM; match the env's ``comm_hops``."""
    gacm_shared_weights: bool = True
    """One GACM layer reused for all K rounds (the paper names one W and one a) or one per round."""
    gacm_sigma: str = "elu"
    """σ of eq. (4) on the aggregated message: elu (GAT's, the default), tanh, relu or silu."""
    attention_slope: float = 0.2
    """Negative slope of the LeakyReLU in the attention logits of eq. (4)."""
    gacm_attention: str = "gat"
    """The attention logits of GACM: ``gat``, the paper's eq. (4), or ``gatv2``, dynamic attention, with which a
    robot can weigh its own neighbours above the rest (see :class:`~rllib_encircle.models.gacm.GACMLayer`)."""
    attention_hidden: int = 32
    """A, the width of the ``gatv2`` logits aᵀ LeakyReLU(U E^i + V E^j); unused with ``gat``."""
    head_hidden: int = 128
    """Hidden width of the two-layer actor and critic heads."""
    fast_forward: bool = True
    """Compute the forward pass with the exact speed-ups of :mod:`rllib_encircle.models.fast_forward` (trimmed
    padding, one pass per distinct team view, only the real rows): the same logits, values and gradients as the
    paper's pass, for less work. False: the paper's pass as written."""
    activation: str = "tanh"
    """Nonlinearity after every FC layer (encoders, GACM's F, heads): tanh, relu, elu or silu."""
    obstacles_relative: bool = False
    """Feed the obstacle LSTM each obstacle's position relative to the robot of its row (p_k - p_j)
    instead of as observed (world or target frame). The observation stays the paper's; only the module's
    input to the LSTM changes. False: the paper's encoding."""
    obstacle_position_scale: float = 1.0
    """Factor on the obstacle positions the LSTM gets (after ``obstacles_relative``): the avoidance
    decisions hinge on gaps of a few centimetres, which metres as inputs make tiny. 1: the paper's."""

    nearby_hidden: int = 0
    """Size of s̃^nb, the state of a second LSTM over the robots the observing robot hears directly (the paper has
    none: 0). Fed nearest last, as the obstacles are, their velocities and positions relative to its own (positions
    times ``obstacle_position_scale``); s̃^nb joins the actor's and critic's input, s^l = [s̃^jn ‖ h̃ ‖ s̃^nb]. GACM's
    softmax-weighted mean of the others carries no single nearby robot's offset at the centimetres a contact
    turns on."""
    nearby_slots: int = 4
    """How many of the robots it hears (its nearest) that LSTM gets; unused when ``nearby_hidden`` is 0."""

    def __post_init__(self) -> None:
        sizes: tuple[str, ...] = ("target_hidden", "obstacle_hidden", "process_hidden", "broadcast_hidden")
        sizes += ("head_hidden", "attention_hidden")
        for name, high in [*((s, 4096) for s in sizes), ("gacm_rounds", 64)]:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= high:
                raise ValueError(f"{name}={value!r} must be an integer in [1, {high}]")
        for name, low, high in (("nearby_hidden", 0, 4096), ("nearby_slots", 1, 64)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise ValueError(f"{name}={value!r} must be an integer in [{low}, {high}]")
        flags = ("gacm_shared_weights", "fast_forward", "obstacles_relative")
        for name in flags:
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")
        slope = self.attention_slope
        if isinstance(slope, bool) or not isinstance(slope, (int, float)) or not 0.0 <= slope < 1.0:
            raise ValueError(f"attention_slope={self.attention_slope!r} is out of range [0, 1)")
        scale = self.obstacle_position_scale
        if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not 0.0 < scale <= 1000.0:
            raise ValueError(f"obstacle_position_scale={scale!r} is out of range (0, 1000]")
        if self.gacm_attention not in ATTENTIONS:
            raise ValueError(f"gacm_attention={self.gacm_attention!r} is not one of {ATTENTIONS}")
        if self.gacm_sigma not in SIGMAS:
            raise ValueError(f"gacm_sigma={self.gacm_sigma!r} is not one of {SIGMAS}")
        if self.activation not in ACTIVATION_NAMES:
            raise ValueError(f"activation={self.activation!r} is not one of {sorted(ACTIVATION_NAMES)}")

    @classmethod
    def from_dict(
        cls, model_config: Mapping[str, Any] | None, ignore: frozenset[str] = frozenset()
    ) -> EncircleModelConfig:
        """Read our keys from a ``model_config``; keys in ``ignore`` are skipped, other unknown keys are errors.

        Raises:
            ValueError: an unknown key or a bad value.
        """
        if model_config is None:
            model_config = {}
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(k for k in model_config if k not in known and k not in ignore)
        if unknown:
            raise ValueError(f"unknown EncircleRLModule model_config keys: {unknown}; known: {sorted(known)}")
        return cls(**{k: v for k, v in model_config.items() if k in known})

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of every field (a full ``model_config``)."""
        return dataclasses.asdict(self)

    def behaviour_differences(self, other: EncircleModelConfig) -> dict[str, tuple[Any, Any]]:
        """Fields other than ``fast_forward`` (exact: the same outputs either way) that differ:
        ``{name: (self's, other's)}``. Weights of one load into the other only when this is empty.
        """
        exact = {"fast_forward"}
        return {
            f.name: (getattr(self, f.name), getattr(other, f.name))
            for f in dataclasses.fields(self)
            if f.name not in exact and getattr(self, f.name) != getattr(other, f.name)
        }
