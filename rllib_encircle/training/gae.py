"""Generalized advantage estimation on time-major rollouts of B worlds x N robot slots, vectorised.

RLlib computes GAE in its learner connector, one Python loop step per row of the whole train batch
(``ray.rllib.utils.postprocessing.value_predictions.compute_value_targets``). Here the loop runs over
the T steps of a rollout only; every step is one vector operation over all B x N slots. The convention
is RLlib's (Gymnasium's):

- a step that *terminates* its episode (the target encircled) has no successor: its next value is 0;
- a step that *truncates* it (the time limit) bootstraps from the value of its final observation;
- the last step of a rollout that did not end its episode bootstraps from the value of the observation
  the next rollout starts from, as RLlib does at an episode chunk's end (the caller marks that step
  ``ended`` and puts the value in ``bootstrap``);
- the advantage does not propagate across any of these boundaries.

``tests/test_team_runner.py`` checks the value targets and advantages against RLlib's own connector
pipeline on the same episodes.
"""

from __future__ import annotations

import numpy as np


def value_targets(
    rewards: np.ndarray,
    values: np.ndarray,
    ended: np.ndarray,
    bootstrap: np.ndarray,
    gamma: float,
    lambda_: float,
) -> np.ndarray:
    """GAE(gamma, lambda) value targets of every step of every slot.

    Args:
        rewards: (T, B, N) r_t of each robot slot (any value where a slot is inactive).
        values: (T, B, N) V(s_t) computed when the step was taken.
        ended: (T, B) bool, world b's episode ended (terminated or truncated) at step t, or was cut there
            by the rollout's end; the last step must be marked (nothing follows it).
        bootstrap: (T, B, N) the next value at the steps marked in ``ended``: 0 where the episode
            terminated, else V of the observation that followed (read only where ``ended``).
        gamma: discount factor.
        lambda_: GAE lambda.

    Returns:
        (T, B, N) float32 value targets; advantages are ``targets - values``.

    Example:
        >>> r = np.array([[[1.0]], [[1.0]]])  # T = 2, B = 1, N = 1
        >>> v = np.zeros((2, 1, 1))
        >>> value_targets(r, v, np.array([[False], [True]]), np.zeros((2, 1, 1)), 0.5, 1.0)[:, 0, 0]
        array([1.5, 1. ], dtype=float32)
    """
    steps = rewards.shape[0]
    rewards, values = np.asarray(rewards, np.float64), np.asarray(values, np.float64)
    advantages = np.zeros(rewards.shape, np.float64)
    running = np.zeros(rewards.shape[1:], np.float64)  # (B, N)
    if steps and not np.all(ended[-1]):
        raise ValueError("value_targets: the last step of every world must be marked ended (cut)")
    for t in reversed(range(steps)):
        cut = ended[t][:, None]  # (B, 1)
        following = bootstrap[t] if t == steps - 1 else values[t + 1]
        next_value = np.where(cut, bootstrap[t], following)
        delta = rewards[t] + gamma * next_value - values[t]
        running = delta + gamma * lambda_ * np.where(cut, 0.0, running)
        advantages[t] = running
    return (advantages + values).astype(np.float32)


def standardize(advantages: np.ndarray) -> np.ndarray:
    """(x - mean) / max(std, 1e-4), as RLlib's GAE connector standardizes a module's advantages.

    RLlib's connector takes the mean and deviation over the rows it appended for bootstrapping too (loss
    masked, with meaningless advantages); these are taken over the real steps only.

    Example:
        >>> standardize(np.array([1.0, 3.0])).tolist()
        [-1.0, 1.0]
    """
    advantages = np.asarray(advantages, np.float32)
    return ((advantages - advantages.mean()) / max(1e-4, float(advantages.std()))).astype(np.float32)
