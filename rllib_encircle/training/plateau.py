"""A stage's learning rate, lowered when its evaluations stop improving (``curriculum.plateau_patience``).

PPO at the default learning rate can plateau inside a stage: in two of six runs of the quick start its
n = 3 stage sat near 60 % greedy success for 230-260 updates, while the same policies' sampled actions
succeeded about 92 %. Restarted there with a fifth of the learning rate, one such policy went from about
61 % to 76-89 % from its 35th update on, and under this rule a restart passed at update 80, 25 updates
after the rate fell (``docs/results.md``). This is PyTorch's ``ReduceLROnPlateau`` rule, counted in
evaluations of the curriculum's own figure and kept per stage:

- evaluations count once the stage's best has reached ``floor``: a stage starts near 0 % for tens of
  updates (n = 3 of the quick start: 0-4 % for its first 20-80), which is learning, not a plateau; a
  patience of 4 with no floor lowered the rate there at update 25 in the first run that had this rule.
  From then on every evaluation counts, also one below the floor: a clean clone's quick start rose to
  66 % and fell back to 28-54 %, which a floor on each evaluation would never have counted;
- an evaluation that does not beat the stage's best so far counts one; a new best resets the count, and
  so does a perfect evaluation (100 %): a stage whose evaluations are all perfect never has a new best,
  and without this the rate fell there after ``patience`` of them (Table III's 40 more updates at n = 5);
- after ``patience`` such evaluations the learning rate is multiplied by ``factor`` (never below
  ``min_lr``) and the count starts again;
- each new stage starts again at ``ppo.lr`` with no best: a new team size is a new task.

The rate and the count live in :class:`~rllib_encircle.training.curriculum.CurriculumState`, so they are
part of the checkpoints, and a resumed run sets its learners to the rate it had reached.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class PlateauRule:
    """When and how far a stage's learning rate falls.

    Attributes:
        patience: evaluations without a new best that lower the rate (0: never, the rate stays ``base_lr``).
        floor: evaluations count once the stage's best reaches this figure (0: all do).
        factor: the rate is multiplied by this, in (0, 1).
        min_lr: the rate never falls below this.
        base_lr: the rate each stage starts at (``ppo.lr``).
    """

    patience: int = 0
    factor: float = 0.2
    min_lr: float = 1e-5
    base_lr: float = 5e-4
    floor: float = 0.0

    def next_lr(self, lr: float, evals_since_best: int) -> float | None:
        """The lowered rate once ``evals_since_best`` reaches the patience; None while it keeps ``lr``.

        >>> rule = PlateauRule(patience=3, factor=0.2, min_lr=1e-5, base_lr=5e-4)
        >>> rule.next_lr(5e-4, 2) is None, round(rule.next_lr(5e-4, 3), 12), rule.next_lr(2e-5, 3)
        (True, 0.0001, 1e-05)
        >>> rule.next_lr(1e-5, 3) is None  # at the floor already
        True
        """
        if self.patience <= 0 or evals_since_best < self.patience or lr <= self.min_lr:
            return None
        return max(lr * self.factor, self.min_lr)


def set_learning_rate(algorithm: Any, lr: float) -> None:
    """Give every learner of ``algorithm`` (local or remote) the learning rate ``lr`` from its next update."""

    _each_learner(algorithm, lambda learner: learner.set_learning_rate(lr))


def learning_rates(algorithm: Any) -> list[float]:
    """The learning rate each learner of ``algorithm`` uses in its next update."""
    return _each_learner(algorithm, lambda learner: float(learner.learning_rate()))


def _each_learner(algorithm: Any, func: Any) -> list[Any]:
    """``func(learner)`` on every learner of ``algorithm``; a learner's error is raised here."""
    values = []
    for call in algorithm.learner_group.foreach_learner(func):
        if not call.ok:
            raise call.get()
        values.append(call.get())
    return values
