"""The curriculum over team size and target speed (paper Sec. IV-B, Tables I and II), as an RLlib callback.

A curriculum is a list of stages, each a task (n robots, m obstacles, target speed v_T). Training starts in
stage 0; after every ``evaluation.interval``-th update the current module is evaluated greedily on the
batched simulator (``evaluation.episodes`` episodes of the stage's task, a new seed per round), and when
the success rate (or ``curriculum.metric``) reaches ``curriculum.threshold`` in ``curriculum.consecutive``
evaluations in a row (the paper: one) the run moves to the next stage: every env runner of
the training (and evaluation) group gets the new task, which its sub-envs start at their next reset.
With ``curriculum.max_updates`` a stage that has not passed within that many updates ends anyway (its
budget is spent, which is not a pass) and the run moves on. When the last stage passes or spends its
budget, the curriculum is done and the run stops. With ``curriculum.plateau_patience`` a stage whose
evaluations stop improving trains on at a lower learning rate (:mod:`rllib_encircle.training.plateau`);
``lr`` is the rate of the next update and ``lr_lowered`` says this evaluation lowered it. With
``curriculum.rehearsal`` some training episodes replay earlier stages
(:mod:`rllib_encircle.training.rehearsal`); a run may start at ``curriculum.start_stage``. With
``curriculum.keep_best`` every evaluation that is the stage's best so far also writes the module to
``stages/best/`` (``best_module`` says which update that was).

Per iteration the result gets (tools read these from Tune's ``result.json``)::

    result["curriculum"] = {"stage", "stages", "n_robots", "n_obstacles", "target_speed",
                            "updates_in_stage", "passed", "budget_spent", "max_updates", "done",
                            "threshold", "metric", "consecutive", "evals_in_row", "rehearsal",
                            "lr", "lr_lowered", "plateau_patience", "evals_since_best",
                            "best_module"}
    result["eval"] = {"success", "collision_free_success", "collision_rate", "mpr", "mel",
                      "episode_length", "obstacle_on_circle_success", "episodes",
                      "time_s"}                                        # evaluation iterations only

``stage`` is the stage this iteration trained and was evaluated in; ``passed`` says the next iteration
starts the next stage, and so does ``budget_spent`` (the stage ended on its update budget, unpassed).
The state (stage, updates in it, when each stage passed or spent its budget) lives on the algorithm
(:class:`~rllib_encircle.training.algorithm.EncirclePPO`) and is part of its checkpoints, so a resumed
run continues at the stage it reached.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from ray.rllib.callbacks.callbacks import RLlibCallback

from rllib_encircle.evaluation import evaluate
from rllib_encircle.offline.module_dir import write_module_dir
from rllib_encircle.policies.learned import LearnedPolicy, SampledPolicy
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.world import Task
from rllib_encircle.training.persist import persist_to_trial
from rllib_encircle.training.plateau import PlateauRule, set_learning_rate
from rllib_encircle.training.recording import eval_round_seed
from rllib_encircle.training.rehearsal import task_dict

CURRICULUM_KEY = "curriculum"
EVAL_KEY = "eval"


@dataclass
class CurriculumState:
    """Where a run is in its curriculum; saved in the algorithm's checkpoints.

    Attributes:
        stage: index of the current stage.
        updates_in_stage: training iterations (PPO updates) spent in it so far.
        done: the last stage passed.
        passed: one record per passed stage: stage, updates, iteration, env steps, success,
            collision_free_success, time_s, module_dir.
        evals_in_row: evaluations in a row, in this stage, at or above the threshold.
        budget_spent: one record, as in ``passed``, per stage that ended unpassed on its update budget
            (``success`` is its last evaluation's, None if it had none).
        last_eval: the current stage's latest evaluation figures (success, collision_free_success);
            None before its first.
        lr: the current stage's learning rate once lowered on a plateau (``training/plateau.py``); None:
            ``ppo.lr``.
        best_eval: the stage's best evaluation figure (``curriculum.metric``) so far; None before its first.
        evals_since_best: the stage's evaluations since that best (or since the rate was last lowered).
        lr_drops: one record per lowering of the rate: stage, updates, iteration, lr, best.
        stage_best: with ``curriculum.keep_best``, the stage's best evaluation so far and where its module is:
            iteration, updates, figure (``curriculum.metric``), success, collision_free_success, module_dir;
            None before its first evaluation (and without ``keep_best``).
    """

    stage: int = 0
    updates_in_stage: int = 0
    done: bool = False
    passed: list[dict[str, Any]] = field(default_factory=list)
    evals_in_row: int = 0
    budget_spent: list[dict[str, Any]] = field(default_factory=list)
    last_eval: dict[str, Any] | None = None
    lr: float | None = None
    best_eval: float | None = None
    evals_since_best: int = 0
    lr_drops: list[dict[str, Any]] = field(default_factory=list)
    stage_best: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain data (goes into checkpoints)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CurriculumState:
        """Inverse of :meth:`to_dict`."""
        return cls(
            stage=int(data["stage"]),
            updates_in_stage=int(data["updates_in_stage"]),
            done=bool(data["done"]),
            passed=[dict(p) for p in data.get("passed", [])],
            evals_in_row=int(data.get("evals_in_row", 0)),  # absent in checkpoints of earlier versions
            budget_spent=[dict(p) for p in data.get("budget_spent", [])],
            last_eval=None if data.get("last_eval") is None else dict(data["last_eval"]),
            lr=None if data.get("lr") is None else float(data["lr"]),
            best_eval=None if data.get("best_eval") is None else float(data["best_eval"]),
            evals_since_best=int(data.get("evals_since_best", 0)),
            lr_drops=[dict(d) for d in data.get("lr_drops", [])],
            stage_best=None if data.get("stage_best") is None else dict(data["stage_best"]),
        )

    def count_plateau(self, figure: float) -> None:
        """Count one evaluation of the stage toward a plateau: a new best resets the count, and so does a
        perfect one (1.0), which no later evaluation can beat: a stage at 100 % is not on a plateau.

        >>> state = CurriculumState()
        >>> for figure in (0.5, 0.7, 0.6, 0.7): state.count_plateau(figure)
        >>> state.best_eval, state.evals_since_best
        (0.7, 2)
        >>> for figure in (1.0, 1.0, 1.0): state.count_plateau(figure)
        >>> state.best_eval, state.evals_since_best
        (1.0, 0)
        """
        if self.best_eval is None or figure > self.best_eval or figure >= 1.0:
            self.best_eval, self.evals_since_best = figure, 0
        else:
            self.evals_since_best += 1


def judge_evaluation(
    state: CurriculumState,
    figures: dict[str, Any],
    threshold: float,
    metric: str = "success",
    consecutive: int = 1,
    min_updates: int = 1,
) -> bool:
    """Count one evaluation of the current stage in ``state``; True when it passes the stage.

    An evaluation whose ``figures[metric]`` is at or above ``threshold`` extends ``state.evals_in_row``, any
    other resets it to 0. The stage passes when ``consecutive`` evaluations in a row met the threshold and
    the stage has had ``min_updates`` updates (``state.updates_in_stage``, this one counted).
    """
    if figures[metric] >= threshold:
        state.evals_in_row += 1
    else:
        state.evals_in_row = 0
    return state.evals_in_row >= consecutive and state.updates_in_stage >= min_updates


def judge_plateau(state: CurriculumState, figure: float, rule: PlateauRule) -> float | None:
    """Count one unpassed evaluation of the current stage toward a plateau in ``state``.

    Evaluations count once the stage's best has reached ``rule.floor`` (the one that reaches it included):
    each sets a new best or counts one more since the best (:meth:`CurriculumState.count_plateau`), so a
    stage that falls back below the floor keeps counting. Returns the stage's new, lower learning rate when the
    count reaches ``rule.patience`` (``state.lr`` is set to it and the count starts again), else None.
    """
    if rule.patience <= 0 or max(figure, state.best_eval or 0.0) < rule.floor:
        return None
    state.count_plateau(figure)
    lr = rule.next_lr(state.lr if state.lr is not None else rule.base_lr, state.evals_since_best)
    if lr is not None:
        state.lr, state.evals_since_best = lr, 0
    return lr


def set_task_everywhere(
    algorithm: Any, env: EnvConfig, rehearse: list[EnvConfig] | None = None, rehearsal: float = 0.0
) -> int:
    """Give every env runner (training and evaluation groups, local and remote) the task of ``env``.

    The training group's envs also get the tasks of ``rehearse`` (earlier stages), which start an episode
    with probability ``rehearsal`` (see :mod:`rllib_encircle.training.rehearsal`); the evaluation group's
    run ``env`` only. Sub-envs take the change at their next reset. Returns the number of sub-envs updated.
    """

    task = task_dict(env)
    earlier = [task_dict(e) for e in rehearse or []]

    def apply(env_runner: Any, training: bool) -> int:
        if hasattr(env_runner, "set_encircle_task"):  # the team runner: its B worlds at once
            return int(env_runner.set_encircle_task(task, earlier if training else [], rehearsal if training else 0.0))
        vector_env = getattr(env_runner, "env", None)
        if vector_env is None:  # the training group's local runner when remote runners sample
            return 0
        count = 0
        for sub_env in getattr(vector_env, "envs", [vector_env]):
            sub_env.unwrapped.set_task(**task)
            if hasattr(sub_env.unwrapped, "set_rehearsal"):
                sub_env.unwrapped.set_rehearsal(earlier if training else [], rehearsal if training else 0.0)
            count += 1
        return count

    updated = 0
    training_group = getattr(algorithm, "env_runner_group", None)
    eval_group = getattr(algorithm, "eval_env_runner_group", None)
    for group, training in ((training_group, True), (eval_group, False)):
        if group is not None:
            updated += sum(group.foreach_env_runner(lambda r, t=training: apply(r, t), local_env_runner=True))
    return updated


def runner_task(env_runner: Any) -> tuple[Task, list[Task], float] | None:
    """What an env runner's next episodes start with: (the stage's task, the rehearsal tasks, their
    probability), for the team runner and RLlib's alike; None on a runner without envs."""
    if hasattr(env_runner, "set_encircle_task"):
        if env_runner.world is None:
            return None
        return env_runner.stage_task, list(env_runner.earlier), env_runner.probability
    vector_env = getattr(env_runner, "env", None)
    if vector_env is None:
        return None
    env = getattr(vector_env, "envs", [vector_env])[0].unwrapped
    earlier, probability = getattr(env, "rehearsal", ([], 0.0))
    return env.task, list(earlier), probability


def push_stage(algorithm: Any) -> int:
    """:func:`set_task_everywhere` with the task of ``algorithm``'s current stage and its rehearsal.

    Uses ``algorithm.curriculum_stages``, ``curriculum_state`` and ``curriculum_rehearsal`` (set by
    :class:`CurriculumCallback`); returns 0 without a curriculum.
    """
    stages, state = getattr(algorithm, "curriculum_stages", None), getattr(algorithm, "curriculum_state", None)
    if not stages or state is None:
        return 0
    stage = min(state.stage, len(stages) - 1)
    rehearsal = getattr(algorithm, "curriculum_rehearsal", 0.0)
    return set_task_everywhere(algorithm, stages[stage], stages[:stage], rehearsal)


class CurriculumCallback(RLlibCallback):
    """Greedy evaluation, stage advance and the ``curriculum`` / ``eval`` result keys (module docstring).

    Args:
        stages: the env config of each stage (:func:`stage_envs`).
        threshold: evaluation figure (``metric``) that passes a stage.
        min_updates: updates a stage needs before it may pass.
        max_updates: updates after which an unpassed stage ends anyway (0: no budget).
        metric: the evaluation figure the threshold applies to (``success`` or ``collision_free_success``).
        consecutive: evaluations in a row at or above the threshold that pass a stage.
        eval_interval: evaluate every this many iterations (0: never, so no stage ever passes).
        eval_episodes: episodes per evaluation.
        seed: the run's seed; round r is seeded ``eval_round_seed(seed, r)``.
        module_id: the shared module's id.
        explore: evaluate with actions sampled from the policy (False: greedy, the paper's rule).
        start_stage: the stage a fresh run starts in (a restored run keeps its own).
        rehearsal: probability that a training episode takes an earlier stage's task.
        keep_best: also save the module of each evaluation that is the stage's best so far (``stages/best/``).
        plateau: when a stage's learning rate falls (:class:`~rllib_encircle.training.plateau.PlateauRule`);
            None: it never does.
    """

    def __init__(
        self,
        stages: list[EnvConfig],
        threshold: float,
        min_updates: int,
        eval_interval: int,
        eval_episodes: int,
        seed: int,
        module_id: str,
        explore: bool = False,
        metric: str = "success",
        consecutive: int = 1,
        start_stage: int = 0,
        rehearsal: float = 0.0,
        max_updates: int = 0,
        plateau: PlateauRule | None = None,
        keep_best: bool = False,
    ) -> None:
        super().__init__()
        if not stages:
            raise ValueError("a curriculum needs at least one stage")
        self.stages = stages
        self.threshold = threshold
        self.min_updates = min_updates
        self.max_updates = max_updates
        self.eval_interval = eval_interval
        self.eval_episodes = eval_episodes
        self.seed = seed
        self.module_id = module_id
        self.explore = explore
        self.metric = metric
        self.consecutive = consecutive
        self.start_stage = start_stage
        self.rehearsal = rehearsal
        self.keep_best = keep_best
        self.plateau = plateau or PlateauRule()

    def on_algorithm_init(self, *, algorithm: Any, **kwargs: Any) -> None:
        """Attach the stages and a fresh state to the algorithm (a restore replaces the state later)."""
        algorithm.curriculum_stages = self.stages
        algorithm.curriculum_rehearsal = self.rehearsal
        if getattr(algorithm, "curriculum_state", None) is None:
            # The runners' env_config already holds this stage's task and rehearsal (build_ppo_config).
            algorithm.curriculum_state = CurriculumState(stage=self.start_stage)

    def on_env_runners_recreated(self, *, algorithm: Any, **kwargs: Any) -> None:
        """A restarted env runner comes back with the env_config's task: give it the current stage's."""
        if getattr(algorithm, "curriculum_state", None) is not None:
            push_stage(algorithm)

    def on_train_result(self, *, algorithm: Any, result: dict, **kwargs: Any) -> None:
        """Count the update, evaluate when due, advance the stage when it passes; fill the result keys."""
        state: CurriculumState = algorithm.curriculum_state
        stage = min(state.stage, len(self.stages) - 1)
        env = self.stages[stage]
        state.updates_in_stage += 1
        iteration = int(result.get("training_iteration", 0))
        passed = lowered = False
        if not state.done and self.eval_interval > 0 and iteration % self.eval_interval == 0:
            figures = evaluate_module(
                algorithm, self.module_id, env, self.eval_episodes, self.seed, iteration, explore=self.explore
            )
            result[EVAL_KEY] = figures
            if self.keep_best:
                self._keep_if_best(algorithm, state, stage, env, figures, iteration)
            passed = judge_evaluation(state, figures, self.threshold, self.metric, self.consecutive, self.min_updates)
            # A budget can run out on an update without an evaluation: keep the stage's latest figures.
            state.last_eval = {k: figures[k] for k in ("success", "collision_free_success")}
            if not passed:
                lowered = self._count_plateau(algorithm, state, float(figures[self.metric]), iteration)
        budget_spent = not passed and not state.done and 0 < self.max_updates <= state.updates_in_stage
        last_stage = stage == len(self.stages) - 1
        best = state.stage_best
        kept = None if best is None else {k: best[k] for k in ("iteration", "updates", "figure")}
        result[CURRICULUM_KEY] = {
            "stage": stage,
            "stages": len(self.stages),
            "n_robots": env.n_robots,
            "n_obstacles": env.n_obstacles,
            "target_speed": env.target_speed,
            "updates_in_stage": state.updates_in_stage,
            "passed": passed,
            "budget_spent": budget_spent,
            "max_updates": self.max_updates,
            "done": state.done or ((passed or budget_spent) and last_stage),
            "threshold": self.threshold,
            "metric": self.metric,
            "consecutive": self.consecutive,
            "evals_in_row": state.evals_in_row,
            "rehearsal": self.rehearsal if stage > 0 else 0.0,
            "lr": state.lr if state.lr is not None else self.plateau.base_lr,
            "lr_lowered": lowered,
            "plateau_patience": self.plateau.patience,
            "evals_since_best": state.evals_since_best,
            "best_module": kept,
        }
        if passed or budget_spent:
            runners = result.get("env_runners", {})
            latest = state.last_eval or {}  # this update's evaluation, or the stage's latest before it
            record = {
                "stage": stage,
                "updates": state.updates_in_stage,
                "iteration": iteration,
                "env_steps": int(runners.get("num_env_steps_sampled_lifetime", 0) or 0),
                "success": latest.get("success"),
                "collision_free_success": latest.get("collision_free_success"),
                "time_s": float(result.get("time_total_s", 0.0) or 0.0),
            }
            if self.keep_best:
                record["best"] = None if state.stage_best is None else dict(state.stage_best)
            record["module_dir"] = save_stage_module(
                algorithm, self.module_id, stage, env, explore=self.explore, passed=passed
            )
            (state.passed if passed else state.budget_spent).append(record)
            state.evals_in_row, state.last_eval = 0, None
            if last_stage:
                state.done = True
            else:
                state.stage, state.updates_in_stage = stage + 1, 0
                push_stage(algorithm)
                state.best_eval, state.evals_since_best, state.stage_best = None, 0, None
                if state.lr is not None:  # a new stage is a new task: back to ppo.lr
                    state.lr = None
                    set_learning_rate(algorithm, self.plateau.base_lr)

    def _keep_if_best(
        self, algorithm: Any, state: CurriculumState, stage: int, env: EnvConfig, figures: dict, iteration: int
    ) -> None:
        """Save the module to ``stages/best/`` when this evaluation's ``metric`` is the stage's best so far (or
        equals it: the later module has trained longer on the same evidence); record it in ``state``."""
        figure = float(figures[self.metric])
        if state.stage_best is not None and figure < state.stage_best["figure"]:
            return
        best = {
            "iteration": iteration,
            "updates": state.updates_in_stage,
            "figure": figure,
            "success": figures["success"],
            "collision_free_success": figures["collision_free_success"],
        }
        best["module_dir"] = save_stage_module(
            algorithm, self.module_id, stage, env, explore=self.explore, passed=None, best=best
        )
        state.stage_best = best

    def _count_plateau(self, algorithm: Any, state: CurriculumState, figure: float, iteration: int) -> bool:
        """Count an unpassed evaluation toward a plateau; lower the learners' rate when it is one (True)."""
        lr = judge_plateau(state, figure, self.plateau)
        if lr is None:
            return False
        state.lr_drops.append(
            {
                "stage": state.stage,
                "updates": state.updates_in_stage,
                "iteration": iteration,
                "lr": lr,
                "best": state.best_eval,
            }
        )
        set_learning_rate(algorithm, lr)
        return True


STAGES_DIR = "stages"
"""Folder of the trial dir that keeps the module of every passed stage."""
BEST_DIR = "best"
"""Folder of ``stages/`` that keeps each stage's best-evaluated module (``curriculum.keep_best``)."""
STAGE_CONFIG = "config.json"
"""The stage's env config, written into its module folder (``encircle eval`` reads the frame there)."""


def stage_module_name(stage: int, env: EnvConfig) -> str:
    """``stage02_n4_m2_v0.0``: the folder of a passed stage's module."""
    return f"stage{stage:02d}_n{env.n_robots}_m{env.n_obstacles}_v{env.target_speed:.1f}"


def stage_module_path(stage: int, env: EnvConfig, best: bool = False) -> Path:
    """Where, relative to the trial dir, the stage's module goes: ``stages/<name>``, or with ``best`` its
    best-evaluated module's ``stages/best/<name>`` (``curriculum.keep_best``)."""
    folder = Path(STAGES_DIR) / BEST_DIR if best else Path(STAGES_DIR)
    return folder / stage_module_name(stage, env)


def save_stage_module(
    algorithm: Any,
    module_id: str,
    stage: int,
    env: EnvConfig,
    explore: bool = False,
    passed: bool | None = True,
    best: dict[str, Any] | None = None,
) -> str:
    """Save the module that passed ``stage`` (or spent its budget) to ``<trial dir>/stages/<stage_module_name>``.

    Beside the weights, ``config.json`` holds ``{"env": the stage's task, "stage": stage, "explore": whether
    the evaluation that passed it sampled actions, "passed": False when the stage ended on its budget}``.
    With ``best`` (the stage's best evaluation so far: iteration, updates, figure, ...) it is that evaluation's
    module instead: it goes to ``stages/best/<stage_module_name>``, with ``best`` in its ``config.json`` and
    ``passed`` None (the stage has not ended).

    These folders are what ``encircle eval --checkpoint`` and ``load_policy`` read (a module dir), and what
    the repository ships. The folder is written whole under a temporary name, then renamed. Under Tune it is
    written into the trial's working dir (``algorithm.logdir``) and copied to the trial dir at once
    (:func:`~rllib_encircle.training.persist.persist_to_trial`), so a run killed right after the pass keeps
    it. Returns the folder, relative to the trial dir.
    """

    relative = stage_module_path(stage, env, best=best is not None)
    # The stage's task beside the weights: `encircle eval` takes the observation frame from it.
    stage_config: dict[str, Any] = {"env": env.to_dict(), "stage": stage, "explore": explore, "passed": passed}
    if best is not None:
        stage_config["best"] = best
    target = write_module_dir(
        algorithm.get_module(module_id),
        Path(algorithm.logdir) / relative,
        {STAGE_CONFIG: json.dumps(stage_config, indent=2) + "\n"},
    )
    persist_to_trial(algorithm, target)
    return str(relative)


def evaluate_module(
    algorithm: Any,
    module_id: str,
    env: EnvConfig,
    episodes: int,
    seed: int,
    iteration: int,
    explore: bool = False,
) -> dict[str, Any]:
    """Evaluation of the driver's copy of the module on the batched simulator (no env runners).

    Round ``iteration`` of a run seeded ``seed`` uses ``eval_round_seed(seed, iteration)`` for the episodes
    and, with ``explore``, for the action draws too.

    Returns:
        :func:`policy_figures`, plus ``explore``: whether actions were sampled (else greedy).
    """

    module = algorithm.get_module(module_id)  # synced after every update
    round_seed = eval_round_seed(seed, iteration)
    policy: Any = LearnedPolicy(module)
    if explore:
        policy = SampledPolicy(policy, seed=round_seed)
    try:
        return {**policy_figures(policy, env, episodes, round_seed), "explore": explore}
    finally:
        module.train()  # LearnedPolicy put it in eval mode; leave it as found


def policy_figures(policy: Any, env: EnvConfig, episodes: int, seed: int) -> dict[str, Any]:
    """The paper's figures of ``policy`` over ``episodes`` episodes of ``env`` (JSON-safe).

    Returns:
        success, collision_free_success, collision_rate, mpr, mel (None without a success),
        episode_length (mean over all episodes), obstacle_on_circle_success (the success rate of the
        episodes that started with an obstacle blocking a slot of the rho circle; None if none did),
        episodes, time_s.
    """
    t0 = time.perf_counter()
    res = evaluate(policy, env, episodes=episodes, seed=seed)
    mel = float(res.mean_episode_length)
    hard = res.obstacle_on_circle_success_rate
    return {
        "success": float(res.success_rate),
        "collision_free_success": float(res.collision_free_success_rate),
        "collision_rate": float(res.collision_rate),
        "mpr": float(res.mean_per_step_reward),
        "mel": mel if math.isfinite(mel) else None,
        "episode_length": float(np.mean(res.length)),
        "obstacle_on_circle_success": hard if math.isfinite(hard) else None,
        "episodes": int(res.episodes),
        "time_s": round(time.perf_counter() - t0, 3),
    }
