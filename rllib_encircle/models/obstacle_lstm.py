"""Obstacle LSTM (paper Sec. III-B, Fig. 3): fold a variable number of obstacles into one vector.

Shapes: R rows (one per robot row of every observation, R = B*N), M obstacle slots, F = 4 features
[v_x, v_y, p_x, p_y], H hidden (10 in the paper).
"""

from __future__ import annotations

from typing import cast

import torch
from torch import nn
from torch.nn.utils.rnn import pack_padded_sequence


def farthest_first(mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per row, the real slots' indices in feeding order (last real slot first, slot order reversed).

    Obstacles arrive nearest first, so this order feeds the farthest first and the nearest last; the
    remaining (padding) positions point at padding slots. Works for any mask, not only a prefix.

    Args:
        mask: (R, M) bool, True where the slot holds a real obstacle.

    Returns:
        order: (R, M) long, slot to feed at each step; steps >= the row's count are padding.
        lengths: (R,) long, real obstacles per row.

    Example:
        >>> order, lengths = farthest_first(torch.tensor([[True, True, True, False], [False, True, False, True]]))
        >>> order.tolist(), lengths.tolist()
        ([[2, 1, 0, 3], [3, 1, 0, 2]], [3, 2])
    """
    _, slots = mask.shape
    lengths = mask.sum(dim=1)  # (R,)
    compact = torch.argsort((~mask).to(torch.uint8), dim=1, stable=True)  # (R, M): real slots first, in order
    step = torch.arange(slots, device=mask.device)[None, :]  # (1, M)
    pick = torch.where(step < lengths[:, None], lengths[:, None] - 1 - step, step)  # reverse the real prefix
    return torch.gather(compact, 1, pick), lengths


LSTM_WEIGHTS = ("weight_ih_l0", "weight_hh_l0", "bias_ih_l0", "bias_hh_l0")
"""``nn.LSTM``'s one-layer weights, which :meth:`ObstacleLSTM.forward_unrolled` applies step by step."""


class ObstacleLSTM(nn.Module):
    """An LSTM over a robot's obstacles, fed farthest first so the nearest obstacle comes last.

    Each row's real obstacles (``mask`` 1) are gathered into a sequence farthest → nearest and run as a
    packed sequence of its own length, so padding slots never touch the state and the result does not
    depend on M_max. The final hidden state is s̃^o; a row without obstacles gets a zero vector (never
    NaN). Packing runs the fused LSTM kernel (oneDNN on CPU, cuDNN on GPU): cheaper, forward and
    backward, than a Python step loop over ``nn.LSTMCell`` on this many short rows.

    Example:
        >>> lstm = ObstacleLSTM()
        >>> out = lstm(torch.zeros(3, 4, 4), torch.tensor([[1, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0]]))
        >>> out.shape, bool(out[2].abs().sum() == 0)
        (torch.Size([3, 10]), True)
    """

    def __init__(self, input_size: int = 4, hidden_size: int = 10) -> None:
        """Build the LSTM.

        Args:
            input_size: F, features per obstacle.
            hidden_size: H, size of s̃^o.
        """
        super().__init__()
        self.input_size = input_size
        self.hidden_size = hidden_size
        self.lstm = nn.LSTM(input_size, hidden_size, batch_first=True)

    def forward(self, obstacles: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Encode each row's obstacles.

        Args:
            obstacles: (R, M, F) obstacle states, nearest first.
            mask: (R, M) 1 (or True) where the slot holds a real obstacle.

        Returns:
            (R, H) final hidden state per row; zero for rows without obstacles.
        """
        if obstacles.dim() != 3 or obstacles.shape[-1] != self.input_size:
            raise ValueError(f"obstacles must be (R, M, {self.input_size}), got {tuple(obstacles.shape)}")
        if mask.shape != obstacles.shape[:2]:
            raise ValueError(f"mask must be (R, M) = {tuple(obstacles.shape[:2])}, got {tuple(mask.shape)}")
        rows, slots = mask.shape
        if rows == 0 or slots == 0:  # M_max = 0: nothing to encode
            return obstacles.new_zeros(rows, self.hidden_size)
        valid = mask > 0.5 if mask.dtype.is_floating_point else mask.bool()  # (R, M)
        # "Fed into LSTM in reverse order sorted by distance" (Sec. III-B): farthest first, nearest last.
        order, lengths = farthest_first(valid)  # (R, M), (R,)
        seq = torch.gather(obstacles, 1, order[..., None].expand(-1, -1, self.input_size))  # (R, M, F)
        # Packing needs lengths >= 1 (on the CPU): an empty row runs one padding step, then is zeroed.
        packed = pack_padded_sequence(seq, lengths.clamp_min(1).cpu(), batch_first=True, enforce_sorted=False)
        _, (h_n, _) = self.lstm(packed)  # h_n: (1, R, H), in the original row order
        return torch.where(lengths[:, None] > 0, h_n[0], 0.0)  # (R, H)

    def forward_unrolled(self, obstacles: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """:meth:`forward` as M explicit LSTM steps, each applied only where its slot is real.

        The same result (to float rounding): the slots run last to first, which feeds the real ones
        farthest first, and a padding slot leaves the state as it is. No packed sequence and no
        data-dependent length, so it exports to ONNX (:mod:`rllib_encircle.onboard.onnx_export`) with a
        fixed number of slots; the batched module keeps the packed kernel, which is faster over many rows.

        Args:
            obstacles: (R, M, F) obstacle states, nearest first.
            mask: (R, M) 1 where the slot holds a real obstacle.

        Returns:
            (R, H) final hidden state per row; zero for rows without obstacles.
        """
        lstm = self.lstm
        rows, slots = obstacles.shape[:2]
        h = obstacles.new_zeros(rows, self.hidden_size)  # (R, H)
        c = obstacles.new_zeros(rows, self.hidden_size)
        w_ih, w_hh, b_ih, b_hh = (cast(torch.Tensor, getattr(lstm, name)) for name in LSTM_WEIGHTS)  # (4H, F), (4H, H)
        inputs = obstacles @ w_ih.T + (b_ih + b_hh)  # (R, M, 4H), gates i, f, g, o: every slot's input share
        real = mask > 0.5 if mask.dtype.is_floating_point else mask.bool()  # (R, M)
        for t in range(slots - 1, -1, -1):  # nearest-first slots, run last to first: farthest first
            gates = inputs[:, t] + h @ w_hh.T  # (R, 4H)
            i, f, g, o = gates.chunk(4, dim=1)
            c_next = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
            h_next = torch.sigmoid(o) * torch.tanh(c_next)
            keep = real[:, t, None]  # (R, 1)
            h, c = torch.where(keep, h_next, h), torch.where(keep, c_next, c)
        return h
