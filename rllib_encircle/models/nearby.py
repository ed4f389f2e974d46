"""The robots one robot hears directly, nearest first, relative to itself: the input of the nearby-robot LSTM.

With ``EncircleModelConfig.nearby_hidden`` > 0 the module folds these into s̃^nb (an
:class:`~rllib_encircle.models.obstacle_lstm.ObstacleLSTM` of its own, fed farthest first like the obstacles)
and appends it to s^l. The same function serves the batched module (from the team view's rows and graph) and a
robot (``onboard.robot``, from the states on the broadcasts it heard), so both feed the LSTM the same numbers.
Shapes: B robots deciding, N candidate robots each, S = ``slots``.
"""

from __future__ import annotations

import torch

STATE = slice(0, 4)
"""The columns [v_x, v_y, p_x, p_y] of a robot row (the fifth, its distance to the target, is not relative)."""


def nearby_robots(
    own: torch.Tensor, others: torch.Tensor, heard: torch.Tensor, slots: int, position_scale: float = 1.0
) -> tuple[torch.Tensor, torch.Tensor]:
    """Each robot's ``slots`` nearest heard robots as [v_k - v_i, (p_k - p_i) * position_scale], nearest first.

    Args:
        own: (B, 4) [v_x, v_y, p_x, p_y] of the deciding robot.
        others: (B, N, 4) the same of N candidate robots (any frame: only differences are used).
        heard: (B, N) bool, True where the deciding robot hears that candidate (never itself).
        slots: S, how many to keep.
        position_scale: factor on the position differences (the obstacle LSTM's decimetres, say).

    Returns:
        near: (B, S, 4), zero in empty slots; mask: (B, S) bool, True where a slot holds a robot.

    Example:
        >>> own = torch.zeros(1, 4)
        >>> others = torch.tensor([[[0.0, 0.0, 0.5, 0.0], [0.0, 0.0, 0.1, 0.0], [0.0, 0.0, 0.2, 0.0]]])
        >>> near, mask = nearby_robots(own, others, torch.tensor([[True, True, False]]), slots=3)
        >>> near[0, :, 2].tolist(), mask.tolist()
        ([0.10000000149011612, 0.5, 0.0], [[True, True, False]])
    """
    rel = others - own[:, None, :]  # (B, N, 4)
    dist2 = rel[..., 2] * rel[..., 2] + rel[..., 3] * rel[..., 3]  # (B, N)
    dist2 = torch.where(heard, dist2, torch.inf)
    count = others.shape[1]
    if count < slots:  # pad the candidates so that there are always S to take
        pad = slots - count
        rel = torch.cat([rel, rel.new_zeros(rel.shape[0], pad, 4)], dim=1)
        dist2 = torch.cat([dist2, dist2.new_full((dist2.shape[0], pad), torch.inf)], dim=1)
        heard = torch.cat([heard, heard.new_zeros(heard.shape[0], pad)], dim=1)
    order = torch.argsort(dist2, dim=1, stable=True)[:, :slots]  # (B, S) nearest first
    mask = torch.gather(heard, 1, order)  # (B, S)
    near = torch.gather(rel, 1, order[..., None].expand(-1, -1, 4))  # (B, S, 4)
    scale = near.new_tensor([1.0, 1.0, position_scale, position_scale])
    return torch.where(mask[..., None], near * scale, 0.0), mask
