"""Reading the results of a curriculum training run (a Ray Tune trial directory): ``encircle results`` and
``encircle plot``.

It reads files only (the standard library; no Ray, nothing of ``rllib_encircle.training``), so a run can be
read on any machine the run folder is copied to. A trial directory holds ``result.json``: JSON lines, one
raw (nested) Tune result per training iteration, i.e. per PPO update ("UN" in the paper). Keys read here:

- ``training_iteration``, ``time_total_s``, ``env_runners`` → ``num_env_steps_sampled_lifetime``;
- ``curriculum`` → ``stage`` (0-based), ``stages``, ``n_robots``, ``n_obstacles``, ``target_speed``,
  ``updates_in_stage`` (counting this iteration), ``passed`` (this iteration's evaluation met the
  threshold: the next iteration is in the next stage), ``done``, ``threshold``;
- ``eval`` (only where a greedy evaluation ran) → ``success``, ``collision_free_success``,
  ``collision_rate``, ``mpr``, ``mel`` (may be null), ``episode_length``, ``episodes``;
- ``test`` (optional, on the last line or lines) → the final test; ``final_test.json`` beside
  ``result.json`` takes precedence when present.

Lines that are not valid JSON (a run killed mid-write leaves a truncated last line) are skipped with a
warning on stderr. A Tune restore after a failure re-runs iterations and appends them; the re-run
replaces the earlier lines from that iteration on.

Example (a two-iteration stage that passed at its second update):
    >>> rows = [
    ...     {"training_iteration": i, "time_total_s": 60.0 * i,
    ...      "env_runners": {"num_env_steps_sampled_lifetime": 4096 * i},
    ...      "curriculum": {"stage": 0, "stages": 1, "n_robots": 2, "n_obstacles": 2, "target_speed": 0.0,
    ...                     "updates_in_stage": i, "passed": i == 2, "done": i == 2, "threshold": 0.9},
    ...      **({"eval": {"success": 0.93, "collision_free_success": 0.9}} if i == 2 else {})}
    ...     for i in (1, 2)]
    >>> [(s.n_robots, s.updates, s.env_steps, s.success, s.success_source) for s in stage_summary(rows)]
    [(2, 2, 8192, 0.93, 'pass')]
"""

from __future__ import annotations

import json
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

RESULT_FILE = "result.json"
RECIPE_FILE = "recipe.json"
"""A recipe run's resolved recipe (``rllib_encircle.training.recipe_run``): its phases, in order."""
"""Ray Tune's JSON-lines result log inside a trial directory."""
FINAL_TEST_FILE = "final_test.json"
"""Optional final-test figures beside ``result.json``; preferred over a ``test`` entry in the log."""
TEST_KEYS = ("success", "collision_free_success", "collision_rate", "mpr", "mel", "episodes")
"""Figures of the final test, also accepted with a ``test_`` prefix (``encircle train``'s final_test.json)."""


class ResultsError(Exception):
    """A run directory or result file that cannot be read; the commands print it on one line and exit 2."""


@dataclass(frozen=True)
class EvalPoint:
    """One evaluation (greedy, or sampled under ``evaluation.explore``), at the end of a training iteration."""

    iteration: int
    """``training_iteration`` of the row (updates so far)."""
    env_steps: int
    """Env steps sampled so far (``env_runners/num_env_steps_sampled_lifetime``)."""
    stage: int
    """Curriculum stage the iteration trained in (0-based)."""
    success: float
    """Greedy success rate, in [0, 1]."""
    collision_free_success: float | None
    """Greedy success with no collision at any step, in [0, 1]; None when not logged."""
    threshold: float | None
    """The stage's pass threshold (on ``success``, or on the run's ``curriculum.metric``)."""
    passed: bool
    """Whether this evaluation passed the stage."""
    explore: bool = False
    """Whether its actions were sampled (runs before the key existed evaluated greedily)."""


@dataclass(frozen=True)
class StageRow:
    """One curriculum stage as it ran: its task, how long it took, and the success it ended on."""

    stage: int
    """0-based stage index."""
    n_robots: int
    """Team size n."""
    n_obstacles: int
    """Obstacle count m."""
    target_speed: float
    """Target speed v_T (0 for a stationary target)."""
    threshold: float | None
    """Evaluation figure (``metric``) needed to pass, in [0, 1]."""
    passed: bool
    """Whether an evaluation in this stage met the threshold."""
    success: float | None
    """Evaluation success at the pass, or at the stage's last evaluation if not passed; None if none ran."""
    collision_free_success: float | None
    """Collision-free success of that same evaluation."""
    success_source: str
    """Which evaluation ``success`` is: ``"pass"``, ``"last eval"`` (not passed; see ``budget_spent``) or
    ``"no eval"``."""
    success_iteration: int | None
    """``training_iteration`` of that evaluation."""
    updates: int
    """Updates (PPO iterations, the paper's UN) spent in the stage, the passing one included."""
    cumulative_updates: int
    """Updates from the start of the run to the end of this stage."""
    env_steps: int
    """Env steps sampled during the stage."""
    wall_s: float
    """Wall-clock seconds spent in the stage (``time_total_s`` difference)."""
    first_iteration: int
    """First ``training_iteration`` of the stage in the log."""
    last_iteration: int
    """Last ``training_iteration`` of the stage in the log."""
    start_env_steps: int
    """Lifetime env steps when the stage began."""
    end_env_steps: int
    """Lifetime env steps when the stage ended (or the log stops)."""
    after_pass: int = 0
    """Iterations logged in the stage after it passed, not counted above (the last stage, once done, when
    training went on)."""
    metric: str = "success"
    """The evaluation figure ``threshold`` applies to (``curriculum.metric``; runs before it: success)."""
    consecutive: int = 1
    """Evaluations in a row at the threshold that pass the stage (``curriculum.consecutive``)."""
    rehearsal: float = 0.0
    """Probability that a training episode of the stage replayed an earlier stage (``curriculum.rehearsal``)."""
    budget_spent: bool = False
    """The stage ended unpassed on its update budget (``curriculum.max_updates``) and the run moved on."""
    lr_drops: tuple[tuple[int, float], ...] = ()
    """(update in the stage, new rate) of each time a plateau lowered the learning rate
    (``curriculum.plateau_patience``); empty: the stage trained at ``ppo.lr`` throughout."""


def warn(message: str) -> None:
    """Print a warning on stderr (the commands' stdout carries only their result)."""
    print(f"warning: {message}", file=sys.stderr)


def find_trials(run_dir: str | Path) -> list[Path]:
    """The trial directories of a run, in name order.

    Args:
        run_dir: a trial directory (holds ``result.json``), a Tune experiment directory whose immediate
            subdirectories are trials, or a recipe run (``encircle train``: ``recipe.json`` and one experiment
            directory per phase).

    Returns:
        ``[run_dir]`` for a trial directory, else the subdirectories that hold ``result.json`` (of a recipe
        run: the trials of its phases, in the recipe's order).

    Raises:
        ResultsError: the directory does not exist or holds no trial.
    """
    path = Path(run_dir)
    if not path.is_dir():
        raise ResultsError(f"{path} is not a directory (expected a Tune trial or experiment directory)")
    if (path / RESULT_FILE).is_file():
        return [path]
    trials = sorted(p for p in path.iterdir() if p.is_dir() and (p / RESULT_FILE).is_file())
    if not trials and (path / RECIPE_FILE).is_file():
        try:
            phases = [str(phase["name"]) for phase in json.loads((path / RECIPE_FILE).read_text())["phases"]]
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise ResultsError(f"{path / RECIPE_FILE} is not readable ({err})") from None
        trials = [t for name in phases for t in sorted((path / name).glob("*/")) if (t / RESULT_FILE).is_file()]
    if not trials:
        raise ResultsError(f"no {RESULT_FILE} in {path} or its subdirectories (is it a Tune trial directory?)")
    return trials


def recipe_paper(run_dir: str | Path) -> str:
    """The paper table a recipe run's recipe stands beside (its ``recipe.json``'s ``paper``); "none" for another
    folder, or a recipe without one."""
    try:
        paper = json.loads((Path(run_dir) / RECIPE_FILE).read_text(encoding="utf-8")).get("paper")
    except (OSError, ValueError, AttributeError):
        return "none"
    return paper if isinstance(paper, str) else "none"


def load_trial(path: str | Path) -> list[dict[str, Any]]:
    """The parsed lines of a trial's ``result.json``, with re-run iterations resolved.

    Args:
        path: the trial directory or its ``result.json``.

    Returns:
        The result dicts in file order. Unparsable lines are skipped with a warning; when an iteration
        number repeats (Tune restored the trial and re-ran from a checkpoint), the earlier lines from that
        iteration on are dropped. Lines without ``curriculum`` (a final ``test`` on its own) are kept.

    Raises:
        ResultsError: the file is missing or holds no training iteration.
    """
    file = Path(path)
    if file.is_dir():
        file = file / RESULT_FILE
    if not file.is_file():
        raise ResultsError(f"{file} does not exist")
    rows: list[dict[str, Any]] = []
    last_iteration = -1  # of the last training-iteration line kept
    with file.open(encoding="utf-8") as handle:
        for number, line in enumerate(handle, start=1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError as err:
                warn(
                    f"{file}:{number}: skipping a line that is not valid JSON "
                    f"({err.msg}; a truncated write, or a copy still in progress?)"
                )
                continue
            if not isinstance(row, dict):
                warn(f"{file}:{number}: skipping a line that is not a JSON object")
                continue
            if "curriculum" in row and "training_iteration" in row:
                iteration = int(row["training_iteration"])
                if iteration <= last_iteration:
                    warn(f"{file}:{number}: iteration {iteration} again (trial restored?); keeping the re-run")
                    rows = [r for r in rows if "curriculum" not in r or int(r["training_iteration"]) < iteration]
                last_iteration = iteration
            rows.append(row)
    if not any("curriculum" in r for r in rows):
        raise ResultsError(
            f"{file} holds no training iteration with a 'curriculum' entry (empty or not a curriculum run)"
        )
    for r in rows:
        if "curriculum" in r and "training_iteration" not in r:
            raise ResultsError(f"{file}: a result line has 'curriculum' but no 'training_iteration'")
    return rows


def iteration_rows(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows that are training iterations (carry ``curriculum``), in order."""
    return [r for r in rows if "curriculum" in r]


def env_steps_of(row: dict[str, Any]) -> int:
    """Lifetime env steps sampled by the end of ``row``'s iteration (0 when not logged)."""
    return int((row.get("env_runners") or {}).get("num_env_steps_sampled_lifetime") or 0)


def eval_points(rows: Iterable[dict[str, Any]]) -> list[EvalPoint]:
    """The evaluations of a trial, in iteration order.

    Args:
        rows: result dicts as returned by :func:`load_trial`.

    Returns:
        One :class:`EvalPoint` per iteration whose ``eval`` has a ``success``.
    """
    points = []
    for r in iteration_rows(rows):
        ev = r.get("eval") or {}
        if ev.get("success") is None:
            continue
        cur = r["curriculum"]
        free = ev.get("collision_free_success")
        points.append(
            EvalPoint(
                iteration=int(r["training_iteration"]),
                env_steps=env_steps_of(r),
                stage=int(cur.get("stage", 0)),
                success=float(ev["success"]),
                collision_free_success=None if free is None else float(free),
                threshold=None if cur.get("threshold") is None else float(cur["threshold"]),
                passed=bool(cur.get("passed", False)),
                explore=bool(ev.get("explore", False)),
            )
        )
    return points


def _run_start(first: dict[str, Any]) -> tuple[int, float]:
    """Env steps and seconds before ``first``, the earliest iteration in the log."""
    if int(first["training_iteration"]) <= 1:
        return 0, 0.0
    sampled = (first.get("env_runners") or {}).get("num_env_steps_sampled")
    this_iter = first.get("time_this_iter_s")
    if sampled is not None and this_iter is not None:
        return env_steps_of(first) - int(sampled), float(first.get("time_total_s", 0.0)) - float(this_iter)
    warn(
        f"the log starts at iteration {first['training_iteration']}; the first stage's env steps and minutes "
        "count from the end of that iteration"
    )
    return env_steps_of(first), float(first.get("time_total_s", 0.0))


def stage_summary(rows: Iterable[dict[str, Any]]) -> list[StageRow]:
    """Per curriculum stage: task, updates, env steps, wall time and the success it passed (or stopped) at.

    Consecutive iterations with the same ``curriculum/stage`` form a stage; a passed stage ends at its
    passing iteration (iterations after it, logged only once the last stage is done, are counted in
    ``after_pass``). Env steps and seconds of a stage are the differences of the lifetime counters between
    the stage's end and the previous stage's end (for the first stage, the start of the run). UN is
    ``updates_in_stage`` at the stage's end (the count of its rows when absent).

    Args:
        rows: result dicts as returned by :func:`load_trial`.

    Returns:
        One :class:`StageRow` per stage, in order.
    """
    its = iteration_rows(rows)
    groups: list[list[dict[str, Any]]] = []
    for r in its:
        if groups and groups[-1][-1]["curriculum"].get("stage") == r["curriculum"].get("stage"):
            groups[-1].append(r)
        else:
            groups.append([r])
    if not its:
        return []
    start_steps, start_s = _run_start(its[0])
    out: list[StageRow] = []
    cumulative = 0
    for group in groups:
        evals = [r for r in group if (r.get("eval") or {}).get("success") is not None]
        passing = [r for r in evals if r["curriculum"].get("passed")]
        spent = [r for r in group if r["curriculum"].get("budget_spent")]
        # A passed stage ends at its passing update (the paper's UN); only the last stage can log more after it.
        ending = passing or spent  # a stage ends on a pass or on its budget, never both
        end = group.index(ending[0]) + 1 if ending else len(group)
        first, last = group[0], group[end - 1]
        cur = last["curriculum"]
        if passing:
            chosen, source = passing[0], "pass"
        elif evals:
            chosen, source = evals[-1], "last eval"
        else:
            chosen, source = None, "no eval"
        ev = (chosen or {}).get("eval") or {}
        updates = cur.get("updates_in_stage")
        updates = end if updates is None else int(updates)
        cumulative += updates
        end_steps, end_s = env_steps_of(last), float(last.get("time_total_s", 0.0))
        free = ev.get("collision_free_success")
        out.append(
            StageRow(
                stage=int(cur.get("stage", 0)),
                n_robots=int(cur.get("n_robots", 0)),
                n_obstacles=int(cur.get("n_obstacles", 0)),
                target_speed=float(cur.get("target_speed") or 0.0),
                threshold=None if cur.get("threshold") is None else float(cur["threshold"]),
                metric=str(cur.get("metric", "success")),
                consecutive=int(cur.get("consecutive", 1)),
                rehearsal=float(cur.get("rehearsal") or 0.0),
                passed=bool(passing),
                success=None if chosen is None else float(ev["success"]),
                collision_free_success=None if free is None else float(free),
                success_source=source,
                success_iteration=None if chosen is None else int(chosen["training_iteration"]),
                updates=updates,
                cumulative_updates=cumulative,
                env_steps=end_steps - start_steps,
                wall_s=end_s - start_s,
                first_iteration=int(first["training_iteration"]),
                last_iteration=int(last["training_iteration"]),
                start_env_steps=start_steps,
                end_env_steps=end_steps,
                after_pass=len(group) - end,
                budget_spent=bool(spent),
                lr_drops=tuple(
                    (int(r["curriculum"]["updates_in_stage"]), float(r["curriculum"]["lr"]))
                    for r in group[:end]
                    if r["curriculum"].get("lr_lowered")
                ),
            )
        )
        start_steps, start_s = end_steps, end_s
    return out


def _normalise_test(raw: dict[str, Any]) -> dict[str, Any]:
    """A test dict with plain keys: ``{"test": {...}}``, ``{...}`` or ``test_``-prefixed keys all map to ``{...}``."""
    if isinstance(raw.get("test"), dict):
        return dict(raw["test"])
    return {(k[len("test_") :] if k.startswith("test_") else k): v for k, v in raw.items()}


def final_test(trial_dir: str | Path, rows: Iterable[dict[str, Any]]) -> dict[str, Any] | None:
    """The trial's final test figures, or None when it has none.

    Args:
        trial_dir: the trial directory; its ``final_test.json`` is preferred when present and valid.
        rows: result dicts as returned by :func:`load_trial`; the last one with a ``test`` is used otherwise.

    Returns:
        ``{"success", "collision_free_success", "collision_rate", "mpr", "mel", "episodes", "n_robots",
        "n_obstacles", "target_speed"}`` (whichever the run logged).
    """
    file = Path(trial_dir) / FINAL_TEST_FILE
    if file.is_file():
        try:
            raw = json.loads(file.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            warn(f"{file}: not valid JSON ({err}); using the test in {RESULT_FILE} if any")
        else:
            if isinstance(raw, dict):
                test = _normalise_test(raw)
                if test.get("success") is not None:
                    return test
            warn(f"{file}: no test success in it; using the test in {RESULT_FILE} if any")
    tests = [r["test"] for r in rows if isinstance(r.get("test"), dict)]
    return dict(tests[-1]) if tests else None
