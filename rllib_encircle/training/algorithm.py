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
from ray.rllib.core import ALL_MODULES
from ray.rllib.utils.metrics import (
    ENV_RUNNER_RESULTS,
    ENV_RUNNER_SAMPLING_TIMER,
    LEARNER_RESULTS,
    LEARNER_UPDATE_TIMER,
    NUM_ENV_STEPS_SAMPLED_LIFETIME,
    NUM_MODULE_STEPS_TRAINED_LIFETIME,
    SYNCH_WORKER_WEIGHTS_TIMER,
    TIMERS,
)

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.training.config import MODULE_ID
from rllib_encircle.training.curriculum import CurriculumState, push_stage
from rllib_encircle.training.plateau import set_learning_rate
from rllib_encircle.training.state_digest import state_digest
from rllib_encircle.training.team_runner import TeamEnvRunner, sample_rollouts, team_batch

STATE_KEY = "encircle_curriculum"
"""Key of the curriculum state in the algorithm's state dict."""
RESTORED_KEY = "restored"
"""Key of :func:`restored_digests` in the first result after a restore."""


def uses_team_runner(config: Any) -> bool:
    """Whether an algorithm config samples with :class:`TeamEnvRunner` (``env_runners.runner: team``)."""
    runner_cls = getattr(config, "env_runner_cls", None)
    return isinstance(runner_cls, type) and issubclass(runner_cls, TeamEnvRunner)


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
    _restored_digests: dict[str, str] | None = None

    def training_step(self) -> None:
        """RLlib's PPO step; with the team runner (``env_runners.runner: team``): sample one
        :class:`~rllib_encircle.training.team_runner.TeamRollout` per runner, update the learners from
        :func:`~rllib_encircle.training.team_runner.team_batch` (GAE already done, no learner connector),
        and send the new weights back, as PPO does."""
        if not uses_team_runner(self.config):
            return super().training_step()
        # Built by Algorithm.setup (hinted Optional until then).
        assert self.metrics is not None and self.config is not None
        assert self.learner_group is not None and self.env_runner_group is not None
        with self.metrics.log_time((TIMERS, ENV_RUNNER_SAMPLING_TIMER)):
            rollouts, runner_metrics = sample_rollouts(self.env_runner_group, self.config.total_train_batch_size)
            if not rollouts:  # every runner died: RLlib restores them before the next iteration
                return None
            self.metrics.aggregate(runner_metrics, key=ENV_RUNNER_RESULTS)
        with self.metrics.log_time((TIMERS, LEARNER_UPDATE_TIMER)):
            learner_results = self.learner_group.update(
                batch=team_batch(rollouts, MODULE_ID),
                timesteps={
                    NUM_ENV_STEPS_SAMPLED_LIFETIME: self.metrics.peek(
                        (ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME)
                    ),
                    NUM_MODULE_STEPS_TRAINED_LIFETIME: self.metrics.peek(
                        (LEARNER_RESULTS, ALL_MODULES, NUM_MODULE_STEPS_TRAINED_LIFETIME), default=0
                    ),
                },
                num_epochs=self.config.num_epochs,
                minibatch_size=self.config.minibatch_size,
                shuffle_batch_per_epoch=self.config.shuffle_batch_per_epoch,
            )
            self.metrics.aggregate(learner_results, key=LEARNER_RESULTS)
        with self.metrics.log_time((TIMERS, SYNCH_WORKER_WEIGHTS_TIMER)):
            self.env_runner_group.sync_weights(
                from_worker_or_learner_group=self.learner_group,
                policies=sorted(set(learner_results[0].keys()) - {ALL_MODULES}),
                inference_only=True,
            )
        return None

    def step(self) -> dict[str, Any]:
        """RLlib's step; the first result after a restore carries :data:`RESTORED_KEY` (see
        :func:`restored_digests`), so that a resumed run shows what it continued from."""
        result = super().step()
        if self._restored_digests is not None:
            result[RESTORED_KEY] = self._restored_digests
            self._restored_digests = None
        return result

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
        self._restored_digests = restored_digests(self)
        if STATE_KEY in state:
            self.curriculum_state = CurriculumState.from_dict(state[STATE_KEY])
            push_stage(self)
            if self.curriculum_state.lr is not None:
                set_learning_rate(self, self.curriculum_state.lr)


def restored_digests(algorithm: Any) -> dict[str, str]:
    """Digests of the learner's module weights and optimizer moments as they are now (after a restore).

    Returns:
        ``{"module_sha256": ..., "optimizer_sha256": ...}``: :func:`~.state_digest.state_digest` of
        ``learner/rl_module/<MODULE_ID>`` and of each optimizer's ``state`` (moments and step counts; not
        its ``param_groups``, whose learning rate a stage's plateau rule may lower after the restore).
        A checkpoint's ``learner_group/learner/rl_module/<MODULE_ID>/module_state.pkl`` and
        ``learner_group/learner/state.pkl`` give the same digests.
    """
    state = algorithm.learner_group.get_state(components=["learner/rl_module", "learner/optimizer"])["learner"]
    return {
        "module_sha256": state_digest(state["rl_module"][MODULE_ID]),
        "optimizer_sha256": state_digest(optimizer_moments(state["optimizer"])),
    }


def optimizer_moments(optimizers: dict[str, Any]) -> dict[str, Any]:
    """``{optimizer name: its torch state (per-parameter moments, steps)}`` of a learner's optimizer state."""
    return {name: entry["state"]["state"] for name, entry in optimizers.items()}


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
