"""The PPO learner, with minibatches that keep the robots of one world step together.

Robot i's observation carries its whole team view, and the n robots of one world step usually hear the
whole team, so their observations are identical up to ``self_index``. ``EncircleRLModule`` encodes each
distinct view once (``model.fast_forward``), which only pays if a minibatch holds whole steps. RLlib's
minibatches are contiguous slices of a batch it shuffles row by row, which scatters a step's robots
over every minibatch. This learner shuffles whole team views instead: rows with the same view stay
adjacent, the views come in random order, and the order is drawn again every epoch, as RLlib does.

Only the order of the samples changes, and PPO's loss is a mean over each minibatch, so every minibatch
is still a uniform sample of the batch: a view's robots land in one minibatch instead of several.

With ``ppo.teacher_coeff > 0`` the learner also labels every robot observation of the train batch with
the scripted controller's action (the controller reads only that observation) and adds
``teacher_coeff`` times the cross-entropy toward it to PPO's loss: DAgger inside PPO, on the states the
policy itself visits. It keeps a module cloned from the controller near its teacher while PPO improves
it (``docs/results.md``: PPO alone lowered such clones when the target moves).

The rows where the obstacles change the controller's action (hide them and it would act otherwise) are
5-7 % of a batch, and a module trained with uniform weights agreed with the controller on them no more
than chance. ``ppo.teacher_obstacle_weight`` weighs those rows that much more in the term.

With ``ppo.teacher_temperature > 0`` the term's target is soft: ``softmax(-(c - min c) / T)`` over the
controller's best plan cost ``c`` for each first action. About half of a clone's disagreements with the
controller are near-ties, where either action costs the plan about the same; a soft target does not pull
those toward one action.

With ``ppo.teacher_rows > 0`` the controller labels at most that many rows of each train batch, drawn at
random without replacement (``TEACHER_LABELLED`` marks them), and the term is the mean over the labelled
rows of each minibatch. Its labelling cost grows with the action set (it plans over every sequence of
A actions, A^3: 64 sequences with four actions, 729 with nine), and this keeps it bounded at any team size.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
import torch
import tree
from ray.rllib.algorithms.ppo.torch.ppo_torch_learner import PPOTorchLearner
from ray.rllib.core.columns import Columns
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch
from ray.rllib.utils.schedules.scheduler import Scheduler

from rllib_encircle.models.fast_forward import team_view_groups
from rllib_encircle.policies.base import hide_obstacles
from rllib_encircle.policies.scripted import ScriptedParams, ScriptedPolicy, soft_targets
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.observe import OBS_KEYS

TEACHER_ACTIONS = "teacher_actions"
"""Train-batch column: the scripted controller's action for each robot observation (int64)."""
TEACHER_WEIGHTS = "teacher_weights"
"""Train-batch column: each row's weight in the teacher term (float32; present when the obstacle weight
is not 1)."""
TEACHER_TARGETS = "teacher_targets"
"""Train-batch column: each row's soft target over the actions, (B, A) float32 (present when the
temperature is above 0)."""
TEACHER_LABELLED = "teacher_labelled"
"""Train-batch column: True on the rows the controller labelled (bool; present when ``teacher_rows``
leaves some out)."""
TEACHER_SETTINGS = (
    "teacher_coeff",
    "teacher_env",
    "teacher_obstacle_weight",
    "teacher_params",
    "teacher_rows",
    "teacher_seed",
    "teacher_temperature",
)
"""Keys of ``learner_config_dict``: the term's weight, the env config dict the controller reads
observations for (padding sizes, frame, radii; the stage's team size and speed do not matter to it), the
weight of the rows where the obstacles change the controller's action, the controller's settings
(``ScriptedParams`` overrides), and the soft target's temperature (0: the action)."""
TEACHER_CHUNK = 4096
"""Robot observations labelled per call of the controller (bounds its (R, S, H) planning arrays)."""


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
        obs = batch[Columns.OBS]
        if not isinstance(obs, dict):
            raise TypeError(f"the batch's {Columns.OBS!r} column must be the robots' observation dict, got {type(obs)}")
        grouped.team_view_ids = team_view_ids(obs)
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


def teacher_costs(teacher: ScriptedPolicy, obs: dict[str, Any], chunk: int = TEACHER_CHUNK) -> np.ndarray:
    """The scripted controller's best plan cost for each first action, for every robot observation.

    Args:
        teacher: the controller.
        obs: observation dict with a leading batch axis B (torch tensors or numpy arrays).
        chunk: rows per call of the controller.

    Returns:
        (B, A) float64; each row's argmin is the controller's action (:func:`teacher_actions`).
    """
    arrays = _numpy_obs(obs)
    b = arrays["robots"].shape[0]
    parts = [teacher.first_action_costs({k: v[i : i + chunk] for k, v in arrays.items()}) for i in range(0, b, chunk)]
    return np.concatenate(parts) if parts else np.zeros((0, teacher.config.n_actions))


def teacher_actions(teacher: ScriptedPolicy, obs: dict[str, Any], chunk: int = TEACHER_CHUNK) -> np.ndarray:
    """The scripted controller's action for every robot observation of a batch: each row's argmin of
    :func:`teacher_costs` (its ``compute_actions``).

    Returns:
        (B,) int64 actions.
    """
    return np.argmin(teacher_costs(teacher, obs, chunk), axis=1).astype(np.int64)


def obstacle_rows(teacher: ScriptedPolicy, obs: dict[str, Any], actions: np.ndarray) -> np.ndarray:
    """Rows whose controller action ``actions`` would change if no robot saw any obstacle.

    Args:
        teacher: the controller.
        obs: observation dict with a leading batch axis B (torch tensors or numpy arrays).
        actions: (B,) the controller's actions on ``obs`` (:func:`teacher_actions`).

    Returns:
        (B,) bool.
    """
    return teacher_actions(teacher, hide_obstacles(_numpy_obs(obs))) != actions


def _numpy_obs(obs: dict[str, Any]) -> dict[str, np.ndarray]:
    """The observation keys of a batch as numpy arrays (torch tensors are moved to the CPU)."""
    return {k: np.asarray(obs[k].cpu() if isinstance(obs[k], torch.Tensor) else obs[k]) for k in OBS_KEYS}


def masked_mean(values: torch.Tensor, mask: torch.Tensor | None, weights: torch.Tensor | None = None) -> torch.Tensor:
    """Mean of (B,) ``values`` over the rows where the (B,) bool ``mask`` is set (all rows when None),
    each row weighted by (B,) ``weights`` (equal weights when None)."""
    w = torch.ones_like(values) if weights is None else weights.to(values.dtype)
    if mask is not None:
        w = w * mask.to(values.dtype)
    return (values * w).sum() / w.sum().clamp(min=1e-12)


def _spread(values: np.ndarray, rows: np.ndarray, b: int, fill: float) -> np.ndarray:
    """(K, ...) ``values`` of the (K,) ``rows`` placed in a (B, ...) array filled with ``fill``."""
    out = np.full((b, *values.shape[1:]), fill, dtype=values.dtype)
    out[rows] = values
    return out


class EncirclePPOLearner(PPOTorchLearner):
    """RLlib's torch PPO learner whose train batches shuffle by team view (``TeamStepBatch``), with an
    optional cross-entropy term toward the scripted controller (see the module docstring).

    Used with ``shuffle_batch_per_epoch=True`` (PPO's default): the minibatch iterator then calls
    :meth:`TeamStepBatch.shuffle` at every epoch. The teacher term is read from the algorithm config's
    ``learner_config_dict`` (:data:`TEACHER_SETTINGS`); without them it is off.
    """

    teacher_coeff: float = 0.0
    """Weight of the cross-entropy toward the scripted controller's action; 0: plain PPO."""
    teacher: ScriptedPolicy | None = None
    """The controller that labels the batches, when ``teacher_coeff > 0``."""
    teacher_obstacle_weight: float = 1.0
    """Weight of the rows where the obstacles change the controller's action (1: all rows alike)."""
    teacher_temperature: float = 0.0
    """Temperature of the soft target over the controller's plan costs; 0: its action."""
    teacher_rows: int = 0
    """At most this many rows of a train batch are labelled (drawn at random); 0: all."""

    def build(self) -> None:
        """RLlib's build, then the teacher from ``learner_config_dict``."""
        super().build()
        settings = self.config.learner_config_dict or {}
        self.teacher_coeff = float(settings.get("teacher_coeff", 0.0))
        self.teacher_obstacle_weight = float(settings.get("teacher_obstacle_weight", 1.0))
        self.teacher_temperature = float(settings.get("teacher_temperature", 0.0))
        self.teacher_rows = int(settings.get("teacher_rows", 0))
        self._teacher_rng = np.random.default_rng(int(settings.get("teacher_seed", 0)))
        if self.teacher_coeff > 0:
            params = ScriptedParams.from_dict(settings.get("teacher_params") or {}, "ppo.teacher_params")
            self.teacher = ScriptedPolicy(EnvConfig.from_kwargs(**settings["teacher_env"]), params)

    def set_learning_rate(self, lr: float) -> None:
        """Use ``lr`` in every optimizer from the next update on (``training/plateau.py``).

        RLlib sets each optimizer's rate from its scheduler after every update, so setting the optimizer
        alone would last one update: the scheduler is replaced by a fixed one at ``lr``.
        """
        for optimizer in self._named_optimizers.values():
            self._optimizer_lr_schedules[optimizer] = Scheduler(
                fixed_value_or_schedule=lr, framework=self.framework, device=self._device
            )
            self._set_optimizer_lr(optimizer, lr)

    def learning_rate(self) -> float:
        """The rate of the first optimizer (all share one: the config's ``lr``)."""
        return float(self._get_optimizer_lr(next(iter(self._named_optimizers.values()))))

    def _make_batch_if_necessary(self, training_data: Any) -> MultiAgentBatch:
        # The learner connector's value pass (GAE) over the whole batch needs no gradients, and RLlib runs
        # it with autograd on: a graph over every row, thrown away. Without it the values are the same.
        with torch.no_grad():
            batch = super()._make_batch_if_necessary(training_data)
        for module_id, module_batch in list(batch.policy_batches.items()):
            obs = module_batch.get(Columns.OBS)
            if isinstance(obs, dict) and set(OBS_KEYS) <= set(obs) and module_batch.get(SampleBatch.SEQ_LENS) is None:
                if self.teacher is not None:
                    self._label(module_batch, obs)
                batch.policy_batches[module_id] = TeamStepBatch.from_batch(module_batch)
        return batch

    def _label(self, module_batch: SampleBatch, obs: dict[str, Any]) -> None:
        """Add the teacher columns to a module's train batch of B rows (all of them, or ``teacher_rows``
        drawn at random: the others get ``TEACHER_LABELLED`` False and placeholder labels)."""
        assert self.teacher is not None
        b = len(obs[OBS_KEYS[0]])
        chosen = None
        if 0 < self.teacher_rows < b:
            chosen = np.sort(self._teacher_rng.choice(b, self.teacher_rows, replace=False))  # (K,)
            obs = {k: v[chosen] for k, v in _numpy_obs(obs).items()}
        costs = teacher_costs(self.teacher, obs)  # (K, A)
        labels = np.argmin(costs, axis=1).astype(np.int64)  # (K,) the controller's actions
        targets = soft_targets(costs, self.teacher_temperature) if self.teacher_temperature > 0 else None
        weights = None
        if self.teacher_obstacle_weight != 1.0:
            rows = obstacle_rows(self.teacher, obs, labels)
            weights = np.where(rows, self.teacher_obstacle_weight, 1.0).astype(np.float32)  # (K,)
        if chosen is not None:  # back to B rows
            labelled = np.zeros(b, bool)
            labelled[chosen] = True
            module_batch[TEACHER_LABELLED] = torch.as_tensor(labelled)
            labels = _spread(labels, chosen, b, 0)
            targets = None if targets is None else _spread(targets, chosen, b, 1.0 / targets.shape[1])
            weights = None if weights is None else _spread(weights, chosen, b, 1.0)
        module_batch[TEACHER_ACTIONS] = torch.as_tensor(labels)
        if targets is not None:
            module_batch[TEACHER_TARGETS] = torch.as_tensor(targets)
        if weights is not None:
            module_batch[TEACHER_WEIGHTS] = torch.as_tensor(weights)

    def compute_loss_for_module(
        self, *, module_id: str, config: Any, batch: dict[str, Any], fwd_out: dict[str, Any]
    ) -> torch.Tensor:
        """PPO's loss, plus ``teacher_coeff`` x the mean cross-entropy toward the controller's actions, or
        toward the ``teacher_targets`` column where there is one (weighted by the ``teacher_weights`` column
        where there is one).

        Logs ``teacher_loss`` (that cross-entropy, nats) and ``teacher_agreement`` (share of rows whose
        greedy action is the controller's) beside PPO's learner metrics; with obstacle weights also
        ``teacher_obstacle_agreement`` (the same on the rows where the obstacles change the controller's
        action) and ``teacher_obstacle_rows`` (their share).
        """
        total = cast(
            torch.Tensor,
            super().compute_loss_for_module(module_id=module_id, config=config, batch=batch, fwd_out=fwd_out),
        )
        if self.teacher is None or TEACHER_ACTIONS not in batch:
            return total
        logits = fwd_out[Columns.ACTION_DIST_INPUTS]  # (B, n_actions)
        labels = batch[TEACHER_ACTIONS].to(logits.device)  # (B,)
        mask = batch.get(Columns.LOSS_MASK)  # (B,) bool: False on RLlib's artificial bootstrap steps
        labelled = batch.get(TEACHER_LABELLED)  # (B,) bool, or None: every row
        if labelled is not None:
            labelled = labelled.to(logits.device)
            mask = labelled if mask is None else mask & labelled
        weights = batch.get(TEACHER_WEIGHTS)  # (B,) or None
        targets = batch.get(TEACHER_TARGETS)  # (B, A) soft targets, or None: the actions
        target = labels if targets is None else targets.to(logits.device)
        per_row = torch.nn.functional.cross_entropy(logits, target, reduction="none")  # (B,)
        cross_entropy = masked_mean(per_row, mask, weights)
        agree = (logits.argmax(-1) == labels).float()  # (B,)
        logged = {"teacher_loss": cross_entropy, "teacher_agreement": masked_mean(agree, mask)}
        if weights is not None:
            rows = (weights.to(logits.device) != 1.0).float()  # (B,) the obstacle rows
            logged["teacher_obstacle_rows"] = masked_mean(rows, mask)
            logged["teacher_obstacle_agreement"] = masked_mean(agree, mask, rows)
        self.metrics.log_dict(logged, key=module_id, window=1)
        return total + self.teacher_coeff * cross_entropy
