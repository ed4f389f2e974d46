"""The training configuration: one typed, frozen, validated ``TrainConfig`` and the one ``PPOConfig`` built from it.

``TrainConfig`` nests the task (:class:`~rllib_encircle.sim.config.EnvConfig`), the network sizes
(``model_config`` of :class:`~rllib_encircle.models.encircle_module.EncircleModelConfig`), the PPO
hyperparameters, the env runners, the evaluation, the episode recording and the stop criteria. Every
value is checked once, in ``__post_init__``; a bad value raises ``ValueError`` naming the field, the
value and the allowed range. :meth:`TrainConfig.from_dict` fills it from a plain (YAML) dict and rejects unknown keys.

Plain Python: validating a config imports neither torch nor Ray. The one ``PPOConfig`` built from it is
:func:`rllib_encircle.training.ppo_config.build_ppo_config`'s.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from rllib_encircle.models.config import EncircleModelConfig
from rllib_encircle.policies.scripted import ScriptedParams
from rllib_encircle.sim.config import EnvConfig, from_mapping
from rllib_encircle.sim.config import check_range as _check

MODULE_ID = "shared"
"""The single RLModule id every robot maps to (all parameters shared, paper Sec. III-D)."""
MAX_RECORD_EPISODES = 100
"""Most episodes recorded per round (``recording.EPISODE_SLOTS``: episode numbers per iteration)."""


@dataclass(frozen=True)
class PPOParams:
    """PPO hyperparameters (paper Sec. III-E: clip 0.2, 4096 env steps per update)."""

    lr: float = 5e-4
    """Adam learning rate."""
    reward_scale: float = 0.1
    """Rewards are multiplied by this for learning only (metrics stay unscaled); see ``scaled_env``."""
    gamma: float = 0.99
    """Discount factor."""
    lambda_: float = 0.95
    """GAE lambda."""
    clip_param: float = 0.2
    """PPO ratio clip epsilon (the paper's 0.2)."""
    entropy_coeff: float = 0.01
    """Weight of the entropy bonus."""
    vf_loss_coeff: float = 0.5
    """Weight of the value loss."""
    vf_clip_param: float = 1e6
    """RLlib clips the *squared* value error at this; RLlib's default 10 zeroes the value gradient of every
    sample whose return error exceeds sqrt(10) ~ 3.2, which our 50-step returns (-10 .. -60) always do at
    first, so it is effectively off by default."""
    grad_clip: float = 0.5
    """Global gradient-norm clip."""
    train_batch_size_per_learner: int = 4096
    """Env steps per update (the paper's 128 x 32); the learner trains on n times as many agent steps."""
    minibatch_size: int = 1024
    """SGD minibatch, in agent steps."""
    num_epochs: int = 6
    """Passes over each train batch."""
    teacher_coeff: float = 0.0
    """Weight of a cross-entropy term toward the scripted controller's action on every sampled robot
    observation (DAgger inside PPO; ``training/learner.py``); 0: plain PPO. The controller labels each batch."""
    teacher_obstacle_weight: float = 1.0
    """With the teacher term: weight of the robot observations where the obstacles change the controller's
    action, against 1 for the rest; 1: all alike. Not 1: labelling costs twice as much."""
    teacher_params: dict[str, Any] = field(default_factory=dict)
    """With the teacher term: overrides of the controller's settings
    (:class:`~rllib_encircle.policies.scripted.ScriptedParams`), e.g. ``{approach_rate: 8.0}``; empty: its
    defaults, the baseline's."""
    teacher_temperature: float = 0.0
    """With the teacher term: 0, its target is the controller's action; above 0, the soft target
    ``softmax(-(c - min c) / T)`` over the controller's plan cost ``c`` of each first action, so near-ties
    are not pulled toward one action (as ``encircle imitate --label-temperature``)."""
    teacher_rows: int = 0
    """With the teacher term: the controller labels at most this many robot observations of each train batch,
    drawn at random, and the term averages over those; 0: all of them. The controller plans over every
    three-step sequence of actions, so with nine actions (``env.fine_actions``) labelling is far slower than
    with four: a bound keeps an update's cost fixed at any team size."""

    def __post_init__(self) -> None:
        _check("ppo.lr", self.lr, 0.0, 1.0, low_open=True)
        _check("ppo.reward_scale", self.reward_scale, 0.0, 100.0, low_open=True)
        _check("ppo.gamma", self.gamma, 0.0, 1.0)
        _check("ppo.lambda_", self.lambda_, 0.0, 1.0)
        _check("ppo.clip_param", self.clip_param, 0.0, 10.0, low_open=True)
        _check("ppo.entropy_coeff", self.entropy_coeff, 0.0, 10.0)
        _check("ppo.vf_loss_coeff", self.vf_loss_coeff, 0.0, 100.0)
        _check("ppo.vf_clip_param", self.vf_clip_param, 0.0, low_open=True)
        _check("ppo.grad_clip", self.grad_clip, 0.0, low_open=True)
        _check("ppo.train_batch_size_per_learner", self.train_batch_size_per_learner, 1, 10**8, integer=True)
        _check("ppo.minibatch_size", self.minibatch_size, 1, 10**8, integer=True)
        _check("ppo.num_epochs", self.num_epochs, 1, 1000, integer=True)
        if self.minibatch_size > self.train_batch_size_per_learner:
            raise ValueError(
                f"ppo.minibatch_size={self.minibatch_size} must be at most "
                f"ppo.train_batch_size_per_learner={self.train_batch_size_per_learner} (RLlib's rule)"
            )
        _check("ppo.teacher_coeff", self.teacher_coeff, 0.0, 100.0)
        _check("ppo.teacher_obstacle_weight", self.teacher_obstacle_weight, 0.0, 1000.0, low_open=True)
        ScriptedParams.from_dict(self.teacher_params, "ppo.teacher_params")
        _check("ppo.teacher_temperature", self.teacher_temperature, 0.0, 100.0)
        _check("ppo.teacher_rows", self.teacher_rows, 0, 10**8, integer=True)


@dataclass(frozen=True)
class RunnerParams:
    """Env runners: the defaults fit 2 CPUs (1 for the driver + learner, 2 x 0.5 for runners)."""

    runner: str = "team"
    """``team``: :class:`~rllib_encircle.training.team_runner.TeamEnvRunner`, the batched simulator stepped as
    one with one module pass per step; ``rllib``: RLlib's ``MultiAgentEnvRunner`` on the ``MultiAgentEnv``
    (the reference path)."""
    num_env_runners: int = 2
    """Remote env-runner actors (0: sample on the driver)."""
    num_envs_per_env_runner: int = 64
    """Worlds (sub-envs) each runner steps together, one batched forward pass per step. The team runner's
    throughput grows with it (one pass over 64 x n robots costs little more than over 16 x n); RLlib's
    runner pays per sub-env, so the reference path is better at 8-16."""
    num_cpus_per_env_runner: float = 0.5
    """CPUs Ray reserves per runner; 0.5 keeps 2 runners + the driver within 2 CPUs, with or without Tune."""
    rollout_fragment_length: int | str = "auto"
    """Env steps per runner per sample call ("auto": the train batch split evenly)."""
    episodes_to_numpy: bool = True
    """RLlib's numpy conversion of finished episodes inside the sampling loop: it costs some sampling time,
    but the runners then ship a few arrays per episode instead of one small array per key per agent step."""
    restart_failed: bool = True
    """Restart an env runner that died (a lost node, a killed process); training goes on meanwhile with
    the healthy runners, which sample the whole batch."""
    restart_delay_s: float = 5.0
    """Seconds a runner whose code raised waits before it exits to be restarted (RLlib's default is 60). A
    runner whose process or node died is restarted by Ray at once, training going on meanwhile."""

    def __post_init__(self) -> None:
        if self.runner not in RUNNERS:
            raise ValueError(f"env_runners.runner must be one of {list(RUNNERS)}, got {self.runner!r}")
        _check("env_runners.num_env_runners", self.num_env_runners, 0, 256, integer=True)
        _check("env_runners.num_envs_per_env_runner", self.num_envs_per_env_runner, 1, 4096, integer=True)
        _check("env_runners.num_cpus_per_env_runner", self.num_cpus_per_env_runner, 0.0, 64.0)
        if self.rollout_fragment_length != "auto":
            _check("env_runners.rollout_fragment_length", self.rollout_fragment_length, 1, 10**7, integer=True)
        if not isinstance(self.episodes_to_numpy, bool):
            raise ValueError(f"env_runners.episodes_to_numpy must be a bool, got {self.episodes_to_numpy!r}")
        if not isinstance(self.restart_failed, bool):
            raise ValueError(f"env_runners.restart_failed must be a bool, got {self.restart_failed!r}")
        _check("env_runners.restart_delay_s", self.restart_delay_s, 0.0, 3600.0)


RUNNERS = ("team", "rllib")
"""Values of ``env_runners.runner``."""


@dataclass(frozen=True)
class LearnerParams:
    """Learners: 0 trains in the algorithm's process (a laptop); k > 0 starts k learner actors, each
    updating on its share of the train batch, gradients averaged (RLlib's data parallelism)."""

    num_learners: int = 0
    """Learner actors (0: the learner lives in the algorithm's process)."""
    num_gpus_per_learner: float = 0.0
    """GPUs per learner (with ``num_learners: 0``, the algorithm's process takes them); 0: CPU."""
    num_cpus_per_learner: float = 1.0
    """CPUs Ray reserves per learner actor (with ``num_learners > 0`` and no GPU)."""

    def __post_init__(self) -> None:
        _check("learners.num_learners", self.num_learners, 0, 256, integer=True)
        _check("learners.num_gpus_per_learner", self.num_gpus_per_learner, 0.0, 8.0)
        _check("learners.num_cpus_per_learner", self.num_cpus_per_learner, 0.0, 64.0)


@dataclass(frozen=True)
class EvalParams:
    """Greedy evaluation on the batched simulator, in the trainer's process, with the current module
    (``rllib_encircle.evaluation.evaluate``; paper: 100 episodes)."""

    interval: int = 5
    """Evaluate every this many training iterations (0: never)."""
    episodes: int = 100
    """Episodes per evaluation."""
    explore: bool = False
    """False: greedy (argmax) actions, as in the paper; True: actions sampled from the policy, as it acts
    in training. The curriculum's threshold reads this evaluation; the final test reports both."""
    final_episodes: int = 500
    """Episodes of the final test on the simulator, with a new seed (paper: 500; 0: none)."""

    def __post_init__(self) -> None:
        _check("evaluation.interval", self.interval, 0, 10**6, integer=True)
        _check("evaluation.final_episodes", self.final_episodes, 0, 10**6, integer=True)
        _check("evaluation.episodes", self.episodes, 1, 10**6, integer=True)
        if not isinstance(self.explore, bool):
            raise ValueError(f"evaluation.explore must be a bool, got {self.explore!r}")


@dataclass(frozen=True)
class RecordParams:
    """Greedy episodes of the policy being trained, recorded as MCAP files in ``<trial dir>/episodes/``.

    See :mod:`rllib_encircle.training.recording` (names, seeds, where the trial dir is).
    """

    enabled: bool = True
    """Record; False registers no callback at all, so training runs exactly as without recording."""
    episodes: int = 2
    """Episodes recorded per recorded evaluation round (the round's first K)."""
    interval: int = 1
    """Record every this many evaluation rounds (rounds come every ``evaluation.interval`` iterations)."""
    live_port: int | None = None
    """Also serve the recorded episodes live to Foxglove over WebSocket on 127.0.0.1:PORT, from the process that
    records them (``episode_log.live``; 0: any free port, logged); None: no live view."""

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"record.enabled must be a bool, got {self.enabled!r}")
        _check("record.episodes", self.episodes, 1, MAX_RECORD_EPISODES, integer=True)
        _check("record.interval", self.interval, 1, 10**6, integer=True)
        if self.live_port is not None:
            _check("record.live_port", self.live_port, 0, 65535, integer=True)


@dataclass(frozen=True)
class CurriculumParams:
    """Stages of tasks trained in turn (paper Tables I and II); see :mod:`rllib_encircle.training.curriculum`.

    Example (YAML)::

        curriculum:
          threshold: 0.9
          stages: [{n_robots: 2}, {n_robots: 3}, {n_robots: 4, target_speed: 0.2}]
    """

    stages: tuple[Mapping[str, Any], ...] = ()
    """Each stage's task as ``env`` fields (n_robots, n_obstacles, target_speed) over the ``env`` section;
    empty: one stage, the ``env`` task itself. A mapping of lists is the grid of all their combinations, the
    first key outermost: ``{target_speed: [0.2, 0.4], n_robots: [2, 3]}`` is (0.2, 2), (0.2, 3), (0.4, 2),
    (0.4, 3)."""
    threshold: float = 0.9
    """Greedy-evaluation success rate that passes a stage (the paper's 90%); the last stage passing ends
    the run."""
    min_updates: int = 1
    """Updates (training iterations) a stage needs before it may pass."""
    max_updates: int = 0
    """Update budget of a stage: a stage that has not passed after this many updates ends anyway, its module
    is saved as a stage that ran out of budget (not a pass), and the run goes on to the next stage; after
    the last stage the run ends with its final test. 0: no budget, a stage trains until it passes (the
    paper's rule). With a budget, a whole curriculum finishes in bounded time and every stage gets a figure."""
    metric: str = "success"
    """The evaluation figure the threshold applies to: ``success`` (the paper's rule) or
    ``collision_free_success`` (success with no collision at any step of the episode, so a stage cannot
    pass before the team has learned to avoid obstacles)."""
    consecutive: int = 1
    """Evaluations in a row at or above the threshold that pass a stage (the paper: 1); more keep a policy
    below the bar from passing on one lucky draw."""
    rehearsal: float = 0.0
    """Probability that a training episode takes the task of an earlier stage instead of the current one
    (drawn uniformly among the earlier stages, per episode); 0: the paper's rule, every episode trains the
    current stage. Against forgetting: a policy trained stage by stage only is a specialist in the last
    team size. The curriculum's evaluation always runs the current stage."""
    start_stage: int = 0
    """The stage a new run starts in (with ``encircle train --restore`` to continue from a module that
    passed the stages before it). Those earlier stages are not evaluated; ``rehearsal`` still draws them."""
    plateau_patience: int = 0
    """Evaluations of a stage in a row without a new best ``metric`` (the stage's best so far) after which its
    learning rate is multiplied by ``plateau_lr_factor``, as PyTorch's ``ReduceLROnPlateau``; each new stage
    starts again at ``ppo.lr`` (:mod:`rllib_encircle.training.plateau`). 0: the rate stays ``ppo.lr`` (the
    paper's rule)."""
    plateau_floor: float = 0.0
    """With ``plateau_patience``: evaluations count toward a plateau once the stage's best has reached this figure
    (a stage that starts near 0 % is learning, not on a plateau); after that all count, also those below it;
    0: all count."""
    plateau_lr_factor: float = 0.2
    """With ``plateau_patience``: the factor, in (0, 1), that each plateau multiplies the rate by."""
    plateau_min_lr: float = 1e-5
    """With ``plateau_patience``: the rate never falls below this."""
    keep_best: bool = False
    """Also keep each stage's best-evaluated module (the ``metric`` of its evaluations; of equal figures the
    later one), in ``<trial dir>/stages/best/``, and give the final test of the last stage's best module beside
    that of the last one (``final_test.json``'s ``test.best_module``, the same episodes). A stage's training
    still goes on from its last module. For a stage that spends its budget on a plateau, where one
    evaluation's module may be points above the last; raise ``evaluation.episodes`` with it, as the best of
    several 100-episode evaluations is mostly the luckiest draw. False: only the module a stage ends with."""

    def __post_init__(self) -> None:
        stages: Any = self.stages
        if isinstance(stages, Mapping):
            stages = stage_grid(stages)
        if isinstance(stages, (str, bytes)) or not isinstance(stages, (list, tuple)):
            raise ValueError(
                f"curriculum.stages must be a list of mappings or a mapping of lists, got {type(stages).__name__}"
            )
        for i, stage in enumerate(stages):
            if not isinstance(stage, Mapping) or not stage:
                raise ValueError(f"curriculum.stages[{i}] must be a non-empty mapping of task fields, got {stage!r}")
            unknown = sorted(k for k in stage if k not in STAGE_FIELDS)
            if unknown:
                raise ValueError(f"curriculum.stages[{i}]: unknown keys {unknown}; known: {list(STAGE_FIELDS)}")
        object.__setattr__(self, "stages", tuple(dict(stage) for stage in stages))
        _check("curriculum.threshold", self.threshold, 0.0, 1.0)
        _check("curriculum.min_updates", self.min_updates, 1, 10**9, integer=True)
        _check("curriculum.max_updates", self.max_updates, 0, 10**9, integer=True)
        if 0 < self.max_updates < self.min_updates:
            raise ValueError(
                f"curriculum.max_updates must be 0 (no budget) or at least curriculum.min_updates "
                f"({self.min_updates}), got {self.max_updates}"
            )
        if self.metric not in PASS_METRICS:
            raise ValueError(f"curriculum.metric must be one of {list(PASS_METRICS)}, got {self.metric!r}")
        _check("curriculum.consecutive", self.consecutive, 1, 1000, integer=True)
        _check("curriculum.rehearsal", self.rehearsal, 0.0, 1.0, high_open=True)  # 1: the stage never trains
        _check("curriculum.plateau_patience", self.plateau_patience, 0, 10**6, integer=True)
        _check("curriculum.plateau_floor", self.plateau_floor, 0.0, 1.0)
        _check("curriculum.plateau_lr_factor", self.plateau_lr_factor, 0.0, 1.0, low_open=True, high_open=True)
        _check("curriculum.plateau_min_lr", self.plateau_min_lr, 0.0, 1.0, low_open=True)
        if not isinstance(self.keep_best, bool):
            raise ValueError(f"curriculum.keep_best must be a bool (true or false), got {self.keep_best!r}")
        last = max(len(self.stages), 1) - 1
        if isinstance(self.start_stage, bool) or not isinstance(self.start_stage, int):
            raise ValueError(f"curriculum.start_stage must be an integer, got {self.start_stage!r}")
        if not 0 <= self.start_stage <= last:
            raise ValueError(
                f"curriculum.start_stage={self.start_stage} is out of range [0, {last}] "
                f"(the index of one of the {last + 1} stages)"
            )


PASS_METRICS: tuple[str, ...] = ("success", "collision_free_success")
"""Evaluation figures a curriculum threshold may apply to (``curriculum.metric``)."""


STAGE_FIELDS: tuple[str, ...] = ("n_robots", "n_obstacles", "target_speed")
"""The env fields a curriculum stage may set: the task (the observation layout stays fixed)."""


@dataclass(frozen=True)
class StopParams:
    """Limits on a run, whichever comes first (None: not used); a finished curriculum always stops it."""

    env_steps: int | None = 2_000_000
    """Env steps sampled."""
    minutes: float | None = 60.0
    """Wall-clock minutes of training."""
    iterations: int | None = None
    """Training iterations."""

    def __post_init__(self) -> None:
        if self.env_steps is not None:
            _check("stop.env_steps", self.env_steps, 1, 10**12, integer=True)
        if self.minutes is not None:
            _check("stop.minutes", self.minutes, 0.0, 10**6, low_open=True)
        if self.iterations is not None:
            _check("stop.iterations", self.iterations, 1, 10**9, integer=True)


def _default_model() -> dict[str, Any]:
    """The paper's network sizes, as the module resolves them."""
    return EncircleModelConfig().to_dict()


# n = 2, m = 2, stationary target: the curriculum's first stage (paper Table I). Target-relative positions:
# the task is translation invariant, and this frame reached the bar (the paper's "world" frame is an option).
DEFAULT_ENV = EnvConfig(n_robots=2, n_obstacles=2, frame="target")


@dataclass(frozen=True)
class TrainConfig:
    """Everything one PPO training run needs; ``TrainConfig.from_dict`` reads it from plain data.

    Example:
        >>> cfg = TrainConfig.from_dict({"env": {"n_robots": 3}, "ppo": {"lr": 1e-3}})
        >>> cfg.env.n_robots, cfg.ppo.lr, cfg.env_runners.num_env_runners
        (3, 0.001, 2)
        >>> TrainConfig.from_dict({"ppo": {"lr": -1}})
        Traceback (most recent call last):
        ...
        ValueError: ppo.lr=-1 is out of range (0.0, 1.0]
    """

    env: EnvConfig = DEFAULT_ENV
    """The task and every simulator constant (RLlib's ``env_config``)."""
    model: Mapping[str, Any] = field(default_factory=_default_model)
    """``model_config`` of EncircleRLModule (keys of EncircleModelConfig; missing keys take the paper's)."""
    ppo: PPOParams = PPOParams()
    """PPO hyperparameters."""
    env_runners: RunnerParams = RunnerParams()
    """Sampling actors."""
    learners: LearnerParams = LearnerParams()
    """Learner actors and their GPUs."""
    evaluation: EvalParams = EvalParams()
    """Greedy evaluation."""
    curriculum: CurriculumParams = CurriculumParams()
    """Stages of tasks and the success rate that passes one (default: the ``env`` task alone)."""
    stop: StopParams = StopParams()
    """Limits on the run."""
    record: RecordParams = RecordParams()
    """Greedy episodes recorded as MCAP files during training."""
    seed: int = 0
    """Seed of RLlib (env runners' envs and torch)."""
    checkpoint_interval: int = 10
    """Save a checkpoint every this many iterations (and always at the end); 0: only at the end."""
    metrics_window: int = 100
    """Episodes over which the training custom metrics are averaged."""
    torch_threads: int = 1
    """torch intra-op threads in every env runner (small batches: 1 is fastest)."""
    learner_threads: int = 2
    """torch intra-op threads of the learner (the algorithm's process). PPO samples and learns in turn, so
    the runners' cores are free while it learns."""

    def __post_init__(self) -> None:
        for name, cls in (
            ("env", EnvConfig),
            ("ppo", PPOParams),
            ("env_runners", RunnerParams),
            ("learners", LearnerParams),
            ("evaluation", EvalParams),
            ("curriculum", CurriculumParams),
            ("stop", StopParams),
            ("record", RecordParams),
        ):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}")
        if not isinstance(self.model, Mapping):
            raise ValueError(f"model must be a mapping of model_config keys, got {type(self.model).__name__}")
        try:
            resolved = EncircleModelConfig.from_dict(self.model).to_dict()
        except ValueError as err:
            raise ValueError(f"model: {err}") from None
        object.__setattr__(self, "model", resolved)  # frozen: store the full, resolved dict once
        _check("seed", self.seed, 0, 2**31 - 1, integer=True)
        _check("checkpoint_interval", self.checkpoint_interval, 0, 10**6, integer=True)
        _check("metrics_window", self.metrics_window, 1, 10**6, integer=True)
        _check("torch_threads", self.torch_threads, 1, 256, integer=True)
        _check("learner_threads", self.learner_threads, 1, 256, integer=True)
        if self.curriculum.plateau_patience > 0 and self.curriculum.plateau_min_lr >= self.ppo.lr:
            raise ValueError(
                f"curriculum.plateau_min_lr={self.curriculum.plateau_min_lr:g} must be below ppo.lr={self.ppo.lr:g} "
                "when curriculum.plateau_patience is set (the rate could never fall)"
            )
        if self.model["gacm_rounds"] != self.env.comm_hops:
            raise ValueError(
                f"model.gacm_rounds={self.model['gacm_rounds']} must equal env.comm_hops={self.env.comm_hops} "
                "(K: the observation carries robots up to K hops away)"
            )
        stage_envs(self.env, self.curriculum.stages)  # every stage's task is valid for this env

    def stage_envs(self) -> list[EnvConfig]:
        """The env config of each curriculum stage (``[env]`` without stages)."""
        return stage_envs(self.env, self.curriculum.stages)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrainConfig:
        """Build from plain data (e.g. YAML): nested dicts for the sections; unknown keys are errors.

        Raises:
            ValueError: an unknown key at any level, or a bad value (the message names the field).
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"TrainConfig must be a mapping, got {type(data).__name__}")
        known = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(k for k in data if k not in known)
        if unknown:
            raise ValueError(f"unknown TrainConfig keys: {unknown}; known: {known}")
        kwargs: dict[str, Any] = dict(data)
        if "env" in data and not isinstance(data["env"], EnvConfig):
            if not isinstance(data["env"], Mapping):
                raise ValueError(f"env must be a mapping, got {type(data['env']).__name__}")
            kwargs["env"] = DEFAULT_ENV.replace(**data["env"])
        sections = {
            "ppo": PPOParams,
            "env_runners": RunnerParams,
            "learners": LearnerParams,
            "evaluation": EvalParams,
            "curriculum": CurriculumParams,
            "stop": StopParams,
            "record": RecordParams,
        }
        for name, section in sections.items():
            if name in data and not isinstance(data[name], section):
                kwargs[name] = from_mapping(section, data[name], name)
        return cls(**kwargs)

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (JSON-safe) that :meth:`from_dict` reads back."""
        return {
            "env": self.env.to_dict(),
            "model": dict(self.model),
            "ppo": dataclasses.asdict(self.ppo),
            "env_runners": dataclasses.asdict(self.env_runners),
            "learners": dataclasses.asdict(self.learners),
            "evaluation": dataclasses.asdict(self.evaluation),
            # every field, so a new one cannot be dropped on the way to the trial (config.json, Tune's params)
            "curriculum": {
                **dataclasses.asdict(self.curriculum),
                "stages": [dict(stage) for stage in self.curriculum.stages],
            },
            "stop": dataclasses.asdict(self.stop),
            "record": dataclasses.asdict(self.record),
            "seed": self.seed,
            "checkpoint_interval": self.checkpoint_interval,
            "metrics_window": self.metrics_window,
            "torch_threads": self.torch_threads,
            "learner_threads": self.learner_threads,
        }

    def replace(self, **changes: Any) -> TrainConfig:
        """A copy with top-level fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


def stage_envs(base: EnvConfig, stages: Sequence[Mapping[str, Any]]) -> list[EnvConfig]:
    """The env config of each stage: ``base`` with the stage's fields; no stages: ``[base]``.

    Raises:
        ValueError: a stage field that is not a task field or is out of range (named by stage index).
    """
    if not stages:
        return [base]
    envs = []
    for i, stage in enumerate(stages):
        try:
            envs.append(base.replace(**stage))
        except (TypeError, ValueError) as err:
            raise ValueError(f"curriculum.stages[{i}]: {err}") from None
    return envs


def stage_grid(axes: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The stages of a grid: every combination of the axes' values, the first axis outermost.

    Raises:
        ValueError: an axis whose values are not a non-empty list (named).

    Example:
        >>> [(s["target_speed"], s["n_robots"]) for s in stage_grid({"target_speed": [0.2, 0.4], "n_robots": [2, 3]})]
        [(0.2, 2), (0.2, 3), (0.4, 2), (0.4, 3)]
    """
    for key, values in axes.items():
        if not isinstance(values, (list, tuple)) or not values:
            raise ValueError(f"curriculum.stages.{key} must be a non-empty list of values, got {values!r}")
    keys = list(axes)
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*(axes[k] for k in keys))]
