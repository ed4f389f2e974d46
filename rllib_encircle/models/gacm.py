"""Graph attention communication mechanism, GACM (paper Sec. III-A, eq. (4), Fig. 2).

Shapes: B observations (team views), N robot rows, H hidden (128 in the paper).
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F  # noqa: N812 (torch's own convention)

from rllib_encircle.models.encoders import make_activation

SIGMAS: tuple[str, ...] = ("elu", "tanh", "relu", "silu")


def masked_softmax(scores: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Softmax over the last axis restricted to ``mask``; all-masked rows give all zeros (not NaN).

    Args:
        scores: (..., N) logits.
        mask: (..., N) bool, True where an entry takes part.

    Returns:
        (..., N) weights: summing to 1 over the masked entries of a row, exactly 0 elsewhere.

    Example:
        >>> w = masked_softmax(torch.zeros(2, 3), torch.tensor([[True, True, False], [False, False, False]]))
        >>> w.tolist()
        [[0.5, 0.5, 0.0], [0.0, 0.0, 0.0]]
    """
    # Fill with the most negative finite value, not -inf: an all-masked row then shifts to 0 instead of
    # producing inf - inf = NaN, and the exp of a masked entry is exactly 0 beside any real one.
    filled = torch.where(mask, scores, torch.finfo(scores.dtype).min)
    shifted = filled - filled.amax(dim=-1, keepdim=True).detach()  # softmax is shift-invariant
    weights = torch.exp(shifted) * mask
    return weights / weights.sum(dim=-1, keepdim=True).clamp_min(torch.finfo(scores.dtype).tiny)


class GACMLayer(nn.Module):
    """One round of eq. (4): attend over graph neighbours, then update each robot's encoding.

    E^i = W h^i; α_ij = softmax over neighbours j of LeakyReLU(aᵀ[E^i ‖ E^j]) (0 off the graph);
    E_com^i = σ(Σ_j α_ij E^j); h̃^i = F([h^i ‖ E_com^i]).

    σ defaults to ELU, the nonlinearity of the graph attention network the paper builds on (its
    ref. [18]). Only σ with σ(0) = 0 are offered: a robot without neighbours has an all-zero attention
    row, so its message sum is 0 and E_com = σ(0) = 0 as the paper asks, with no extra masking (sigmoid,
    σ(0) = 1/2, would hand isolated robots a constant message). F is one FC layer 2H → H with the
    model's activation (the paper: "a neural network F").
    """

    def __init__(
        self, hidden_size: int = 128, negative_slope: float = 0.2, activation: str = "tanh", sigma: str = "elu"
    ) -> None:
        """Build W, a and F.

        Args:
            hidden_size: H, the size of h^i, E^i and h̃^i.
            negative_slope: LeakyReLU slope of the attention logits (0.2 as in GAT).
            activation: nonlinearity of F (see :func:`make_activation`).
            sigma: σ on the aggregated message, one of ``SIGMAS`` (all have σ(0) = 0).
        """
        super().__init__()
        self.hidden_size = hidden_size
        self.negative_slope = negative_slope
        self.transform = nn.Linear(hidden_size, hidden_size, bias=False)  # W ∈ R^{H×H}
        self.attention = nn.Parameter(torch.empty(2 * hidden_size))
        bound = math.sqrt(6.0 / (2 * hidden_size + 1))  # Xavier-uniform for a (2H, 1) matrix, as in GAT
        nn.init.uniform_(self.attention, -bound, bound)
        self.update = nn.Linear(2 * hidden_size, hidden_size)  # F on [h^i ‖ E_com^i]
        self.activation = make_activation(activation)
        if sigma not in SIGMAS:
            raise ValueError(f"sigma={sigma!r} is not one of {SIGMAS} (sigma(0) must be 0)")
        self.sigma = make_activation(sigma)

    def forward(self, h: torch.Tensor, adjacency: torch.Tensor, query: torch.Tensor | None = None) -> torch.Tensor:
        """One communication round, for every robot or only for one row per observation.

        Args:
            h: (B, N, H) encodings h^i.
            adjacency: (B, N, N) bool, True where robot i hears robot j (A_ij = 1). Must have no self
                edges and no edge touching a padding row; :class:`GACM` takes care of both.
            query: optional (B,) row index i per observation; then only h̃^i is computed (the last
                round needs no other row), which skips the update of the N - 1 rows nobody reads.

        Returns:
            (B, N, H) updated encodings h̃, or (B, H) h̃^i of the ``query`` rows.
        """
        hid = self.hidden_size
        e = self.transform(h)  # (B, N, H)
        # aᵀ[E^i ‖ E^j] = a[:H]·E^i + a[H:]·E^j: both halves for every robot in one product, then
        # broadcast to pairs, which avoids building the (B, N, N, 2H) concatenation.
        scores = e @ self.attention.view(2, hid).T  # (B, N, 2)
        if query is None:
            h_q, s_q, edges = h, scores[..., 0], adjacency  # (B, Q = N, ...)
        else:
            rows = torch.arange(h.shape[0], device=h.device)
            h_q, s_q, edges = h[rows, query, None], scores[rows, query, None, 0], adjacency[rows, query, None]
        logits = s_q[:, :, None] + scores[:, None, :, 1]  # (B, Q, N_j)
        alpha = masked_softmax(F.leaky_relu(logits, self.negative_slope), edges)  # eq. (4)
        # A row without neighbours has alpha = 0 exactly, so the sum is 0 and sigma(0) = 0 gives E_com = 0.
        e_com = self.sigma(alpha @ e)  # (B, Q, N_j) @ (B, N_j, H) -> (B, Q, H)
        # F([h ‖ E_com]) with the two column blocks of one Linear(2H, H): the same map without the
        # (B, Q, 2H) concatenation; the second product accumulates in place into the first.
        w = self.update.weight  # (H, 2H)
        out = F.linear(h_q, w[:, :hid], self.update.bias)  # (B, Q, H)
        out.view(-1, hid).addmm_(e_com.reshape(-1, hid), w[:, hid:].T)
        out = self.activation(out)
        return out if query is None else out[:, 0]


class GACM(nn.Module):
    """K rounds of :class:`GACMLayer` (K-hop communication, Sec. III-A): h → h̃(1) → … → h̃(K).

    By default the rounds share one layer. The paper names a single W ∈ R^{128×128} and a ∈ R^{256}
    (Sec. IV-B) and draws the hops as the same GACM applied again; shared weights also keep the
    parameter count at one layer's and treat every hop alike. ``shared=False`` gives each round its own.

    Information moves one graph edge per round, so after K rounds robot i depends only on robots at
    most K hops away, and padding rows (``robot_mask`` 0) take no part at all.

    Example:
        >>> gacm = GACM(hidden_size=8, rounds=2)
        >>> adjacency = torch.tensor([[[0.0, 1.0], [1.0, 0.0]]])
        >>> gacm(torch.randn(1, 2, 8), adjacency, torch.ones(1, 2)).shape
        torch.Size([1, 2, 8])
    """

    def __init__(
        self,
        hidden_size: int = 128,
        rounds: int = 3,
        shared: bool = True,
        negative_slope: float = 0.2,
        activation: str = "tanh",
        sigma: str = "elu",
    ) -> None:
        """Build the round layers.

        Args:
            hidden_size: H.
            rounds: K >= 1 communication rounds.
            shared: one layer for all rounds (True) or one per round.
            negative_slope: LeakyReLU slope of the attention logits.
            activation: nonlinearity of each round's update F.
            sigma: σ of eq. (4)'s message (see :class:`GACMLayer`).
        """
        super().__init__()
        if rounds < 1:
            raise ValueError(f"rounds={rounds} must be >= 1")
        self.rounds = rounds
        self.shared = shared
        self.layers = nn.ModuleList(
            GACMLayer(hidden_size, negative_slope, activation, sigma) for _ in range(1 if shared else rounds)
        )

    def forward(
        self, h: torch.Tensor, adjacency: torch.Tensor, robot_mask: torch.Tensor, query: torch.Tensor | None = None
    ) -> torch.Tensor:
        """K masked communication rounds.

        Args:
            h: (B, N, H) encodings of every robot row.
            adjacency: (B, N, N) communication graph (1 = edge); self edges are ignored.
            robot_mask: (B, N) 1 for real robot rows; edges to or from other rows are ignored.
            query: optional (B,) row per observation whose h̃(K) alone is wanted (the readout row).

        Returns:
            (B, N, H) h̃(K), rows with ``robot_mask`` 0 holding unused values; or (B, H) with ``query``.
        """
        b, n, _ = h.shape
        if adjacency.shape != (b, n, n) or robot_mask.shape != (b, n):
            raise ValueError(
                f"expected adjacency (B, N, N) = {(b, n, n)} and robot_mask (B, N) = {(b, n)}, "
                f"got {tuple(adjacency.shape)} and {tuple(robot_mask.shape)}"
            )
        real = robot_mask > 0.5  # (B, N)
        not_self = ~torch.eye(n, dtype=torch.bool, device=h.device)  # (N, N)
        edges = (adjacency > 0.5) & real[:, :, None] & real[:, None, :] & not_self  # (B, N_i, N_j)
        for k in range(self.rounds):
            last = k == self.rounds - 1
            h = self.layers[0 if self.shared else k](h, edges, query if last else None)
        return h
