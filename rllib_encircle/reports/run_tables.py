"""Print a curriculum run's results as Markdown tables in the paper's format (Tables I and II).

Per stage: n, m, v_T, the evaluation S% (greedy, or sampled under ``evaluation.explore``) at which the
stage passed (or its last evaluation when it did not pass; the "S% from" column says which), UN (updates
in the stage), env steps, wall minutes and cumulative UN. Then the final test: S%, collision-free S%, MPR,
MEL and collision % (a run that evaluates sampled actions also has a greedy row: the paper's rule, on the
same episodes). With ``--paper``, the paper's published numbers stand beside ours (S% and UN per stage,
the final test row) and the ratio of total env steps, ours over the paper's (the paper samples 4096 env
steps per update), is printed.

RUN_DIR is a Tune trial directory (holds ``result.json``) or an experiment directory of trials; each
trial gets its own section. Exit status 2, with a one-line message, when there is nothing to read.

Examples:
    python tools/results_table.py ~/ray_results/curriculum/PPO_encircle_0_abc
    python tools/results_table.py ~/ray_results/curriculum --paper stationary
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

if str(Path(__file__).resolve().parent) not in sys.path:  # tools/ is not a package; also when loaded by path
    sys.path.insert(0, str(Path(__file__).resolve().parent))

from curriculum_results import (  # noqa: E402
    ResultsError,
    StageRow,
    eval_points,
    final_test,
    find_trials,
    load_trial,
    stage_summary,
)

PAPER_ENV_STEPS_PER_UPDATE = 4096
"""The paper samples 128 steps × 32 envs per PPO update (Sec. IV-B)."""


@dataclass(frozen=True)
class PaperStage:
    """One curriculum stage as the paper reports it."""

    n_robots: int
    target_speed: float
    success_pct: float
    """S% at which the paper's stage ended (evaluations every 50 updates)."""
    updates: int
    """UN in the stage; 0 means the first evaluation of the stage already passed."""


@dataclass(frozen=True)
class PaperTest:
    """The paper's final 500-episode test after the curriculum."""

    n_robots: int
    n_obstacles: int
    target_speed: float
    success_pct: float
    mpr: float
    mel: float
    total_updates: int
    """UN over the whole curriculum (the sum of the stages' UN)."""


# THE PAPER'S PUBLISHED NUMBERS, not ours: seed-paper.txt (shared/docs/), Table I "Curriculum learning and
# test for a stationary target encirclement" and Table II "... for a moving target encirclement". The
# per-stage UN sum to the totals in shared/docs/paper.md (11,900 and 13,900). Table II has an empty
# v_T = 0.0 row: its 13,900 updates start from v_T = 0.2, so a stationary stage gets no Table II figures.
PAPER_STAGES: dict[str, tuple[PaperStage, ...]] = {
    "stationary": tuple(
        PaperStage(n, 0.0, s, un)
        for n, s, un in [
            (2, 97, 400),
            (3, 96, 900),
            (4, 93, 150),
            (5, 93, 1750),
            (6, 91, 150),
            (7, 91, 950),
            (8, 92, 7600),
        ]
    ),
    "moving": tuple(
        PaperStage(n, v, s, un)
        for v, row in [
            (0.2, [(2, 100, 50), (3, 100, 50), (4, 99, 50), (5, 98, 0), (6, 93, 0), (7, 93, 50), (8, 97, 200)]),
            (0.4, [(2, 100, 50), (3, 96, 50), (4, 96, 50), (5, 94, 50), (6, 94, 100), (7, 91, 50), (8, 97, 600)]),
            (0.6, [(2, 99, 50), (3, 97, 100), (4, 95, 50), (5, 96, 50), (6, 93, 50), (7, 96, 50), (8, 100, 12200)]),
        ]
        for n, s, un in row
    ),
}
"""The paper's per-stage S% and UN: Table I (stationary, by n) and Table II (moving, by v_T and n)."""
PAPER_TESTS: dict[str, PaperTest] = {
    "stationary": PaperTest(8, 2, 0.0, 95.4, -0.223, 16.88, 11_900),
    "moving": PaperTest(8, 2, 0.6, 99.4, -0.244, 27.28, 13_900),
}
"""The paper's final test rows: Table I (n = 8, stationary) and Table II (n = 8, v_T = 0.6)."""


def paper_stage(paper: str, n_robots: int, target_speed: float) -> PaperStage | None:
    """The paper's stage for team size n and target speed v_T in table ``paper``, or None if it has none."""
    for p in PAPER_STAGES.get(paper, ()):
        if p.n_robots == n_robots and abs(p.target_speed - target_speed) < 1e-6:
            return p
    return None


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f}"


def _num(x: float | None, fmt: str) -> str:
    return "–" if x is None else format(x, fmt)


def stage_table(stages: list[StageRow], paper: str = "none") -> str:
    """The per-stage Markdown table.

    Args:
        stages: from :func:`curriculum_results.stage_summary`.
        paper: ``"stationary"``, ``"moving"`` or ``"none"``: whose published stages to put beside ours.

    Returns:
        A Markdown table, one row per stage.
    """
    head = ["stage", "n", "m", "v_T", "S%", "S% from", "UN", "env steps", "minutes", "cumulative UN"]
    if paper != "none":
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
            _pct(s.success),
            source,
            f"{s.updates:,}",
            f"{s.env_steps:,}",
            f"{s.wall_s / 60:.1f}",
            f"{s.cumulative_updates:,}",
        ]
        if paper != "none":
            p = paper_stage(paper, s.n_robots, s.target_speed)
            cells += (
                ["–", "–", "–"]
                if p is None
                else [f"{p.success_pct:.0f}", f"{p.updates:,}", f"{p.updates * PAPER_ENV_STEPS_PER_UPDATE:,}"]
            )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _test_cells(figures: dict[str, Any]) -> list[str]:
    """S%, collision-free S%, MPR, MEL and collision % of one test, as table cells."""
    return [
        _pct(figures.get("success")),
        _pct(figures.get("collision_free_success")),
        _num(figures.get("mpr"), ".3f"),
        _num(figures.get("mel"), ".2f"),
        _pct(figures.get("collision_rate")),
    ]


def final_test_table(test: dict[str, Any] | None, stages: list[StageRow], paper: str = "none") -> str:
    """The final-test Markdown table: our row, and the paper's under it when ``paper`` is not ``"none"``.

    Args:
        test: from :func:`curriculum_results.final_test` (None: the run has no final test yet).
        stages: the run's stages (for the total UN and, when the test omits them, n, m and v_T).
        paper: ``"stationary"``, ``"moving"`` or ``"none"``.

    Returns:
        A Markdown table.
    """
    head = ["", "n", "m", "v_T", "episodes", "S%", "collision-free S%", "MPR", "MEL", "collision %", "UN"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    total_un = f"{stages[-1].cumulative_updates:,}" if stages else "–"
    if test is None:
        lines.append("| ours | " + " | ".join(["–"] * (len(head) - 2)) + f" | {total_un} |")
    else:
        last = stages[-1] if stages else None
        n = test.get("n_robots", last.n_robots if last else None)
        m = test.get("n_obstacles", last.n_obstacles if last else None)
        v = test.get("target_speed", last.target_speed if last else None)
        task = [
            "–" if n is None else str(n),
            "–" if m is None else str(m),
            _num(None if v is None else float(v), ".1f"),
            "–" if test.get("episodes") is None else str(test["episodes"]),
        ]
        greedy = test.get("greedy")
        both = bool(test.get("explore")) and isinstance(greedy, dict)
        rows = [("ours, sampled", test), ("ours, greedy", greedy)] if both else [("ours", test)]
        best = test.get("best_module")
        if isinstance(best, dict):  # curriculum.keep_best: the last stage's best-evaluated module, same episodes
            label = f"ours, the stage's best-evaluated module (its update {best.get('updates', '?')})"
            rows.append((label + (", sampled" if both else ""), best))
        for label, figures in rows:
            lines.append("| " + " | ".join([label, *task, *_test_cells(figures), total_un]) + " |")
    if paper != "none":
        p = PAPER_TESTS[paper]
        cells = [
            f"paper (Table {'I' if paper == 'stationary' else 'II'})",
            str(p.n_robots),
            str(p.n_obstacles),
            f"{p.target_speed:.1f}",
            "500",
            f"{p.success_pct:.1f}",
            "–",
            f"{p.mpr:.3f}",
            f"{p.mel:.2f}",
            "–",
            f"{p.total_updates:,}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def env_steps_ratio(stages: list[StageRow], paper: str) -> str:
    """One or two lines: our total env steps over the paper's (UN × 4096), also over the stages both have."""
    ours = sum(s.env_steps for s in stages)
    theirs = PAPER_TESTS[paper].total_updates * PAPER_ENV_STEPS_PER_UPDATE
    text = f"Env steps, ours / paper's whole curriculum: {ours:,} / {theirs:,} = {ours / theirs:.3g}"
    matched = [(s, paper_stage(paper, s.n_robots, s.target_speed)) for s in stages]
    matched = [(s, p) for s, p in matched if p is not None]
    if matched and len(matched) < len(PAPER_STAGES[paper]):
        ours_m = sum(s.env_steps for s, _ in matched)
        theirs_m = sum(p.updates for _, p in matched) * PAPER_ENV_STEPS_PER_UPDATE
        ratio = "–" if theirs_m == 0 else f"{ours_m / theirs_m:.3g}"
        text += (
            f"\nEnv steps, ours / paper's over the {len(matched)} stages both ran: {ours_m:,} / {theirs_m:,} = {ratio}"
        )
    return text


def trial_report(trial_dir: Path, paper: str = "none") -> str:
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
        f"## {trial_dir.name}",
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
    if paper != "none":
        parts += ["", env_steps_ratio(stages, paper)]
    return "\n".join(parts)


def main(argv: list[str] | None = None) -> int:
    """Command line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="results_table.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("run_dir", metavar="RUN_DIR", type=Path, help="Tune trial directory or experiment directory")
    parser.add_argument(
        "--paper",
        choices=("stationary", "moving", "none"),
        default="none",
        help="put the paper's Table I (stationary) or Table II (moving) numbers beside ours (default %(default)s)",
    )
    args = parser.parse_args(argv)
    try:
        trials = find_trials(args.run_dir)
        reports = []
        for trial in trials:
            try:
                reports.append(trial_report(trial, args.paper))
            except ResultsError as err:
                if len(trials) == 1:
                    raise
                print(f"warning: skipping trial {trial.name}: {err}", file=sys.stderr)
        if not reports:
            raise ResultsError(f"no trial in {args.run_dir} has results to show")
    except ResultsError as err:
        print(f"results_table.py: error: {err}", file=sys.stderr)
        return 2
    print("\n\n".join(reports))
    return 0


if __name__ == "__main__":
    sys.exit(main())
