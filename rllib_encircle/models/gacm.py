"""Graph attention communication mechanism, GACM (paper Sec. III-A, eq. (4), Fig. 2).

Shapes: B observations (team views), N robot rows, H hidden (128 in the paper).
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F  # noqa: N812 (torch's own convention)

from rllib_encircle.models.config import ATTENTIONS, SIGMAS
from rllib_encircle.models.encoders import make_activation

"""Attention logits: ``gat``, the paper's eq. (4), LeakyReLU(aᵀ[E^i ‖ E^j]); ``gatv2``, aᵀ LeakyReLU(U E^i + V E^j)
(Brody et al., "How attentive are graph attention networks?", ICLR 2022)."""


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

    The paper's logits are *static*: LeakyReLU(a₁·E^i + a₂·E^j) is increasing in a₂·E^j whatever i is, so
    every robot ranks its neighbours alike, and no robot can weigh its own two bearing-neighbours above
    the rest. ``attention="gatv2"`` makes them dynamic, aᵀ LeakyReLU(U E^i + V E^j) with U, V of
    ``attention_hidden`` × H: the ranking of j can depend on i. The messages E^j and F are the same in both.

    σ defaults to ELU, the nonlinearity of the graph attention network the paper builds on (its
    ref. [18]). Only σ with σ(0) = 0 are offered: a robot without neighbours has an all-zero attention
    row, so its message sum is 0 and E_com = σ(0) = 0 as the paper asks, with no extra masking (sigmoid,
    σ(0) = 1/2, would hand isolated robots a constant message). F is one FC layer 2H → H with the
    model's activation (the paper: "a neural network F").
    """

    def __init__(
        self,
        hidden_size: int = 128,
        negative_slope: float = 0.2,
        activation: str = "tanh",
        sigma: str = "elu",
        attention: str = "gat",
        attention_hidden: int = 32,
    ) -> None:
        """Build W, the attention (a; or U, V and a) and F.

        Args:
            hidden_size: H, the size of h^i, E^i and h̃^i.
            negative_slope: LeakyReLU slope of the attention logits (0.2 as in GAT).
            activation: nonlinearity of F (see :func:`make_activation`).
            sigma: σ on the aggregated message, one of ``SIGMAS`` (all have σ(0) = 0).
            attention: ``gat`` (the paper's static logits) or ``gatv2`` (dynamic), see ``ATTENTIONS``.
            attention_hidden: A, the width of U E^i + V E^j with ``gatv2`` (unused with ``gat``).
        """
        super().__init__()
        if attention not in ATTENTIONS:
            raise ValueError(f"attention={attention!r} is not one of {ATTENTIONS}")
        self.hidden_size = hidden_size
        self.negative_slope = negative_slope
        self.attention_kind = attention
        self.transform = nn.Linear(hidden_size, hidden_size, bias=False)  # W ∈ R^{H×H}
        width = 2 * hidden_size if attention == "gat" else attention_hidden
        self.attention = nn.Parameter(torch.empty(width))  # a: (2H,) with gat, (A,) with gatv2
        bound = math.sqrt(6.0 / (width + 1))  # Xavier-uniform for a (width, 1) matrix, as in GAT
        nn.init.uniform_(self.attention, -bound, bound)
        if attention == "gatv2":  # U and V as one (2A, H) map: [U E ‖ V E] in one product
            self.pair = nn.Linear(hidden_size, 2 * attention_hidden, bias=False)
        self.update = nn.Linear(2 * hidden_size, hidden_size)  # F on [h^i ‖ E_com^i]
        self.activation = make_activation(activation)
        if sigma not in SIGMAS:
            raise ValueError(f"sigma={sigma!r} is not one of {SIGMAS} (sigma(0) must be 0)")
        self.sigma = make_activation(sigma)

    def forward(
        self, h: torch.Tensor, rows: torch.Tensor, edges: torch.Tensor, out: torch.Tensor | None = None
    ) -> torch.Tensor:
        """One communication round over the robot rows that are computed (all of them, or only the real ones).

        Args:
            h: (R, H) encodings h^i of the computed rows.
            rows: (R,) long, each computed row's flat index ``b * N + i`` into the (B, N) team views.
                Rows left out are treated as zero encodings; no edge may touch them.
            edges: (B, N, N) bool, True where robot i hears robot j (A_ij = 1). Must have no self edges
                and no edge touching a padding row; :class:`GACM` takes care of both.
            out: optional (Q,) long positions in ``0 .. R-1`` of the rows whose h̃^i is wanted (the last
                round needs only the rows that are read out); default all R.

        Returns:
            (R, H) updated encodings h̃ of the computed rows, or (Q, H) of the ``out`` rows.
        """
        b, n, _ = edges.shape
        hid = self.hidden_size
        e = self.transform(h)  # (R, H)
        # gat: aᵀ[E^i ‖ E^j] = a[:H]·E^i + a[H:]·E^j, both halves for every row in one product, then
        # broadcast to pairs, which avoids building the (B, N, N, 2H) concatenation. gatv2: [U E ‖ V E].
        scores = e @ self.attention.view(2, hid).T if self.attention_kind == "gat" else self.pair(e)  # (R, 2|2A)
        # Back to the dense (B, N) layout for the attention, which is cheap beside W and F: rows left
        # out hold zeros and have no edges, so they get weight 0 exactly.
        width = scores.shape[1]
        if rows.numel() == b * n:  # every row computed (rows is then 0 .. B*N - 1): already dense
            e_views, s_views = e.view(b, n, hid), scores.view(b, n, width)
        else:
            e_views = e.new_zeros(b * n, hid).index_copy(0, rows, e).view(b, n, hid)  # (B, N, H)
            s_views = scores.new_zeros(b * n, width).index_copy(0, rows, scores).view(b, n, width)  # (B, N, 2|2A)
        half = width // 2  # 1 with gat (a[:H]·E^i + a[H:]·E^j), A with gatv2 (U E^i + V E^j)
        pair = F.leaky_relu(
            s_views[:, :, None, :half] + s_views[:, None, :, half:], self.negative_slope
        )  # (B, N, N, 1|A)
        logits = pair[..., 0] if self.attention_kind == "gat" else pair @ self.attention  # (B, N_i, N_j)
        alpha = masked_softmax(logits, edges)  # eq. (4)
        # A row without neighbours has alpha = 0 exactly, so the sum is 0 and sigma(0) = 0 gives E_com = 0.
        wanted = rows if out is None else rows[out]  # (Q,) flat indices
        h_q = h if out is None else h.index_select(0, out)  # (Q, H)
        e_com = (alpha @ e_views).view(b * n, hid)  # (B*N, H) message sums
        e_com = self.sigma(e_com if out is None and rows.numel() == b * n else e_com.index_select(0, wanted))
        # F([h ‖ E_com]) with the two column blocks of one Linear(2H, H): the same map without the
        # (Q, 2H) concatenation; the second product accumulates in place into the first.
        w = self.update.weight  # (H, 2H)
        updated = F.linear(h_q, w[:, :hid], self.update.bias)  # (Q, H)
        updated.addmm_(e_com, w[:, hid:].T)
        return self.activation(updated)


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
        attention: str = "gat",
        attention_hidden: int = 32,
    ) -> None:
        """Build the round layers.

        Args:
            hidden_size: H.
            rounds: K >= 1 communication rounds.
            shared: one layer for all rounds (True) or one per round.
            negative_slope: LeakyReLU slope of the attention logits.
            activation: nonlinearity of each round's update F.
            sigma: σ of eq. (4)'s message (see :class:`GACMLayer`).
            attention: the attention logits, ``gat`` (the paper's) or ``gatv2`` (see :class:`GACMLayer`).
            attention_hidden: A, the width of the ``gatv2`` logits.
        """
        super().__init__()
        if rounds < 1:
            raise ValueError(f"rounds={rounds} must be >= 1")
        self.rounds = rounds
        self.shared = shared
        self.layers = nn.ModuleList(
            GACMLayer(hidden_size, negative_slope, activation, sigma, attention, attention_hidden)
            for _ in range(1 if shared else rounds)
        )

    def forward(
        self, h: torch.Tensor, adjacency: torch.Tensor, robot_mask: torch.Tensor, query: torch.Tensor | None = None
    ) -> torch.Tensor:
        """K masked communication rounds over every row of dense (B, N) team views.

        Args:
            h: (B, N, H) encodings of every robot row.
            adjacency: (B, N, N) communication graph (1 = edge); self edges are ignored.
            robot_mask: (B, N) 1 for real robot rows; edges to or from other rows are ignored.
            query: optional (B,) row per observation whose h̃(K) alone is wanted (the readout row).

        Returns:
            (B, N, H) h̃(K), rows with ``robot_mask`` 0 holding unused values; or (B, H) with ``query``.
        """
        b, n, hid = h.shape
        if robot_mask.shape != (b, n):
            raise ValueError(f"expected robot_mask (B, N) = {(b, n)}, got {tuple(robot_mask.shape)}")
        rows = torch.arange(b * n, device=h.device)  # (B*N,) every row is computed
        # Every row is computed, so a row's flat index b * N + i is also its position among them.
        read = None if query is None else torch.arange(b, device=h.device) * n + query  # (B,)
        out = self.forward_rows(h.reshape(b * n, hid), rows, adjacency, robot_mask, read)
        return out.view(b, n, hid) if query is None else out

    def forward_rows(
        self,
        h: torch.Tensor,
        rows: torch.Tensor,
        adjacency: torch.Tensor,
        robot_mask: torch.Tensor,
        read: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """K masked communication rounds computed on chosen rows only (the real ones, say).

        Every round's W and F, the bulk of the work, run on the R computed rows; the attention runs
        in the dense (B, N) layout, where the rows left out are zeros without edges. That is exact when
        the rows left out are padding (``robot_mask`` 0): no edge touches them, so they influence nothing.

        Args:
            h: (R, H) encodings of the computed rows.
            rows: (R,) long, increasing flat indices ``b * N + i`` of the computed rows.
            adjacency: (B, N, N) communication graph (1 = edge); self edges are ignored.
            robot_mask: (B, N) 1 for real robot rows; edges to or from other rows are ignored. Every real
                row must be in ``rows``.
            read: optional (Q,) long positions in ``0 .. R-1`` (into ``rows``) of the rows whose h̃(K) is
                wanted; default all R.

        Returns:
            (R, H) h̃(K) of the computed rows, or (Q, H) of the ``read`` rows.
        """
        b, n = robot_mask.shape
        if adjacency.shape != (b, n, n) or rows.ndim != 1 or h.shape[0] != rows.numel():
            raise ValueError(
                f"expected adjacency (B, N, N) = {(b, n, n)} and h (R, H) with R = {rows.numel()} rows, "
                f"got {tuple(adjacency.shape)} and {tuple(h.shape)}"
            )
        real = robot_mask > 0.5  # (B, N)
        not_self = ~torch.eye(n, dtype=torch.bool, device=h.device)  # (N, N)
        edges = (adjacency > 0.5) & real[:, :, None] & real[:, None, :] & not_self  # (B, N_i, N_j)
        for k in range(self.rounds):
            last = k == self.rounds - 1
            h = self.layers[0 if self.shared else k](h, rows, edges, read if last else None)
        return h
