"""The one ``PPOConfig`` of a training run, built from a validated :class:`TrainConfig`."""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Any

from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec

from rllib_encircle.models.encircle_module import module_spec
from rllib_encircle.training import rehearsal, scaled_env
from rllib_encircle.training.algorithm import EncirclePPO
from rllib_encircle.training.callbacks import EncircleMetricsCallback, TorchThreadsCallback
from rllib_encircle.training.config import MODULE_ID, TrainConfig
from rllib_encircle.training.curriculum import CurriculumCallback
from rllib_encircle.training.learner import EncirclePPOLearner
from rllib_encircle.training.plateau import PlateauRule
from rllib_encircle.training.recording import EpisodeRecordingCallback
from rllib_encircle.training.team_runner import TeamEnvRunner


def build_ppo_config(cfg: TrainConfig, trial_dir: str | os.PathLike[str] | None = None) -> PPOConfig:
    """The ``PPOConfig`` of a training run: the one place it is built.

    Multi-agent with one module id (:data:`MODULE_ID`) for every robot, ``EncircleRLModule`` from
    ``module_spec(cfg.model)``, the metrics callback, the env runner of ``env_runners.runner`` (the team
    runner by default), and resources that fit 2 CPUs: the driver (which also hosts the learner,
    ``learners.num_learners: 0``) takes 1 CPU, each env runner ``num_cpus_per_env_runner``,
    and evaluation runs on the driver (``evaluation.num_env_runners=0``), so a Tune trial asks for
    1 + 2 x 0.5 = 2 CPUs. With ``cfg.record.enabled`` (and evaluation on) the episode-recording
    callback is added; otherwise it is not registered at all.

    Args:
        cfg: the validated training configuration.
        trial_dir: where the recording callback writes ``episodes/``; None: ``algorithm.logdir`` (Tune's
            trial working dir; see :mod:`rllib_encircle.training.recording`).

    Returns:
        A PPOConfig on the new API stack; ``.build_algo()`` builds the algorithm.
    """
    # Again on every build: Tune's registry lives in the Ray session, so a registration made at import is
    # gone after ray.shutdown() + ray.init() in the same process (e.g. two test modules).
    rehearsal.register()
    ppo, runners, ev = cfg.ppo, cfg.env_runners, cfg.evaluation
    callbacks: list[Any] = [
        EncircleMetricsCallback,
        functools.partial(TorchThreadsCallback, cfg.torch_threads, cfg.learner_threads),
        functools.partial(
            CurriculumCallback,
            stages=cfg.stage_envs(),
            start_stage=cfg.curriculum.start_stage,
            rehearsal=cfg.curriculum.rehearsal,
            threshold=cfg.curriculum.threshold,
            min_updates=cfg.curriculum.min_updates,
            max_updates=cfg.curriculum.max_updates,
            keep_best=cfg.curriculum.keep_best,
            plateau=PlateauRule(
                patience=cfg.curriculum.plateau_patience,
                factor=cfg.curriculum.plateau_lr_factor,
                min_lr=cfg.curriculum.plateau_min_lr,
                base_lr=ppo.lr,
                floor=cfg.curriculum.plateau_floor,
            ),
            metric=cfg.curriculum.metric,
            consecutive=cfg.curriculum.consecutive,
            eval_interval=ev.interval,
            eval_episodes=ev.episodes,
            seed=cfg.seed,
            module_id=MODULE_ID,
            explore=ev.explore,
        ),
    ]
    if cfg.record.enabled and ev.interval > 0:
        callbacks.append(
            functools.partial(
                EpisodeRecordingCallback,
                env=cfg.stage_envs(),
                episodes=cfg.record.episodes,
                interval=cfg.record.interval,
                eval_interval=ev.interval,
                seed=cfg.seed,
                module_id=MODULE_ID,
                trial_dir=None if trial_dir is None else str(Path(trial_dir).resolve()),
                live_port=cfg.record.live_port,
            )
        )
    # The runners' envs start at the first stage's task, not at the env section's: a curriculum whose
    # first stage differs from it (moving.yaml starts at v_T = 0.2) must train that stage from update 1.
    stages, start = cfg.stage_envs(), cfg.curriculum.start_stage
    first_task = stages[start]
    rehearse = {"tasks": [rehearsal.task_dict(env) for env in stages[:start]], "probability": cfg.curriculum.rehearsal}
    env_config = {
        **first_task.to_dict(),
        scaled_env.REWARD_SCALE_KEY: ppo.reward_scale,
        rehearsal.REHEARSAL_KEY: rehearse,
    }
    config = (
        PPOConfig(algo_class=EncirclePPO)
        .environment(rehearsal.TRAIN_ENV_ID, env_config=env_config)
        .framework("torch")
        .multi_agent(policies={MODULE_ID}, policy_mapping_fn=_map_to_shared, policies_to_train=[MODULE_ID])
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={MODULE_ID: module_spec(cfg.model)}))
        .env_runners(
            num_env_runners=runners.num_env_runners,
            num_envs_per_env_runner=runners.num_envs_per_env_runner,
            num_cpus_per_env_runner=runners.num_cpus_per_env_runner,  # type: ignore[arg-type]  # hinted int, takes fractions
            rollout_fragment_length=runners.rollout_fragment_length,
            episodes_to_numpy=runners.episodes_to_numpy,
            env_runner_cls=TeamEnvRunner if runners.runner == "team" else None,  # None: RLlib's own
        )
        .fault_tolerance(
            restart_failed_env_runners=runners.restart_failed,
            delay_between_env_runner_restarts_s=runners.restart_delay_s,
        )
        .learners(
            num_learners=cfg.learners.num_learners,
            num_gpus_per_learner=cfg.learners.num_gpus_per_learner,
            num_cpus_per_learner=cfg.learners.num_cpus_per_learner,
            learner_class=EncirclePPOLearner,
            learner_config_dict={
                "teacher_coeff": ppo.teacher_coeff,
                "teacher_env": first_task.to_dict(),
                "teacher_obstacle_weight": ppo.teacher_obstacle_weight,
                "teacher_params": dict(ppo.teacher_params),
                "teacher_rows": ppo.teacher_rows,
                "teacher_seed": cfg.seed,
                "teacher_temperature": ppo.teacher_temperature,
            },
        )
        .resources(num_cpus_for_main_process=1)
        .training(
            lr=ppo.lr,
            gamma=ppo.gamma,
            lambda_=ppo.lambda_,
            clip_param=ppo.clip_param,
            entropy_coeff=ppo.entropy_coeff,
            vf_loss_coeff=ppo.vf_loss_coeff,
            vf_clip_param=ppo.vf_clip_param,
            use_kl_loss=False,  # the paper's objective: the clip alone
            grad_clip=ppo.grad_clip,
            grad_clip_by="global_norm",
            train_batch_size_per_learner=ppo.train_batch_size_per_learner,
            minibatch_size=ppo.minibatch_size,
            num_epochs=ppo.num_epochs,
        )
        .callbacks(callbacks)
        .reporting(metrics_num_episodes_for_smoothing=cfg.metrics_window)
        .debugging(seed=cfg.seed)
    )
    return config


def _map_to_shared(agent_id: Any, episode: Any = None, **kwargs: Any) -> str:
    """Every robot acts with the shared module (a named function, so configs pickle cleanly)."""
    return MODULE_ID
