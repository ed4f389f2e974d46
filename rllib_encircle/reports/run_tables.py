"""A curriculum run's results as Markdown tables in the paper's format (``encircle results RUN_DIR``).

Per stage: n, m, v_T, the evaluation S% (greedy, or sampled under ``evaluation.explore``) at which the
stage passed (or its last evaluation when it did not pass; the "S% from" column says which), UN (updates
in the stage), env steps, wall minutes and cumulative UN. Then the final test: S%, collision-free S%, MPR,
MEL and collision % (a run that evaluates sampled actions also has a greedy row: the paper's rule, on the
same episodes). With a paper table (:data:`~rllib_encircle.reports.paper.PAPERS`), the paper's published
numbers stand beside ours: Tables I and II per stage (S% and UN) and their final test row, with the ratio of
total env steps, ours over the paper's (the paper samples 4096 env steps per update); Table III, which has no
curriculum, its cell for the task of the run's final test.

It reads the run's files only (:mod:`~rllib_encircle.reports.run_log`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rllib_encircle.reports.paper import (
    PAPER_ENV_STEPS_PER_UPDATE,
    PAPER_STAGES,
    PAPER_TEST_EPISODES,
    PAPER_TESTS,
    TABLE_III_SPEED,
    TITLES,
    paper_cell,
    paper_stage,
)
from rllib_encircle.reports.run_log import (
    ResultsError,
    StageRow,
    eval_points,
    final_test,
    find_trials,
    load_trial,
    stage_summary,
    warn,
)

NO_PAPER = "none"
"""``paper`` for a report without the paper's figures."""


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f}"


def _num(x: float | None, fmt: str) -> str:
    return "–" if x is None else format(x, fmt)


def stage_table(stages: list[StageRow], paper: str = NO_PAPER) -> str:
    """The per-stage Markdown table.

    Args:
        stages: from :func:`~rllib_encircle.reports.run_log.stage_summary`.
        paper: ``"table1"`` or ``"table2"``: whose published stages to put beside ours; ``"table3"`` or
            ``"none"``: none (Table III has no curriculum).

    Returns:
        A Markdown table, one row per stage.
    """
    staged = paper in PAPER_STAGES
    head = ["stage", "n", "m", "v_T", "CF S%", "S%", "S% from", "UN", "env steps", "minutes", "cumulative UN"]
    if staged:
        head += ["paper S%", "paper UN", "paper env steps"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for s in stages:
        unpassed = f"budget of {s.updates} updates spent, not passed" if s.budget_spent else "not passed"
        if s.success_source == "pass":
            source = f"pass @ {s.success_iteration}"
        elif s.success_source == "last eval":
            source = f"last eval @ {s.success_iteration} ({unpassed})"
        else:
            source = f"no eval ({unpassed})"
        cells = [
            str(s.stage),
            str(s.n_robots),
            str(s.n_obstacles),
            f"{s.target_speed:.1f}",
            _pct(s.collision_free_success),
            _pct(s.success),
            source,
            f"{s.updates:,}",
            f"{s.env_steps:,}",
            f"{s.wall_s / 60:.1f}",
            f"{s.cumulative_updates:,}",
        ]
        if staged:
            p = paper_stage(paper, s.n_robots, s.target_speed)
            cells += (
                ["–", "–", "–"]
                if p is None
                else [f"{p.success_pct:.0f}", f"{p.updates:,}", f"{p.updates * PAPER_ENV_STEPS_PER_UPDATE:,}"]
            )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _test_cells(figures: dict[str, Any]) -> list[str]:
    """Collision-free S%, S%, MPR, MEL and collision % of one test, as table cells."""
    return [
        _pct(figures.get("collision_free_success")),
        _pct(figures.get("success")),
        _num(figures.get("mpr"), ".3f"),
        _num(figures.get("mel"), ".2f"),
        _pct(figures.get("collision_rate")),
    ]


def _test_task(test: dict[str, Any] | None, stages: list[StageRow]) -> tuple[Any, Any, Any]:
    """(n, m, v_T) of the final test: its own, else the last stage's (None where neither says)."""
    last = stages[-1] if stages else None
    test = test or {}
    return (
        test.get("n_robots", last.n_robots if last else None),
        test.get("n_obstacles", last.n_obstacles if last else None),
        test.get("target_speed", last.target_speed if last else None),
    )


def _paper_test_cells(paper: str, n: Any, m: Any) -> list[str] | None:
    """The paper's row of the final-test table (without UN's cell for Table III), or None for ``"none"``."""
    if paper in PAPER_TESTS:
        p = PAPER_TESTS[paper]
        return [
            f"paper ({TITLES[paper]})",
            str(p.n_robots),
            str(p.n_obstacles),
            f"{p.target_speed:.1f}",
            str(PAPER_TEST_EPISODES),
            "–",  # the paper reports no collision-free figure
            f"{p.success_pct:.1f}",
            f"{p.mpr:.3f}",
            f"{p.mel:.2f}",
            "–",
            f"{p.total_updates:,}",
        ]
    if paper == "table3":  # one policy tested without a curriculum: its cell for our test's n and m
        cell = None if n is None or m is None else paper_cell(paper, int(n), int(m), TABLE_III_SPEED)
        return [
            f"paper ({TITLES[paper]}, trained n = 5, m = 2)",
            "–" if n is None else str(n),
            "–" if m is None else str(m),
            f"{TABLE_III_SPEED:.1f}",
            str(PAPER_TEST_EPISODES),
            "–",
            "–" if cell is None else f"{cell:.1f}",
            *["–"] * 4,
        ]
    return None


def final_test_table(test: dict[str, Any] | None, stages: list[StageRow], paper: str = NO_PAPER) -> str:
    """The final-test Markdown table: our row, and the paper's under it when ``paper`` is not ``"none"``.

    Args:
        test: from :func:`~rllib_encircle.reports.run_log.final_test` (None: the run has no final test yet).
        stages: the run's stages (for the total UN and, when the test omits them, n, m and v_T).
        paper: a name in :data:`~rllib_encircle.reports.paper.PAPERS`, or ``"none"``. Table III's row is
            its cell for the n and m of our test (at its v_T = 0.4; a dash where it has none).

    Returns:
        A Markdown table.
    """
    head = ["", "n", "m", "v_T", "episodes", "collision-free S%", "S%", "MPR", "MEL", "collision %", "UN"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    total_un = f"{stages[-1].cumulative_updates:,}" if stages else "–"
    n, m, v = _test_task(test, stages)
    if test is None:
        lines.append("| ours | " + " | ".join(["–"] * (len(head) - 2)) + f" | {total_un} |")
    else:
        task = [
            "–" if n is None else str(n),
            "–" if m is None else str(m),
            _num(None if v is None else float(v), ".1f"),
            "–" if test.get("episodes") is None else str(test["episodes"]),
        ]
        greedy = test.get("greedy")
        rows: list[tuple[str, dict[str, Any]]] = [("ours", test)]
        both = bool(test.get("explore")) and isinstance(greedy, dict)
        if both and isinstance(greedy, dict):  # sampled evaluation: the greedy row is the paper's rule
            rows = [("ours, sampled", test), ("ours, greedy", greedy)]
        best = test.get("best_module")
        if isinstance(best, dict):  # curriculum.keep_best: the last stage's best-evaluated module, same episodes
            label = f"ours, the stage's best-evaluated module (its update {best.get('updates', '?')})"
            rows.append((label + (", sampled" if both else ""), best))
        for label, figures in rows:
            lines.append("| " + " | ".join([label, *task, *_test_cells(figures), total_un]) + " |")
    theirs = _paper_test_cells(paper, n, m)
    if theirs is not None:
        lines.append("| " + " | ".join(theirs) + " |")
    return "\n".join(lines)


def env_steps_ratio(stages: list[StageRow], paper: str) -> str:
    """One or two lines: our total env steps over the paper's (UN × 4096), also over the stages both have."""
    ours = sum(s.env_steps for s in stages)
    theirs = PAPER_TESTS[paper].total_updates * PAPER_ENV_STEPS_PER_UPDATE
    text = f"Env steps, ours / paper's whole curriculum: {ours:,} / {theirs:,} = {ours / theirs:.3g}"
    pairs = [(s, paper_stage(paper, s.n_robots, s.target_speed)) for s in stages]
    matched = [(s, p) for s, p in pairs if p is not None]
    if matched and len(matched) < len(PAPER_STAGES[paper]):
        ours_m = sum(s.env_steps for s, _ in matched)
        theirs_m = sum(p.updates for _, p in matched) * PAPER_ENV_STEPS_PER_UPDATE
        ratio = "–" if theirs_m == 0 else f"{ours_m / theirs_m:.3g}"
        text += (
            f"\nEnv steps, ours / paper's over the {len(matched)} stages both ran: {ours_m:,} / {theirs_m:,} = {ratio}"
        )
    return text


def trial_report(trial_dir: Path, paper: str = NO_PAPER) -> str:
    """The Markdown report of one trial: a heading, the stage table, the test table (and the env-step ratio)."""
    rows = load_trial(trial_dir)
    stages = stage_summary(rows)
    test = final_test(trial_dir, rows)
    done = bool(rows and any(r.get("curriculum", {}).get("done") for r in rows))
    total = next((r["curriculum"].get("stages") for r in reversed(rows) if "curriculum" in r), None)
    status = "done" if done else "not done"
    spent = sum(s.budget_spent for s in stages)
    if spent:
        status += f"; {spent} of them ended unpassed on their update budget, `curriculum.max_updates`"
    extra = sum(s.after_pass for s in stages)
    if extra:
        status += f"; {extra} more iteration{'s' if extra > 1 else ''} logged after the last pass, not counted"
    sampled = any(p.explore for p in eval_points(rows))
    rule = ""
    if stages and (stages[0].metric != "success" or stages[0].consecutive > 1):
        s0 = stages[0]
        rule = f" A stage passes at {_pct(s0.threshold)} % {s0.metric.replace('_', ' ')}" + (
            f" in {s0.consecutive} evaluations in a row." if s0.consecutive > 1 else "."
        )
    if stages and stages[0].stage > 0:
        rule += f" The run started at stage {stages[0].stage} (from another run's weights, `--start-stage`)."
    rehearsal = max((s.rehearsal for s in stages), default=0.0)
    if rehearsal > 0:
        rule += (
            f" A training episode replayed an earlier stage's task with probability {_pct(rehearsal)} %"
            " (`curriculum.rehearsal`); evaluations ran the current stage."
        )
    lowered = [
        f"stage {s.stage} (n = {s.n_robots}) at update{'s' if len(s.lr_drops) > 1 else ''} "
        + ", ".join(f"{u} (to {lr:.1e})" for u, lr in s.lr_drops)
        for s in stages
        if s.lr_drops
    ]
    if lowered:
        rule += f" A plateau lowered the learning rate (`curriculum.plateau_patience`) in {'; '.join(lowered)}."
    parts = [
        f"## {trial_dir.parent.name}/{trial_dir.name}",
        "",
        f"Curriculum: {len(stages)} of {total if total is not None else '?'} stages run ({status}); "
        f"stage S% from {'sampled' if sampled else 'greedy'} evaluation.{rule}",
        "",
        stage_table(stages, paper),
        "",
        "Final test" + ("" if test is not None else " (none in this trial yet)") + ":",
        "",
        final_test_table(test, stages, paper),
    ]
    if paper in PAPER_TESTS:
        parts += ["", env_steps_ratio(stages, paper)]
    return "\n".join(parts)


def run_report(run_dir: str | Path, paper: str = NO_PAPER) -> str:
    """The Markdown report of every trial of a run: :func:`trial_report` of each, a blank line apart.

    Args:
        run_dir: a Tune trial directory (holds ``result.json``) or an experiment directory of trials.
        paper: a name in :data:`~rllib_encircle.reports.paper.PAPERS`, or ``"none"``.

    Raises:
        ResultsError: nothing to read (no such folder, no trial, or no trial with results); a trial that
            does not read among several is skipped with a warning on stderr.
    """
    trials = find_trials(run_dir)
    reports = []
    for trial in trials:
        try:
            reports.append(trial_report(trial, paper))
        except ResultsError as err:
            if len(trials) == 1:
                raise
            warn(f"skipping trial {trial.name}: {err}")
    if not reports:
        raise ResultsError(f"no trial in {run_dir} has results to show")
    return "\n\n".join(reports)
