"""The extract network's per-robot encoders (paper Sec. III-D, Fig. 4; sizes from Sec. IV-B).

Encoder FC s^T (4) → s̃^T (20); obstacle LSTM → s̃^o (10); Process FC [s_j^r, s̃^T, s̃^o] (35) → s̃^jn (32);
Broadcast FC s̃^jn (32) → h (128). Shapes: B observations, N robot rows, M obstacle slots.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F  # noqa: N812 (torch's own convention)

from rllib_encircle.models.config import ACTIVATION_NAMES
from rllib_encircle.models.obstacle_lstm import ObstacleLSTM

ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "silu": nn.SiLU}
assert tuple(ACTIVATIONS) == ACTIVATION_NAMES, "the config's names and the modules must agree"


def make_activation(name: str) -> nn.Module:
    """A fresh activation module by name: one of ``ACTIVATIONS`` (tanh, relu, elu, silu).

    Raises:
        ValueError: unknown name.
    """
    if name not in ACTIVATIONS:
        raise ValueError(f"activation={name!r} is not one of {sorted(ACTIVATIONS)}")
    return ACTIVATIONS[name]()


class TeamEncoder(nn.Module):
    """Encode every robot row of a team view into s̃^jn (actor/critic input) and h (GACM input).

    The paper's s_i^jn = [s_i^r, s̃^T, s̃^o] of robot i, computed here for each row j of robot i's
    team view: row j's own state, the shared target encoding and row j's obstacles. No size depends on
    N or M, so a module trained with one padding size runs with any other.

    Example:
        >>> enc = TeamEncoder()
        >>> s_jn, h = enc(torch.zeros(2, 4), torch.zeros(2, 3, 5), torch.zeros(2, 3, 4, 4), torch.zeros(2, 3, 4))
        >>> tuple(s_jn.shape), tuple(h.shape)
        ((2, 3, 32), (2, 3, 128))
    """

    def __init__(
        self,
        robot_features: int = 5,
        target_features: int = 4,
        obstacle_features: int = 4,
        target_hidden: int = 20,
        obstacle_hidden: int = 10,
        process_hidden: int = 32,
        broadcast_hidden: int = 128,
        activation: str = "tanh",
        obstacles_relative: bool = False,
        obstacle_position_scale: float = 1.0,
    ) -> None:
        """Build the four parts.

        Args:
            robot_features: size of s_j^r (5).
            target_features: size of s^T (4).
            obstacle_features: size of one obstacle state (4).
            target_hidden: size of s̃^T (20).
            obstacle_hidden: size of s̃^o (10).
            process_hidden: size of s̃^jn (32).
            broadcast_hidden: size of h (128).
            activation: nonlinearity after each FC layer.
            obstacles_relative: feed the LSTM obstacle positions relative to the row's robot.
            obstacle_position_scale: factor on the obstacle positions the LSTM gets.
        """
        super().__init__()
        self.robot_features = robot_features
        self.target_features = target_features
        self._target_cols = slice(robot_features, robot_features + target_hidden)  # s̃^T's columns of Process
        self.target = nn.Linear(target_features, target_hidden)  # Encoder
        self.obstacles = ObstacleLSTM(obstacle_features, obstacle_hidden)
        self.process = nn.Linear(robot_features + target_hidden + obstacle_hidden, process_hidden)  # Process
        self.broadcast = nn.Linear(process_hidden, broadcast_hidden)  # Broadcast
        self.activation = make_activation(activation)
        self.obstacles_relative = obstacles_relative
        self.obstacle_position_scale = obstacle_position_scale

    def forward(
        self,
        target: torch.Tensor,
        robots: torch.Tensor,
        obstacles: torch.Tensor,
        obstacle_mask: torch.Tensor,
        unrolled: bool = False,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Encode each robot row.

        Args:
            target: (B, 4) target state s^T, shared by the rows.
            robots: (B, N, 5) row states s_j^r.
            obstacles: (B, N, M, 4) obstacles each row's robot sees, nearest first.
            obstacle_mask: (B, N, M) 1 where the slot is real.
            unrolled: run the obstacle LSTM step by step (:meth:`ObstacleLSTM.forward_unrolled`, exportable to
                ONNX) instead of as a packed sequence; the same result.

        Returns:
            s_jn: (B, N, 32) processed states s̃^jn.
            h: (B, N, 128) communication encodings h.
        """
        b, n, _ = robots.shape
        m, f = obstacles.shape[2:]
        s_target = self.activation(self.target(target))  # (B, 4) -> (B, 20)
        if self.obstacles_relative:  # p_k - p_j: positions are columns 2:4 of both row and obstacle states
            offset = torch.zeros_like(obstacles)
            offset[..., 2:4] = robots[:, :, None, 2:4]
            obstacles = obstacles - offset  # (B, N, M, 4); padding slots never reach the LSTM
        if self.obstacle_position_scale != 1.0:
            scale = torch.ones(obstacles.shape[-1], dtype=obstacles.dtype, device=obstacles.device)
            scale[2:4] = self.obstacle_position_scale
            obstacles = obstacles * scale  # (B, N, M, 4)
        lstm = self.obstacles.forward_unrolled if unrolled else self.obstacles
        s_obst = lstm(obstacles.reshape(b * n, m, f), obstacle_mask.reshape(b * n, m))  # (B*N, 10)
        s_obst = s_obst.reshape(b, n, s_obst.shape[-1])  # (B*N, 10) -> (B, N, 10)
        # Process FC on [s_j^r ‖ s̃^T ‖ s̃^o]: the same Linear(35, 32), applied part by part so the target's
        # share is computed once per observation (B rows) and broadcast over N, not once per robot row.
        w = self.process.weight  # (32, 35)
        cols = self._target_cols
        pre = F.linear(robots, w[:, : cols.start]) + F.linear(s_obst, w[:, cols.stop :])  # (B, N, 32)
        pre = pre + F.linear(s_target, w[:, cols], self.process.bias)[:, None, :]  # + (B, 1, 32)
        s_jn = self.activation(pre)
        h = self.activation(self.broadcast(s_jn))  # (B, N, 32) -> (B, N, 128)
        return s_jn, h
