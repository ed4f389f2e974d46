"""RLlib's PPO with the curriculum's state in its checkpoints.

RLlib checkpoints hold the module, optimizer, connectors and metrics, but not a curriculum: after a
restore the env runners are back at their ``env_config``. :class:`EncirclePPO` adds the
:class:`~rllib_encircle.training.curriculum.CurriculumState` to ``get_state`` / ``set_state`` (so it
lands in the checkpoint's ``state.pkl``), and on restore gives every env runner the restored stage's task
(and its rehearsal).
Tune and ``Algorithm.from_checkpoint`` restore through ``set_state``, so both continue at the stage
the run had reached.
"""

from __future__ import annotations

from typing import Any

from ray.rllib.algorithms.ppo import PPO

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.training.config import MODULE_ID
from rllib_encircle.training.curriculum import CurriculumState, push_stage
from rllib_encircle.training.plateau import set_learning_rate

STATE_KEY = "encircle_curriculum"
"""Key of the curriculum state in the algorithm's state dict."""


class EncirclePPO(PPO):
    """PPO whose state includes the curriculum (see the module docstring).

    Attributes:
        curriculum_state: set by ``CurriculumCallback.on_algorithm_init``; None without a curriculum.
        curriculum_stages: env config of each stage, set by the same callback.
        curriculum_rehearsal: probability that a training episode replays an earlier stage (same callback).
    """

    curriculum_state: CurriculumState | None = None
    curriculum_stages: list[EnvConfig] | None = None
    curriculum_rehearsal: float = 0.0

    def get_state(self, components: Any = None, *, not_components: Any = None, **kwargs: Any) -> dict[str, Any]:
        """RLlib's state plus the curriculum's."""
        state = super().get_state(components, not_components=not_components, **kwargs)
        if self.curriculum_state is not None:
            state[STATE_KEY] = self.curriculum_state.to_dict()
        return state

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore RLlib's state, then the curriculum's: push the restored stage's task to all runners, and
        give the learners the stage's lowered learning rate if it had one (RLlib would reset it to
        ``ppo.lr`` at the next update)."""
        super().set_state(state)
        if STATE_KEY in state:
            self.curriculum_state = CurriculumState.from_dict(state[STATE_KEY])
            push_stage(self)
            if self.curriculum_state.lr is not None:
                set_learning_rate(self, self.curriculum_state.lr)


class WarmStartPPO(EncirclePPO):
    """EncirclePPO that starts from another run's module weights; the task and all else are its own.

    Tune passes ``warm_start`` (a module dir) through ``tune.with_parameters``. The weights are loaded
    only on a fresh start: a restored trial keeps the weights of its own checkpoint.
    """

    def setup(self, config: Any, warm_start: str | None = None) -> None:
        """Build the algorithm, then load the module weights of ``warm_start``."""
        super().setup(config)
        if warm_start is not None:
            load_module_weights(self, warm_start)


def load_module_weights(algorithm: Any, module_dir: str) -> None:
    """Load the shared module's weights from ``module_dir`` into the learner and every env runner.

    ``Algorithm.restore_from_path`` loads the learner's copy and sends it to the env runners
    asynchronously, and RLlib drops that request for a runner whose weight sync from the algorithm's
    setup is still unanswered. Such a runner then sampled the first update with its initial random
    weights, and that update, fitted to a random policy's episodes, undid much of what was loaded:
    warm starts of an n = 5 policy at 69 % began at 0, 25 or 50 % training success by chance. So the
    weights are pushed again here, waiting for every runner.
    """

    component = f"rl_module/{MODULE_ID}"
    algorithm.restore_from_path(module_dir, component=f"learner_group/learner/{component}")
    state = algorithm.learner_group.get_state(components=[f"learner/{component}"], inference_only=True)["learner"]

    def put(env_runner: Any) -> bool:
        env_runner.set_state(state)
        return True

    algorithm.env_runner_group.foreach_env_runner(put, local_env_runner=True)
