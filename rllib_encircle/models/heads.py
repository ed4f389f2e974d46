"""Actor and critic heads (paper Sec. III-D, IV-B): two FC layers each on s^l = [s̃^jn ‖ h̃] (32 + 128).

Shapes: B observations, F input features (160 by default).
"""

from __future__ import annotations

import torch
from torch import nn

from rllib_encircle.models.encoders import make_activation


class TwoLayerHead(nn.Module):
    """FC F → hidden, activation, FC hidden → out.

    The last layer is orthogonally initialised with gain ``out_gain`` and a zero bias (the PPO
    practice also used by CleanRL): a small gain makes the initial policy near uniform.
    """

    def __init__(self, in_features: int, hidden: int, out_features: int, activation: str, out_gain: float) -> None:
        """Build the two layers.

        Args:
            in_features: F.
            hidden: width of the hidden layer.
            out_features: size of the output.
            activation: nonlinearity between the layers.
            out_gain: orthogonal-init gain of the output layer.
        """
        super().__init__()
        out = nn.Linear(hidden, out_features)
        nn.init.orthogonal_(out.weight, gain=out_gain)
        nn.init.zeros_(out.bias)
        self.net = nn.Sequential(nn.Linear(in_features, hidden), make_activation(activation), out)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """(B, F) -> (B, out_features)."""
        return self.net(features)


class ActorHead(TwoLayerHead):
    """(B, F) s^l → (B, n_actions) action logits.

    Example:
        >>> ActorHead(160, 128, 4)(torch.zeros(3, 160)).shape
        torch.Size([3, 4])
    """

    def __init__(self, in_features: int = 160, hidden: int = 128, n_actions: int = 4, activation: str = "tanh") -> None:
        """Args: as :class:`TwoLayerHead`; the output layer starts at gain 0.01 (near-uniform policy)."""
        super().__init__(in_features, hidden, n_actions, activation, out_gain=0.01)


class CriticHead(TwoLayerHead):
    """(B, F) s^l → (B,) state value.

    Example:
        >>> CriticHead(160, 128)(torch.zeros(3, 160)).shape
        torch.Size([3])
    """

    def __init__(self, in_features: int = 160, hidden: int = 128, activation: str = "tanh") -> None:
        """Args: as :class:`TwoLayerHead`; the output layer starts at gain 1."""
        super().__init__(in_features, hidden, 1, activation, out_gain=1.0)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """(B, F) -> (B,)."""
        return self.net(features).squeeze(-1)
