"""One training update as figures and as a console line (collision-free success first).

:func:`summarize` flattens an RLlib result (Tune's ``result.json`` line) into the figures a run reports;
:func:`format_row` is the console line ``encircle train`` prints per update.
"""

from __future__ import annotations

import math
from typing import Any

from rllib_encircle.training import callbacks as cb
from rllib_encircle.training.config import MODULE_ID
from rllib_encircle.training.curriculum import CURRICULUM_KEY, EVAL_KEY

FINAL_TEST_ROUND = 99_991  # the final test's seed is that of a round no run reaches: new layouts


def _num(value: Any) -> float | None:
    """A finite float, or None."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def summarize(result: dict[str, Any], iteration_s: float, elapsed_s: float) -> dict[str, Any]:
    """The key figures of one ``algo.train()`` result, JSON-safe (missing figures are None).

    Args:
        result: the result dict of ``algo.train()``.
        iteration_s: wall-clock seconds of this iteration.
        elapsed_s: wall-clock seconds since training started.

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
    learner_keys = ("entropy", "policy_loss", "vf_loss", "vf_explained_var")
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
    return row


def _agent_steps(value: Any) -> int | None:
    """Agent steps from RLlib's per-agent dict (or a plain number)."""
    if isinstance(value, dict):
        return int(sum(_num(v) or 0.0 for v in value.values()))
    x = _num(value)
    return None if x is None else int(x)


def format_row(row: dict[str, Any]) -> str:
    """One console line: iteration, env steps, success (eval if present, else train: with rehearsal, on the
    stage's own episodes, and the share of rehearsed ones), MPR, length, steps/s."""

    def pct(x: float | None) -> str:
        return "  -  " if x is None else f"{100 * x:5.1f}"

    def num(x: float | None, fmt: str) -> str:
        return "-" if x is None else format(x, fmt)

    stage = "" if row.get("curriculum_stage") is None else f"stage {row['curriculum_stage']:2d}  "
    if row.get("eval_success") is not None:
        success = f"eval CF%={pct(row['eval_collision_free_success'])} S%={pct(row['eval_success'])}"
        mpr, length = row["eval_mpr"], row["eval_episode_length"]
    elif row.get("train_rehearsed"):  # some episodes replayed earlier stages: success on the stage's own
        success = f"stage S%={pct(row.get('train_stage_success'))} rehearsed {pct(row['train_rehearsed'])}%"
        mpr, length = row["train_mpr"], row["train_episode_length"]
    else:
        success = f"train CF%={pct(row['train_collision_free_success'])} S%={pct(row['train_success'])}"
        mpr, length = row["train_mpr"], row["train_episode_length"]
    return stage + (
        f"iter {row['iteration']:4d}  steps {row['env_steps']:9d}  {success}  MPR {num(mpr, '7.3f')}  "
        f"len {num(length, '5.1f')}  {row['env_steps_per_s']:7.1f} steps/s  {row['time_s'] / 60:6.2f} min"
    )
