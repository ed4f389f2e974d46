"""The exact speed-ups of the policy's forward pass (``model.fast_forward``, on by default).

The paper's pass (:meth:`EncircleRLModule._paper_embeddings`) encodes every robot row of every
observation and runs GACM over each dense (N, N) team view. Three changes give the same outputs, logits,
values and gradients alike, for less work (``tests/test_model.py`` checks each against the paper's pass):

- trimmed padding: rows and obstacle slots that are padding in the whole batch are sliced off first;
- shared team views: the n robots of one world step usually hear the whole team, so their observations
  are the same team view up to ``self_index``; each distinct view is encoded and updated once;
- packed rows: only the real rows of those views are encoded and updated (GACM's W and F), not padding.

All three rest on the masking invariance: padding rows and slots are zeros without edges and are never read
out, so they influence nothing.
"""

from __future__ import annotations

import functools

import torch

from rllib_encircle.models.encoders import TeamEncoder
from rllib_encircle.models.gacm import GACM

PACK_MAX_SHARE = 0.9
"""Pack the computed rows only when they are at most this share of all rows: above it, the gathers and
scatters of packing cost more than the padding rows they skip."""


def team_view_groups(view: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Group identical team views: which observations can share one encoding and one GACM pass.

    Rows are hashed by a fixed random float64 projection, grouped by the hash, and the grouping is then
    checked exactly against the rows themselves; a hash collision (never seen) falls back to an exact
    ``torch.unique`` over the rows, so the result is always exact.

    Args:
        view: (B, D) each observation's team view, flattened, without ``self_index``.

    Returns:
        first: (G,) long, one representative observation per distinct view (its first occurrence).
        inverse: (B,) long, the group of each observation: ``view[first][inverse]`` equals ``view``.

    Example:
        >>> v = torch.tensor([[1.0, 2.0], [3.0, 4.0], [1.0, 2.0]])
        >>> first, inverse = team_view_groups(v)
        >>> first.tolist(), inverse.tolist()
        ([0, 1], [0, 1, 0])
    """
    keys = view.to(torch.float64) @ _hash_weights(view.shape[1], str(view.device))  # (B,)
    _, inverse = torch.unique(keys, return_inverse=True)
    first = _first_members(inverse)
    if not torch.equal(view[first][inverse], view):  # a collision: group exactly
        _, inverse = torch.unique(view, dim=0, return_inverse=True)
        first = _first_members(inverse)
    # Number groups by first occurrence, so the representatives keep batch order.
    order = torch.argsort(first)
    rank = torch.empty_like(order).scatter_(0, order, torch.arange(order.numel(), device=order.device))
    return first[order], rank[inverse]


@functools.lru_cache(maxsize=16)
def _hash_weights(d: int, device: str) -> torch.Tensor:
    """(D,) float64 projection of :func:`team_view_groups`, fixed per width, built once (a hot path)."""
    gen = torch.Generator(device="cpu").manual_seed(d)
    return (0.5 + torch.rand(d, generator=gen, dtype=torch.float64)).to(device)


def _first_members(inverse: torch.Tensor) -> torch.Tensor:
    """(G,) the smallest index of each group id 0..G-1 of ``inverse`` (B,)."""
    groups = int(inverse.max()) + 1 if inverse.numel() else 0
    index = torch.arange(inverse.numel(), device=inverse.device)
    return torch.full((groups,), inverse.numel(), device=inverse.device).scatter_reduce_(
        0, inverse, index, reduce="amin"
    )


def padding_extent(real: torch.Tensor, seen: torch.Tensor, me: torch.Tensor) -> tuple[int, int]:
    """How many leading robot rows and obstacle slots hold anything real in a batch.

    Args:
        real: (B, N) bool, real robot rows.
        seen: (B, N, M) bool, real obstacle slots of real rows.
        me: (B,) long, each observation's own row (kept even if not marked real).

    Returns:
        (n, m): rows past n and slots past m are padding in every observation; n >= 1.

    Example:
        >>> real = torch.tensor([[True, True, False, False], [True, False, True, False]])
        >>> seen = torch.zeros(2, 4, 3, dtype=torch.bool)
        >>> seen[0, 1, 1] = True
        >>> padding_extent(real, seen, torch.tensor([0, 1]))
        (3, 2)
    """
    rows_used = real.any(dim=0).index_fill(0, me, True)  # (N,)
    slots_used = seen.flatten(0, 1).any(dim=0)  # (M,)
    n, m = torch.stack([_count_to_last(rows_used), _count_to_last(slots_used)]).tolist()  # one host sync
    return max(int(n), 1), int(m)


def _count_to_last(used: torch.Tensor) -> torch.Tensor:
    """1 + index of the last True of a (K,) bool tensor, 0 if none (a 0-dim long tensor)."""
    ranks = torch.arange(1, used.numel() + 1, device=used.device) * used  # (K,), 0 where unused
    return torch.cat([ranks.new_zeros(1), ranks]).amax()


def fast_embeddings(
    encoder: TeamEncoder,
    gacm: GACM,
    target: torch.Tensor,
    robots: torch.Tensor,
    obstacles: torch.Tensor,
    real: torch.Tensor,
    seen: torch.Tensor,
    adjacency: torch.Tensor,
    me: torch.Tensor,
) -> torch.Tensor:
    """s^l of each observation's own robot, as the paper's pass computes it, with the three speed-ups.

    Args:
        encoder, gacm: the module's parts.
        target: (B, 4); robots: (B, N, 5) and obstacles: (B, N, M, 4), zero where padding; real: (B, N) bool
            robot rows; seen: (B, N, M) bool real obstacle slots of real rows; adjacency: (B, N, N); me: (B,) own row.

    Returns:
        (B, process_hidden + broadcast_hidden) [s̃^jn ‖ h̃(K)] of row ``me``.
    """
    b = robots.shape[0]
    n_used, m_used = padding_extent(real, seen, me)
    real, seen, robots = real[:, :n_used], seen[:, :n_used, :m_used], robots[:, :n_used]
    obstacles, adjacency = obstacles[:, :n_used, :m_used], adjacency[:, :n_used, :n_used]
    n = robots.shape[1]
    if b > 1:
        view = torch.cat(
            [t.reshape(b, -1).float() for t in (target, robots, obstacles, seen, real, adjacency > 0.5)], dim=1
        )  # (B, D)
        first, inverse = team_view_groups(view)  # (G,), (B,)
    else:
        first = inverse = torch.arange(b, device=me.device)
    # The one row each observation reads out: (its view, its own robot). Observations that share a
    # view and a robot (identical observations) read the same row once.
    read, read_of = torch.unique(inverse * n + me, return_inverse=True)  # (U,), (B,) flat into (G, N)
    adjacency, real = adjacency[first], real[first]  # (G, N, N), (G, N): the distinct views
    computed = real.flatten().index_fill(0, read, True)  # (G*N,) real rows and read-out rows
    rows = computed.nonzero().squeeze(1)  # (R,) only these rows are encoded and updated
    if rows.numel() > PACK_MAX_SHARE * computed.numel():  # packing would cost more than it saves
        rows = torch.arange(computed.numel(), device=me.device)  # (G*N,) every row of every view
    source = first[rows // n] * n + rows % n  # (R,) the same rows, flat into the batch's (B, N)
    # Each computed row is encoded as a team of one: the encoder works row by row, and the target's
    # encoding (4 -> 20) is cheap enough to repeat per row.
    s_jn, h = encoder(
        target[source // n],
        robots.reshape(b * n, -1)[source, None],
        obstacles.flatten(0, 1)[source, None],
        seen.flatten(0, 1)[source, None],
    )  # (R, 1, 32), (R, 1, 128)
    position = torch.searchsorted(rows, read)  # (U,) where the read rows are among the computed
    if read.numel() < rows.numel():  # the last round updates only the rows read out
        h_read = gacm.forward_rows(h[:, 0], rows, adjacency, real, position)  # (U, 128) h̃(K)
        s_read = s_jn[:, 0].index_select(0, position)  # (U, 32) s̃^jn
        return torch.cat([s_read, h_read], dim=-1).index_select(0, read_of)  # (B, 32 + 128)
    # As many rows read as computed (a gathered team: every robot reads its own row of a shared
    # view): the last round updates every row, and each observation picks its own.
    h_all = gacm.forward_rows(h[:, 0], rows, adjacency, real)  # (R, 128) h̃(K)
    return torch.cat([s_jn[:, 0], h_all], dim=-1).index_select(0, position[read_of])  # (B, 32 + 128)
