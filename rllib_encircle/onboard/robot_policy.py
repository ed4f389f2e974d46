"""``RobotPolicy``: the shared module's weights as the three pieces one robot runs each step.

Robot j's step (the paper's Fig. 2 and 4, from the robot's side), with H = broadcast_hidden, W = the width
of an attention key (1 with ``gat``, A = attention_hidden with ``gatv2``), S obstacle slots and J neighbour
slots:

1. ``encode``: its own sensing → s̃^jn (32), h (H), and the first round's broadcast: E = W h (H) and the
   attention key (W); it keeps its attention query (W) to itself.
2. ``round`` k = 1 … K-1: from the broadcasts of the neighbours it heard → its updated h and the next round's
   broadcast (eq. (4)).
3. ``decide``: the last round's update, then the actor: action logits. A module with ``nearby_hidden`` also
   folds the robots it heard directly (their states ride on round 1's broadcasts) into s̃^nb here.

Beyond E and the key (and, with ``nearby_hidden``, its velocity and position) a robot never needs a neighbour's
state: that is the message. Rows are batched
(leading axis R) so that the same pieces serve one robot (R = 1) and tests; no piece mixes rows.

The weights are the module's own, under the same names (``encoder.*``, ``gacm.*``, ``actor.*``), so a module's
state dict loads as it is (the critic is left out: a robot does not need it).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from torch import nn
from torch.nn import functional as F  # noqa: N812 (torch's own convention)

from rllib_encircle.models.config import EncircleModelConfig
from rllib_encircle.models.gacm import GACMLayer, masked_softmax
from rllib_encircle.models.parts import build_actor, build_encoder, build_gacm, build_nearby
from rllib_encircle.sim.observe import OBSTACLE_FEATURES, ROBOT_FEATURES, TARGET_FEATURES

Broadcast = tuple[torch.Tensor, torch.Tensor, torch.Tensor]
"""(e (R, H), query (R, W), key (R, W)): a round's E = W h and attention halves; e and key are sent."""


class RobotPolicy(nn.Module):
    """The actor of the shared policy, cut into the pieces one robot runs (see the module docstring).

    Example:
        >>> policy = RobotPolicy(EncircleModelConfig(), n_actions=4)
        >>> s, h, e, query, key = policy.encode(torch.zeros(1, 4), torch.zeros(1, 5), torch.zeros(1, 2, 4),
        ...                                     torch.zeros(1, 2))
        >>> tuple(s.shape), tuple(h.shape), tuple(key.shape)
        ((1, 32), (1, 128), (1, 1))
        >>> heard = torch.zeros(1, 1, 128), torch.zeros(1, 1, 1), torch.zeros(1, 1)  # one empty slot: nobody heard
        >>> policy.decide(s, h, query, *heard).shape
        torch.Size([1, 4])
    """

    def __init__(
        self,
        config: EncircleModelConfig,
        n_actions: int,
        robot_features: int = ROBOT_FEATURES,
        target_features: int = TARGET_FEATURES,
        obstacle_features: int = OBSTACLE_FEATURES,
    ) -> None:
        """Build the encoder, GACM layers and actor with the module's sizes (weights as initialised).

        Args:
            config: the module's ``EncircleModelConfig``.
            n_actions: actions of the module's action set.
            robot_features, target_features, obstacle_features: the observation's feature sizes.
        """
        super().__init__()
        self.config = config
        self.n_actions = n_actions
        self.encoder = build_encoder(config, robot_features, target_features, obstacle_features)
        self.gacm = build_gacm(config)
        self.nearby = build_nearby(config)
        self.actor = build_actor(config, n_actions)

    @property
    def rounds(self) -> int:
        """K, communication rounds per step."""
        return self.gacm.rounds

    @property
    def key_width(self) -> int:
        """W, the width of an attention key (and query): 1 with ``gat``, ``attention_hidden`` with ``gatv2``."""
        return 1 if self.config.gacm_attention == "gat" else self.config.attention_hidden

    @property
    def nearby_slots(self) -> int:
        """S of the nearby-robot input ``decide`` takes; 0 for a module without the nearby-robot LSTM."""
        return self.config.nearby_slots if self.nearby is not None else 0

    @property
    def hidden(self) -> int:
        """H, the width of h and of E."""
        return self.config.broadcast_hidden

    def layer(self, k: int) -> GACMLayer:
        """The GACM layer of round k (0-based; the one shared layer when rounds share weights)."""
        return self.gacm.layers[0 if self.gacm.shared else k]  # type: ignore[return-value]

    def encode(
        self, target: torch.Tensor, robot: torch.Tensor, obstacles: torch.Tensor, obstacle_mask: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """A robot's own sensing → its features and the first round's broadcast.

        Args:
            target: (R, 4) the target's state as the robot senses it.
            robot: (R, 5) its own state [v_x, v_y, p_x, p_y, distance to target].
            obstacles: (R, S, 4) the obstacles it sees, nearest first, zero where padding.
            obstacle_mask: (R, S) 1 where a slot is real.

        Returns:
            s: (R, process_hidden) s̃^jn; h: (R, H); e (R, H), query (R, W), key (R, W): round 1's broadcast.
        """
        real = obstacle_mask > 0.5  # (R, S)
        obstacles = torch.where(real[..., None], obstacles, 0.0)  # as the module masks padding
        s, h = self.encoder(target, robot[:, None], obstacles[:, None], real[:, None], unrolled=True)
        s, h = s[:, 0], h[:, 0]  # (R, 32), (R, H)
        return (s, h, *self.broadcast(h, 0))

    def broadcast(self, h: torch.Tensor, k: int) -> Broadcast:
        """Round k's (0-based) broadcast of encodings h (R, H): E = W h, and the attention query and key.

        With ``gat`` (eq. (4)), the logit of i hearing j is LeakyReLU(a₁·E^i + a₂·E^j): query a₁·E^i, key
        a₂·E^j. With ``gatv2`` it is aᵀ LeakyReLU(U E^i + V E^j): query U E^i, key V E^j.
        """
        layer = self.layer(k)
        e = layer.transform(h)  # (R, H)
        gat = layer.attention_kind == "gat"
        halves = e @ layer.attention.view(2, layer.hidden_size).T if gat else layer.pair(e)  # (R, 2) or (R, 2A)
        width = halves.shape[1] // 2
        return e, halves[:, :width], halves[:, width:]

    def update(
        self,
        h: torch.Tensor,
        query: torch.Tensor,
        heard_e: torch.Tensor,
        heard_key: torch.Tensor,
        heard_mask: torch.Tensor,
        k: int,
    ) -> torch.Tensor:
        """Round k's (0-based) update of eq. (4): attend over the neighbours heard, then F([h ‖ E_com]).

        Args:
            h: (R, H) own encoding; query: (R, W) own attention query of this round.
            heard_e: (R, J, H) and heard_key: (R, J, W): the broadcasts heard, in J slots.
            heard_mask: (R, J) 1 where a slot holds a broadcast, J >= 1; a robot that heard nobody (all slots
                masked) gets E_com = σ(0) = 0, as in the batched module.

        Returns:
            (R, H) h̃ after this round.
        """
        layer = self.layer(k)
        pair = F.leaky_relu(query[:, None, :] + heard_key, layer.negative_slope)  # (R, J, W)
        logits = pair[..., 0] if layer.attention_kind == "gat" else pair @ layer.attention  # (R, J)
        alpha = masked_softmax(logits, heard_mask > 0.5)  # (R, J)
        e_com = layer.sigma(torch.bmm(alpha[:, None, :], heard_e)[:, 0])  # (R, H)
        w = layer.update.weight  # (H, 2H): F on [h ‖ E_com]
        hid = layer.hidden_size
        return layer.activation(F.linear(h, w[:, :hid], layer.update.bias) + e_com @ w[:, hid:].T)

    def round(
        self,
        k: int,
        h: torch.Tensor,
        query: torch.Tensor,
        heard_e: torch.Tensor,
        heard_key: torch.Tensor,
        heard_mask: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Round k = 1 … K-1 (1-based): update with what was heard, then the broadcast of round k + 1.

        Returns:
            h (R, H), e (R, H), query (R, W), key (R, W).
        """
        h = self.update(h, query, heard_e, heard_key, heard_mask, k - 1)
        return (h, *self.broadcast(h, k))

    def decide(
        self,
        s: torch.Tensor,
        h: torch.Tensor,
        query: torch.Tensor,
        heard_e: torch.Tensor,
        heard_key: torch.Tensor,
        heard_mask: torch.Tensor,
        near: torch.Tensor | None = None,
        near_mask: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Round K's update, then the actor on s^l = [s̃^jn ‖ h̃(K) (‖ s̃^nb)]: (R, n_actions) logits.

        Args:
            near: (R, S, 4) and near_mask: (R, S), ``models.nearby.nearby_robots`` of the robots heard in round 1;
                needed exactly when the module has ``nearby_hidden``.
        """
        h = self.update(h, query, heard_e, heard_key, heard_mask, self.rounds - 1)
        if self.nearby is None:
            return self.actor(torch.cat([s, h], dim=-1))
        if near is None or near_mask is None:
            raise ValueError("this module folds the nearby robots into its decision: pass near and near_mask")
        return self.actor(torch.cat([s, h, self.nearby.forward_unrolled(near, near_mask)], dim=-1))

    @classmethod
    def from_module(cls, module: Any) -> RobotPolicy:
        """The robot pieces of a built ``EncircleRLModule`` (its weights copied in its float type, the critic left
        out)."""
        space = module.observation_space
        policy = cls(
            module.encircle_config,
            int(module.action_space.n),
            robot_features=int(space["robots"].shape[-1]),
            target_features=int(space["target"].shape[-1]),
            obstacle_features=int(space["obstacles"].shape[-1]),
        )
        policy.to(next(module.parameters()).dtype)
        policy.load_module_state(module.state_dict())
        return policy.eval()

    def load_module_state(self, state: Mapping[str, Any]) -> None:
        """Load a module's state dict (its ``critic.*`` weights ignored); every other weight must fit.

        Raises:
            ValueError: a weight is missing, unexpected or of another shape.
        """
        mine = {k: torch.as_tensor(v) for k, v in state.items() if not k.startswith("critic.")}
        try:
            self.load_state_dict(mine, strict=True)
        except RuntimeError as err:
            raise ValueError(f"the weights do not fit RobotPolicy ({str(err).splitlines()[0]})") from None
