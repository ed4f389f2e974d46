"""One learner-sized training step of the policy module, for benchmarks that time what a PPO minibatch costs."""

from __future__ import annotations

from typing import Any

import torch


def timing_step(
    module: Any, optimizer: torch.optim.Optimizer, obs: dict[str, torch.Tensor], actions: torch.Tensor
) -> None:
    """Forward (``forward_train``), value head on the embeddings, a policy-gradient-like loss, backward, step.

    The same work per observation as one PPO minibatch of the learner, without RLlib around it.

    Args:
        module: an ``EncircleRLModule``.
        optimizer: over the module's parameters.
        obs: (B, ...) observation tensors (``OBS_KEYS``).
        actions: (B,) long, the actions whose log-probabilities the loss raises.
    """
    out = module.forward_train({"obs": obs})
    values = module.compute_values({"obs": obs}, out["embeddings"])  # (B,)
    log_p = torch.log_softmax(out["action_dist_inputs"], dim=-1).gather(1, actions[:, None])  # (B, 1)
    loss = -log_p.mean() + values.square().mean()
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()
