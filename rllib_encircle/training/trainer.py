"""Plain ``algo.train()`` loop (no Tune): console lines, ``results.jsonl``, safe checkpoints, stop criteria.

Layout of ``out_dir``::

    config.json               the TrainConfig of the run
    results.jsonl             one JSON line per iteration (see :func:`summarize`)
    checkpoint_000010/        algo.save_to_path, renamed into place from a temp dir (last two kept)
    latest_checkpoint.txt     name of the newest complete checkpoint
    final_test.json           greedy test at the end (evaluation.final_episodes episodes, a new seed)
    episodes/                 greedy episodes of evaluation rounds as MCAP files (record.*; see recording)

Greedy evaluation runs every ``evaluation.interval`` iterations; with the default "sim" backend it is
:func:`rllib_encircle.evaluation.evaluate` on the current module (about 0.5 s per 100 episodes here,
against about 20 s for RLlib's evaluation on the driver), and its figures are the ``eval_*`` keys.

``encircle train`` is :mod:`rllib_encircle.training.command`.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.training import callbacks as cb
from rllib_encircle.training.config import MODULE_ID, StopParams, TrainConfig
from rllib_encircle.training.curriculum import CURRICULUM_KEY, EVAL_KEY, evaluate_module

CHECKPOINT_PREFIX = "checkpoint_"
LATEST = "latest_checkpoint.txt"
KEEP_CHECKPOINTS = 2
FINAL_TEST_ROUND = 99_991  # the final test's seed is that of a round no run reaches: new layouts


@dataclass
class TrainOutcome:
    """What :func:`train` returns.

    Attributes:
        checkpoint: path of the final checkpoint.
        iterations: training iterations run.
        env_steps: env steps sampled in total.
        minutes: wall-clock minutes of the loop.
        stop_reason: "success", "env_steps", "minutes" or "iterations".
        last: the last :func:`summarize` row.
        best_eval_success: the highest greedy-evaluation success seen (NaN if never evaluated).
        result: the raw result dict of the last ``algo.train()``.
        final_test: test_* figures of the final greedy test (``final_test.json``), None if disabled.
    """

    checkpoint: Path
    iterations: int
    env_steps: int
    minutes: float
    stop_reason: str
    last: dict[str, Any]
    best_eval_success: float
    result: dict[str, Any]
    final_test: dict[str, Any] | None = None


def _num(value: Any) -> float | None:
    """A finite float, or None."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def summarize(
    result: dict[str, Any], iteration_s: float, elapsed_s: float, rllib_eval_fresh: bool = True
) -> dict[str, Any]:
    """The key figures of one ``algo.train()`` result, JSON-safe (missing figures are None).

    Args:
        result: the result dict of ``algo.train()``.
        iteration_s: wall-clock seconds of this iteration.
        elapsed_s: wall-clock seconds since training started.
        rllib_eval_fresh: RLlib evaluated in this iteration (RLlib repeats the last evaluation's
            results in later iterations; those are not copied).

    Returns:
        A flat dict: iteration, env/agent steps, time, throughput, train_* and eval_* metrics.
    """
    runners = result.get("env_runners", {})
    env_steps = runners.get("num_env_steps_sampled_lifetime", result.get("num_env_steps_sampled_lifetime"))
    env_steps_iter = runners.get("num_env_steps_sampled", 0)
    row: dict[str, Any] = {
        "iteration": int(result.get("training_iteration", 0)),
        "env_steps": int(_num(env_steps) or 0),
        "agent_steps": _agent_steps(runners.get("num_agent_steps_sampled_lifetime")),
        "time_s": round(elapsed_s, 2),
        "iteration_s": round(iteration_s, 3),
        "env_steps_per_s": round((_num(env_steps_iter) or 0.0) / max(iteration_s, 1e-9), 1),
        "episodes": int(_num(runners.get("num_episodes", 0)) or 0),
    }
    names = {
        "success": cb.SUCCESS,
        "collision_free_success": cb.COLLISION_FREE_SUCCESS,
        "collision_rate": cb.COLLISION,
        "mpr": cb.MPR,
        "mel": cb.MEL,
        "episode_length": cb.EPISODE_LENGTH,
        "rehearsed": cb.REHEARSED,
        "stage_success": cb.STAGE_SUCCESS,
        "n_robots": cb.N_ROBOTS,
        "n_obstacles": cb.N_OBSTACLES,
        "target_speed": cb.TARGET_SPEED,
    }
    for short, key in names.items():
        row[f"train_{short}"] = _num(runners.get(key))
    learner = result.get("learners", {}).get(MODULE_ID, {})
    learner_keys = ("entropy", "policy_loss", "vf_loss", "vf_explained_var", "mean_kl_loss", "curr_kl_coeff")
    teacher_keys = ("teacher_loss", "teacher_agreement", "teacher_obstacle_agreement", "teacher_obstacle_rows")
    for key in (*learner_keys, *teacher_keys):
        row[f"learner_{key}"] = _num(learner.get(key))
    sim_eval = result.get(EVAL_KEY)
    if sim_eval:
        for short in ("success", "collision_free_success", "collision_rate", "mpr", "mel", "episode_length"):
            row[f"eval_{short}"] = _num(sim_eval.get(short))
        row["eval_episodes"] = int(sim_eval.get("episodes", 0))
        row["eval_s"] = sim_eval.get("time_s")
    curriculum = result.get(CURRICULUM_KEY)
    if curriculum:
        row.update({f"curriculum_{k}": curriculum[k] for k in ("stage", "updates_in_stage", "passed", "done")})
    evaluation = result.get("evaluation", {}).get("env_runners")
    if evaluation and rllib_eval_fresh and not sim_eval:
        for short in ("success", "collision_free_success", "collision_rate", "mpr", "mel", "episode_length"):
            row[f"eval_{short}"] = _num(evaluation.get(names[short]))
        row["eval_episodes"] = int(_num(evaluation.get("num_episodes", 0)) or 0)
    return row


def _agent_steps(value: Any) -> int | None:
    """Agent steps from RLlib's per-agent dict (or a plain number)."""
    if isinstance(value, dict):
        return int(sum(_num(v) or 0.0 for v in value.values()))
    x = _num(value)
    return None if x is None else int(x)


def sim_evaluate(
    algo: Any, env: EnvConfig, episodes: int, seed: int, iteration: int, explore: bool = False
) -> dict[str, Any]:
    """Evaluation of ``algo``'s current module on the batched simulator (greedy unless ``explore``), as
    eval_* figures.

    Returns:
        eval_success, eval_collision_free_success, eval_collision_rate, eval_mpr, eval_mel,
        eval_episode_length, eval_episodes and eval_explore (see
        :func:`~rllib_encircle.training.curriculum.evaluate_module`).
    """
    figures = evaluate_module(algo, MODULE_ID, env, episodes, seed, iteration, explore=explore)
    figures.pop("time_s")
    return {f"eval_{k}": v for k, v in figures.items()}


def format_row(row: dict[str, Any]) -> str:
    """One console line: iteration, env steps, success (eval if present, else train: with rehearsal, on the
    stage's own episodes, and the share of rehearsed ones), MPR, length, steps/s."""

    def pct(x: float | None) -> str:
        return "  -  " if x is None else f"{100 * x:5.1f}"

    def num(x: float | None, fmt: str) -> str:
        return "-" if x is None else format(x, fmt)

    stage = "" if row.get("curriculum_stage") is None else f"stage {row['curriculum_stage']:2d}  "
    if row.get("eval_success") is not None:
        success = f"eval S%={pct(row['eval_success'])} CF%={pct(row['eval_collision_free_success'])}"
        mpr, length = row["eval_mpr"], row["eval_episode_length"]
    elif row.get("train_rehearsed"):  # some episodes replayed earlier stages: success on the stage's own
        success = f"stage S%={pct(row.get('train_stage_success'))} rehearsed {pct(row['train_rehearsed'])}%"
        mpr, length = row["train_mpr"], row["train_episode_length"]
    else:
        success = f"train S%={pct(row['train_success'])} CF%={pct(row['train_collision_free_success'])}"
        mpr, length = row["train_mpr"], row["train_episode_length"]
    return stage + (
        f"iter {row['iteration']:4d}  steps {row['env_steps']:9d}  {success}  MPR {num(mpr, '7.3f')}  "
        f"len {num(length, '5.1f')}  {row['env_steps_per_s']:7.1f} steps/s  {row['time_s'] / 60:6.2f} min"
    )


def save_checkpoint(algo: Any, out_dir: Path, iteration: int, keep: int = KEEP_CHECKPOINTS) -> Path:
    """Save ``algo`` to ``out_dir/checkpoint_<iteration>`` without ever leaving a half-written newest one.

    The checkpoint is written to a temp dir and renamed into place; ``latest_checkpoint.txt`` is then
    replaced atomically, and only then are older checkpoints beyond ``keep`` removed. A run killed at
    any point leaves the previous checkpoint complete and named in ``latest_checkpoint.txt``.

    Returns:
        The checkpoint's path.
    """
    final = out_dir / f"{CHECKPOINT_PREFIX}{iteration:06d}"
    tmp = out_dir / f".tmp_{final.name}"
    shutil.rmtree(tmp, ignore_errors=True)
    algo.save_to_path(str(tmp.resolve()))
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    latest_tmp = out_dir / f".{LATEST}.tmp"
    latest_tmp.write_text(final.name + "\n", encoding="utf-8")
    os.replace(latest_tmp, out_dir / LATEST)
    older = sorted(p for p in out_dir.glob(f"{CHECKPOINT_PREFIX}*") if p.is_dir() and p != final)
    for stale in older[: max(len(older) - (keep - 1), 0)]:
        shutil.rmtree(stale, ignore_errors=True)
    return final


def restore_module_weights(algo: Any, checkpoint: str | Path) -> Path:
    """Load the shared module's weights from an algorithm checkpoint or a module dir into ``algo``.

    Only the weights are taken (no optimizer state, no env task): this is how a policy trained on one
    task continues on another (e.g. n = 2 -> n = 3), the task coming from ``algo``'s own config. Every
    env runner has the weights when this returns (:func:`~rllib_encircle.training.algorithm.load_module_weights`).

    Returns:
        The module dir that was loaded.
    """
    from rllib_encircle.policies.learned import find_module_dir
    from rllib_encircle.training.algorithm import load_module_weights

    module_dir = find_module_dir(checkpoint)
    load_module_weights(algo, str(module_dir.resolve()))
    return module_dir


def _stop_reason(row: dict[str, Any], stop: StopParams, elapsed_s: float) -> str | None:
    if row.get("curriculum_done"):
        return "success"
    if stop.env_steps is not None and row["env_steps"] >= stop.env_steps:
        return "env_steps"
    if stop.minutes is not None and elapsed_s >= 60.0 * stop.minutes:
        return "minutes"
    if stop.iterations is not None and row["iteration"] >= stop.iterations:
        return "iterations"
    return None


def train(
    cfg: TrainConfig,
    out_dir: str | Path,
    restore: str | Path | None = None,
    verbose: bool = True,
) -> TrainOutcome:
    """Train PPO with ``cfg`` until a stop criterion of ``cfg.stop`` holds; log and checkpoint to ``out_dir``.

    Ray is started (``ray.init``) if it is not running and shut down again at the end in that case.

    Args:
        cfg: the training configuration (task, network, PPO, runners, evaluation, stop criteria).
        out_dir: run directory (created); see the module docstring for its layout.
        restore: an algorithm checkpoint or module dir whose module weights start the run (the task is
            ``cfg.env``'s, not the checkpoint's).
        verbose: print one line per iteration.

    Returns:
        The final checkpoint, counts and stop reason.
    """
    import ray

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2) + "\n", encoding="utf-8")
    started_ray = not ray.is_initialized()
    if started_ray:
        ray.init(address="local", include_dashboard=False, log_to_driver=False)  # never a stray cluster
    algo = build_algo(cfg, out)
    try:
        if restore is not None:
            loaded = restore_module_weights(algo, restore)
            if verbose:
                print(f"restored module weights from {loaded}", flush=True)
        t0 = time.perf_counter()
        best, row, result, checkpoint, reason = math.nan, {}, {}, None, "iterations"
        with open(out / "results.jsonl", "a", encoding="utf-8") as log:
            while True:
                t_iter = time.perf_counter()
                result = algo.train()
                now = time.perf_counter()
                ev = cfg.evaluation
                due = ev.interval > 0 and int(result.get("training_iteration", 0)) % ev.interval == 0
                row = summarize(result, now - t_iter, now - t0, rllib_eval_fresh=due)
                if row.get("eval_success") is not None:
                    best = row["eval_success"] if math.isnan(best) else max(best, row["eval_success"])
                log.write(json.dumps(row) + "\n")
                log.flush()
                if verbose:
                    print(format_row(row), flush=True)
                stop = _stop_reason(row, cfg.stop, now - t0)
                interval = cfg.checkpoint_interval
                if stop is None and interval and row["iteration"] % interval == 0:
                    checkpoint = save_checkpoint(algo, out, row["iteration"])
                if stop is not None:
                    reason = stop
                    break
        checkpoint = save_checkpoint(algo, out, row["iteration"])
        minutes = (time.perf_counter() - t0) / 60.0
        final = None
        if cfg.evaluation.final_episodes:
            # the paper's final test: more episodes, a seed no periodic evaluation used
            env = cfg.stage_envs()[min(algo.curriculum_state.stage, len(cfg.stage_envs()) - 1)]
            final = sim_evaluate(
                algo, env, cfg.evaluation.final_episodes, cfg.seed, FINAL_TEST_ROUND, explore=cfg.evaluation.explore
            )
            final = {k.replace("eval_", "test_"): v for k, v in final.items()}
            (out / "final_test.json").write_text(json.dumps(final, indent=2) + "\n", encoding="utf-8")
            if verbose:
                print(
                    f"final test ({final['test_episodes']} episodes): S%={100 * final['test_success']:.1f} "
                    f"CF%={100 * final['test_collision_free_success']:.1f} MPR={final['test_mpr']:.3f} "
                    f"MEL={final['test_mel']}",
                    flush=True,
                )
        if verbose:
            print(
                f"stopped ({reason}) after {row['iteration']} iterations, {row['env_steps']} env steps, "
                f"{minutes:.2f} min; checkpoint {checkpoint}",
                flush=True,
            )
        return TrainOutcome(checkpoint, row["iteration"], row["env_steps"], minutes, reason, row, best, result, final)
    finally:
        algo.stop()
        if started_ray:
            ray.shutdown()


def build_algo(cfg: TrainConfig, trial_dir: str | Path | None = None) -> Any:
    """The PPO algorithm of ``cfg`` (Ray must be running); recorded episodes go to ``trial_dir/episodes``."""
    from rllib_encircle.training.config import build_ppo_config

    return build_ppo_config(cfg, trial_dir=trial_dir).build_algo()
