"""The PPO learner, with minibatches that keep the robots of one world step together.

Robot i's observation carries its whole team view, and the n robots of one world step usually hear the
whole team, so their observations are identical up to ``self_index``. ``EncircleRLModule`` encodes each
distinct view once (``share_team_views``), which only pays if a minibatch holds whole steps. RLlib's
minibatches are contiguous slices of a batch it shuffles row by row, which scatters a step's robots
over every minibatch. This learner shuffles whole team views instead: rows with the same view stay
adjacent, the views come in random order, and the order is drawn again every epoch, as RLlib does.

Only the order of the samples changes, and PPO's loss is a mean over each minibatch, so every minibatch
is still a uniform sample of the batch: a view's robots land in one minibatch instead of several.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import tree
from ray.rllib.algorithms.ppo.torch.ppo_torch_learner import PPOTorchLearner
from ray.rllib.core.columns import Columns
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch

from rllib_encircle.models.encircle_module import team_view_groups
from rllib_encircle.sim.observe import OBS_KEYS


def team_view_ids(obs: dict[str, Any]) -> np.ndarray:
    """Group id of each sample's team view (``self_index`` left out): equal ids, identical views.

    Args:
        obs: observation dict with a leading batch axis B (torch tensors or numpy arrays).

    Returns:
        (B,) int64 ids in 0..G-1.
    """
    parts = [torch.as_tensor(obs[k]) for k in OBS_KEYS if k != "self_index"]
    b = parts[0].shape[0]
    view = torch.cat([p.reshape(b, -1).float() for p in parts], dim=1)  # (B, D)
    _, inverse = team_view_groups(view)
    return inverse.cpu().numpy()


def grouped_permutation(groups: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
    """A permutation of the rows that keeps each group's rows adjacent and puts the groups in random order.

    Args:
        groups: (B,) group id per row, 0..G-1.
        rng: random generator; None: numpy's global one (as ``SampleBatch.shuffle`` uses, so RLlib's
            seeding covers it).

    Returns:
        (B,) row indices.

    Example:
        >>> groups = np.array([0, 1, 0, 2, 1])
        >>> perm = grouped_permutation(groups, np.random.default_rng(0))
        >>> perm.tolist(), groups[perm].tolist()
        ([1, 4, 3, 0, 2], [1, 1, 2, 0, 0])
    """
    n_groups = int(groups.max()) + 1 if groups.size else 0
    # Numpy's global RNG by default, as SampleBatch.shuffle uses it (RLlib's seeding covers it).
    shuffled = rng.permutation(n_groups) if rng is not None else np.random.permutation(n_groups)  # noqa: NPY002
    return np.argsort(shuffled[groups], kind="stable")


class TeamStepBatch(SampleBatch):
    """A ``SampleBatch`` whose :meth:`shuffle` moves whole team views (see the module docstring)."""

    team_view_ids: np.ndarray
    """(B,) group id of each row, kept in step with the rows."""

    @classmethod
    def from_batch(cls, batch: SampleBatch) -> TeamStepBatch:
        """Wrap ``batch`` (same columns, same flags), group its rows and shuffle them once."""
        grouped = cls(dict(batch), _zero_padded=batch.zero_padded)
        grouped.team_view_ids = team_view_ids(batch[Columns.OBS])
        return grouped.shuffle()

    def shuffle(self) -> TeamStepBatch:
        """Shuffle the rows in place, keeping rows of the same team view together."""
        perm = grouped_permutation(self.team_view_ids)
        index = torch.as_tensor(perm)
        data = dict(self)
        infos = data.pop(Columns.INFOS, None)
        self.update(tree.map_structure(lambda v: v[index if isinstance(v, torch.Tensor) else perm], data))
        if infos is not None:
            self[Columns.INFOS] = [infos[i] for i in perm]
        self.team_view_ids = self.team_view_ids[perm]
        self.intercepted_values = {}
        return self


class EncirclePPOLearner(PPOTorchLearner):
    """RLlib's torch PPO learner whose train batches shuffle by team view (``TeamStepBatch``).

    Used with ``shuffle_batch_per_epoch=True`` (PPO's default): the minibatch iterator then calls
    :meth:`TeamStepBatch.shuffle` at every epoch.
    """

    def _make_batch_if_necessary(self, training_data: Any) -> MultiAgentBatch:
        batch = super()._make_batch_if_necessary(training_data)
        for module_id, module_batch in list(batch.policy_batches.items()):
            obs = module_batch.get(Columns.OBS)
            if isinstance(obs, dict) and set(OBS_KEYS) <= set(obs) and module_batch.get(SampleBatch.SEQ_LENS) is None:
                batch.policy_batches[module_id] = TeamStepBatch.from_batch(module_batch)
        return batch
