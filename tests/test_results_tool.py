"""``encircle results RUN_DIR`` and ``encircle plot RUN_DIR`` on a hand-built curriculum ``result.json``."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib.image
import numpy as np
import pytest

from rllib_encircle.cli import main
from rllib_encircle.reports import paper, run_log, run_tables

ROOT = Path(__file__).resolve().parents[1]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class Done:
    """What one in-process ``encircle`` command gave: its exit status and output."""

    returncode: int
    stdout: str
    stderr: str


def run_cli(capsys: pytest.CaptureFixture[str], *args: str | Path) -> Done:
    """``encircle ARGS`` in this process: the exit status (usage errors included) and the captured output."""
    capsys.readouterr()
    try:
        code = main([str(a) for a in args])
    except SystemExit as stop:
        code = stop.code if isinstance(stop.code, int) else 1
    out, err = capsys.readouterr()
    return Done(code, out, err)


# The hand-built run: 15 iterations, greedy evaluation every 2 iterations, threshold 90 %.
# stage 0 (n=2): iterations 1-4,   evals 0.50 @ 2, 0.92 @ 4 -> passes at iteration 4
# stage 1 (n=3): iterations 5-10,  evals 0.60 @ 6, 0.85 @ 8, 0.95 @ 10 -> passes at iteration 10
# stage 2 (n=4): iterations 11-15, evals 0.70 @ 12, 0.88 @ 14 -> not passed, stopped at 15
# Iteration i samples 4096 + 8 i env steps and takes 30 s.
STAGE_ITERATIONS = {0: range(1, 5), 1: range(5, 11), 2: range(11, 16)}
EVALS = {2: 0.50, 4: 0.92, 6: 0.60, 8: 0.85, 10: 0.95, 12: 0.70, 14: 0.88}
TEST = {
    "success": 0.874,
    "collision_free_success": 0.8,
    "collision_rate": 0.15,
    "mpr": -0.3125,
    "mel": 18.5,
    "episodes": 500,
    "n_robots": 4,
    "n_obstacles": 2,
    "target_speed": 0.0,
}
# Expected, by hand: env steps 4*4096 + 8*(1+2+3+4) = 16,464; 6*4096 + 8*(5+...+10) = 24,936;
# 5*4096 + 8*(11+...+15) = 21,000. Minutes 4*0.5, 6*0.5, 5*0.5.
EXPECTED_UN = [4, 6, 5]
EXPECTED_ENV_STEPS = [16_464, 24_936, 21_000]
EXPECTED_MINUTES = [2.0, 3.0, 2.5]


def result_rows(n0: int = 2) -> list[dict[str, Any]]:
    """The iterations of the hand-built run, as Tune writes them (nested), the last with the final test."""
    rows = []
    lifetime = 0
    for stage, iterations in STAGE_ITERATIONS.items():
        for k, i in enumerate(iterations, start=1):
            lifetime += 4096 + 8 * i
            success = EVALS.get(i)
            passed = success is not None and success >= 0.9
            row: dict[str, Any] = {
                "training_iteration": i,
                "time_total_s": 30.0 * i,
                "time_this_iter_s": 30.0,
                "done": False,
                "env_runners": {"num_env_steps_sampled_lifetime": lifetime, "episode_return_mean": -10.0},
                "curriculum": {
                    "stage": stage,
                    "stages": 3,
                    "n_robots": n0 + stage,
                    "n_obstacles": 2,
                    "target_speed": 0.0,
                    "updates_in_stage": k,
                    "passed": passed,
                    "done": False,
                    "threshold": 0.9,
                },
            }
            if success is not None:
                row["eval"] = {
                    "success": success,
                    "collision_free_success": success - 0.05,
                    "collision_rate": 0.1,
                    "mpr": -0.4,
                    "mel": None if success < 0.6 else 20.0,
                    "episode_length": 30.0,
                    "episodes": 100,
                }
            rows.append(row)
    rows[-1]["test"] = TEST
    return rows


def write_trial(folder: Path, truncated: bool = False, n0: int = 2) -> Path:
    """A trial directory holding the hand-built ``result.json`` (optionally with a half-written last line)."""
    folder.mkdir(parents=True, exist_ok=True)
    text = "".join(json.dumps(r) + "\n" for r in result_rows(n0))
    if truncated:
        text += json.dumps({**result_rows(n0)[-1], "training_iteration": 16})[:70]  # killed mid-write
    (folder / "result.json").write_text(text)
    return folder


def table_rows(markdown: str) -> list[list[str]]:
    """The body rows of the first Markdown table in ``markdown``, as lists of cells."""
    lines = [ln for ln in markdown.splitlines() if ln.startswith("|")]
    return [[c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:] if not ln.startswith("| ---")]


def test_stage_summary_numbers(tmp_path: Path) -> None:
    rows = run_log.load_trial(write_trial(tmp_path / "trial"))
    stages = run_log.stage_summary(rows)
    assert [s.n_robots for s in stages] == [2, 3, 4]
    assert [s.updates for s in stages] == EXPECTED_UN, "UN per stage"
    assert [s.cumulative_updates for s in stages] == [4, 10, 15]
    assert [s.env_steps for s in stages] == EXPECTED_ENV_STEPS, "env steps per stage"
    assert [s.wall_s / 60 for s in stages] == EXPECTED_MINUTES
    assert [s.passed for s in stages] == [True, True, False]
    assert [s.success for s in stages] == [0.92, 0.95, 0.88], "S% at the pass, else at the last evaluation"
    assert [s.success_source for s in stages] == ["pass", "pass", "last eval"]
    assert [s.success_iteration for s in stages] == [4, 10, 14]
    assert [(s.first_iteration, s.last_iteration) for s in stages] == [(1, 4), (5, 10), (11, 15)]
    points = run_log.eval_points(rows)
    assert [p.iteration for p in points] == sorted(EVALS)
    assert [p.passed for p in points] == [False, True, False, False, True, False, False]
    assert run_log.final_test(tmp_path / "trial", rows) == TEST


def test_final_test_json_is_preferred_and_rerun_iterations_replace(tmp_path: Path) -> None:
    trial = write_trial(tmp_path / "trial")
    (trial / "final_test.json").write_text(json.dumps({"test": {**TEST, "success": 0.5}}))
    rows = run_log.load_trial(trial)
    assert run_log.final_test(trial, rows)["success"] == 0.5
    # ``encircle train``'s flat form, test_-prefixed keys
    (trial / "final_test.json").write_text(json.dumps({"test_success": 0.25, "test_mpr": -0.5}))
    assert run_log.final_test(trial, rows) == {"success": 0.25, "mpr": -0.5}
    # A Tune restore re-runs iterations 14 and 15 after a checkpoint at 13 and appends them.
    lines = result_rows()
    rerun = [{**r, "eval": {**r["eval"], "success": 0.89}} if "eval" in r else r for r in lines[13:]]
    (trial / "result.json").write_text("".join(json.dumps(r) + "\n" for r in lines + rerun))
    stages = run_log.stage_summary(run_log.load_trial(trial))
    assert [s.updates for s in stages] == EXPECTED_UN and [s.env_steps for s in stages] == EXPECTED_ENV_STEPS
    assert stages[-1].success == 0.89


def test_a_stage_ends_at_its_pass_when_training_goes_on(tmp_path: Path) -> None:
    rows = result_rows()
    rows[13]["eval"]["success"] = 0.93  # iteration 14: the last stage passes, the curriculum is done
    rows[13]["curriculum"].update(passed=True, done=True)
    for r in rows[14:]:
        r["curriculum"]["done"] = True
    more = json.loads(json.dumps(rows[-1]))
    more.update(training_iteration=16, time_total_s=480.0)
    more["env_runners"]["num_env_steps_sampled_lifetime"] += 4096 + 8 * 16
    more["curriculum"]["updates_in_stage"] = 6
    (tmp_path / "result.json").write_text("".join(json.dumps(r) + "\n" for r in [*rows, more]))
    stages = run_log.stage_summary(run_log.load_trial(tmp_path))
    # iterations 11-14: 4*4096 + 8*(11+12+13+14) = 16,784 env steps, 2 minutes; 15 and 16 come after the pass
    assert [(s.updates, s.env_steps, s.wall_s / 60) for s in stages][-1] == (4, 16_784, 2.0)
    assert [s.after_pass for s in stages] == [0, 0, 2] and stages[-1].success == 0.93
    assert stages[-1].cumulative_updates == 14
    assert "2 more iterations logged after the last pass" in run_tables.trial_report(tmp_path)


def test_results_table_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trial = write_trial(tmp_path / "trial")
    done = run_cli(capsys, "results", trial)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    stage_rows = table_rows(done.stdout)
    assert [r[0] for r in stage_rows[:3]] == ["0", "1", "2"]
    # stage | n | m | v_T | CF S% | S% | S% from | UN | env steps | minutes | cumulative UN
    assert [r[1:4] for r in stage_rows[:3]] == [["2", "2", "0.0"], ["3", "2", "0.0"], ["4", "2", "0.0"]]
    by_iteration = {p.iteration: p for p in run_log.eval_points(result_rows())}
    cf = [by_iteration[i].collision_free_success for i in (4, 10, 14)]  # of the evaluations the stages end on
    assert [r[4] for r in stage_rows[:3]] == [f"{100 * x:.1f}" for x in cf], "collision-free S% first"
    assert [r[5] for r in stage_rows[:3]] == ["92.0", "95.0", "88.0"]
    assert [r[6] for r in stage_rows[:3]] == ["pass @ 4", "pass @ 10", "last eval @ 14 (not passed)"]
    assert [r[7] for r in stage_rows[:3]] == ["4", "6", "5"]
    assert [r[8] for r in stage_rows[:3]] == ["16,464", "24,936", "21,000"]
    assert [r[9] for r in stage_rows[:3]] == ["2.0", "3.0", "2.5"]
    assert [r[10] for r in stage_rows[:3]] == ["4", "10", "15"]
    test_row = next(r for r in stage_rows if r[0] == "ours")
    # | n | m | v_T | episodes | collision-free S% | S% | MPR | MEL | collision % | UN
    assert test_row[1:] == ["4", "2", "0.0", "500", "80.0", "87.4", "-0.312", "18.50", "15.0", "15"]
    assert "paper" not in done.stdout


def test_results_table_of_a_sampled_evaluation_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trial = tmp_path / "trial"
    trial.mkdir()
    rows = result_rows()
    for row in rows:
        if "eval" in row:
            row["eval"]["explore"] = True
    (trial / "result.json").write_text("".join(json.dumps(r) + "\n" for r in rows))
    greedy = {**TEST, "success": 0.5, "collision_free_success": 0.25, "mpr": -0.75, "mel": 30.0, "collision_rate": 0.5}
    (trial / "final_test.json").write_text(json.dumps({"test": {**TEST, "explore": True, "greedy": greedy}}))
    done = run_cli(capsys, "results", trial)
    assert done.returncode == 0, done.stderr
    assert "stage S% from sampled evaluation" in done.stdout
    by_name = {r[0]: r for r in table_rows(done.stdout)}
    assert by_name["ours, sampled"][5:] == ["80.0", "87.4", "-0.312", "18.50", "15.0", "15"]
    assert by_name["ours, greedy"][1:] == ["4", "2", "0.0", "500", "25.0", "50.0", "-0.750", "30.00", "50.0", "15"]
    points = run_log.eval_points(run_log.load_trial(trial))
    assert len(points) == len(EVALS) and all(p.explore for p in points)
    assert not any(p.explore for p in run_log.eval_points(result_rows())), "no key: greedy"
    plain = run_cli(capsys, "results", write_trial(tmp_path / "greedy_trial"))
    assert "stage S% from greedy evaluation" in plain.stdout and "ours, greedy" not in plain.stdout


def test_the_pass_rule_is_named_when_it_is_not_the_papers(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trial = tmp_path / "trial"
    trial.mkdir()
    rows = result_rows()
    for row in rows:
        row["curriculum"].update(metric="collision_free_success", consecutive=2)
    (trial / "result.json").write_text("".join(json.dumps(r) + "\n" for r in rows))
    done = run_cli(capsys, "results", trial)
    assert done.returncode == 0, done.stderr
    assert "A stage passes at 90.0 % collision free success in 2 evaluations in a row." in done.stdout
    stages = run_log.stage_summary(run_log.load_trial(trial))
    assert [(s.metric, s.consecutive) for s in stages] == [("collision_free_success", 2)] * 3
    plain = run_cli(capsys, "results", write_trial(tmp_path / "paper_rule"))
    assert "A stage passes" not in plain.stdout, "the paper's rule (and runs before the keys) say nothing"
    assert "replayed" not in plain.stdout and "started at stage" not in plain.stdout


def test_rehearsal_and_a_late_start_are_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trial = tmp_path / "trial"
    trial.mkdir()
    rows = [r for r in result_rows() if r["curriculum"]["stage"] >= 1]  # a run that started at stage 1
    for row in rows:
        row["curriculum"]["rehearsal"] = 0.4
    (trial / "result.json").write_text("".join(json.dumps(r) + "\n" for r in rows))
    done = run_cli(capsys, "results", trial)
    assert done.returncode == 0, done.stderr
    assert "The run started at stage 1" in done.stdout
    assert "replayed an earlier stage's task with probability 40.0 %" in done.stdout
    stages = run_log.stage_summary(run_log.load_trial(trial))
    assert [(s.stage, s.rehearsal) for s in stages] == [(1, 0.4), (2, 0.4)]


def test_results_table_with_paper_and_truncated_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trial = write_trial(tmp_path / "trial", truncated=True)
    done = run_cli(capsys, "results", trial, "--paper", "table1")
    assert done.returncode == 0, done.stderr
    assert "warning" in done.stderr and "result.json:16" in done.stderr, "the truncated line is reported"
    stage_rows = table_rows(done.stdout)
    assert [r[7] for r in stage_rows[:3]] == ["4", "6", "5"], "the truncated line adds no iteration"
    assert [r[8] for r in stage_rows[:3]] == ["16,464", "24,936", "21,000"]
    # paper S% | paper UN | paper env steps (Table I, n = 2, 3, 4)
    assert [r[11:] for r in stage_rows[:3]] == [
        ["97", "400", "1,638,400"],
        ["96", "900", "3,686,400"],
        ["93", "150", "614,400"],
    ]
    paper_row = next(r for r in stage_rows if r[0].startswith("paper"))
    assert paper_row[1:] == ["8", "2", "0.0", "500", "–", "95.4", "-0.223", "16.88", "–", "11,900"]
    total = 16_464 + 24_936 + 21_000
    assert f"{total:,} / 48,742,400 = {total / 48_742_400:.3g}" in done.stdout
    assert f"{total:,} / 5,939,200 = {total / 5_939_200:.3g}" in done.stdout, "ratio over the stages both ran"


def test_paper_constants_match_the_paper_totals() -> None:
    stationary, moving = paper.PAPER_STAGES["table1"], paper.PAPER_STAGES["table2"]
    assert sum(p.updates for p in stationary) == paper.PAPER_TESTS["table1"].total_updates == 11_900
    assert sum(p.updates for p in moving) == paper.PAPER_TESTS["table2"].total_updates == 13_900
    assert [p.n_robots for p in stationary] == list(range(2, 9))
    assert paper.paper_stage("table2", 8, 0.6).updates == 12_200
    assert paper.paper_stage("table2", 5, 0.2).updates == 0
    assert paper.paper_stage("table2", 3, 0.0) is None, "Table II has no stationary stages"
    assert paper.paper_stage("table3", 5, 0.4) is None, "Table III has no curriculum"
    assert paper.PAPER_TABLE_III[(2, 5)] == 99.8 and len(paper.PAPER_TABLE_III) == 15
    assert paper.paper_cell("table2", 4, 2, 0.4) == 96.0 and paper.paper_cell("table2", 4, 3, 0.4) is None, "m = 2 only"


def test_results_beside_table_iii_show_its_cell_for_the_final_test(tmp_path: Path, capsys) -> None:
    rows = result_rows()
    rows[-1]["test"] = {**TEST, "n_robots": 7, "n_obstacles": 4, "target_speed": 0.4}
    (tmp_path / "result.json").write_text("".join(json.dumps(r) + "\n" for r in rows))
    done = run_cli(capsys, "results", tmp_path, "--paper", "table3")
    assert done.returncode == 0, done.stderr
    by_name = {r[0]: r for r in table_rows(done.stdout.split("Final test:")[1])}
    assert by_name["paper (Table III, trained n = 5, m = 2)"][1:7] == ["7", "4", "0.4", "500", "–", "80.0"]
    assert "paper S%" not in done.stdout and "Env steps, ours / paper's" not in done.stdout, "no stages to compare"
    explicit = run_cli(capsys, "results", "run", tmp_path, "--paper", "table3")
    assert explicit.stdout == done.stdout, "'results RUN_DIR' is short for 'results run RUN_DIR'"


def test_plot_cli_writes_a_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trial = write_trial(tmp_path / "trial", truncated=True)
    done = run_cli(capsys, "plot", trial)
    assert done.returncode == 0, done.stderr
    png = trial / "curriculum.png"
    assert png.is_file() and png.stat().st_size > 0, f"expected {png} to be written"
    assert png.read_bytes()[:8] == PNG_MAGIC
    image = matplotlib.image.imread(png)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100, image.shape
    assert np.ptp(image[..., :3]) > 0, "the image is not blank"
    assert [p.name for p in trial.iterdir() if p.name.endswith(".tmp.png")] == [], "no temporary file left"
    out = tmp_path / "steps.png"
    assert main(["plot", str(trial), "--x", "env_steps", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == PNG_MAGIC


def test_experiment_dir_has_one_section_and_png_per_trial(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    experiment = tmp_path / "experiment"
    write_trial(experiment / "PPO_encircle_0")
    write_trial(experiment / "PPO_encircle_1", n0=3)
    (experiment / "tuner.pkl").write_bytes(b"")  # Tune's experiment files beside the trials are ignored
    done = run_cli(capsys, "results", experiment)
    assert done.returncode == 0, done.stderr
    assert "/PPO_encircle_0\n" in done.stdout and "/PPO_encircle_1\n" in done.stdout
    second = done.stdout.split("/PPO_encircle_1\n")[1]
    assert [r[1] for r in table_rows(second)[:3]] == ["3", "4", "5"]
    done = run_cli(capsys, "plot", experiment, "--out", tmp_path / "c.png")
    assert done.returncode == 0, done.stderr
    for name in ("c_PPO_encircle_0.png", "c_PPO_encircle_1.png"):
        assert (tmp_path / name).read_bytes()[:8] == PNG_MAGIC, f"expected {name}"
    assert main(["plot", str(experiment), "--trial", "encircle_1"]) == 0
    assert (experiment / "PPO_encircle_1" / "curriculum.png").is_file()
    assert not (experiment / "PPO_encircle_0" / "curriculum.png").exists()


@pytest.mark.parametrize("command", ["results", "plot"])
def test_missing_or_empty_run_exits_2_with_one_line(tmp_path: Path, command: str, capsys) -> None:
    done = run_cli(capsys, command, tmp_path / "missing")
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert len(done.stderr.strip().splitlines()) == 1 and "missing" in done.stderr, done.stderr
    assert done.stdout == ""
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "result.json").write_text("")
    done = run_cli(capsys, command, tmp_path / "empty")
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert len(done.stderr.strip().splitlines()) == 1 and "result.json" in done.stderr, done.stderr


def test_plot_refuses_an_out_it_cannot_write(tmp_path: Path, capsys) -> None:
    trial = write_trial(tmp_path / "trial")
    for out, words in ((tmp_path, "is a folder"), ("/proc/x/c.png", "cannot write")):
        done = run_cli(capsys, "plot", trial, "--out", out)
        assert done.returncode == 2 and "argument --out" in done.stderr and words in done.stderr, done.stderr
    assert not (trial / "curriculum.png").exists()


def test_results_help_names_both_forms(capsys) -> None:
    done = run_cli(capsys, "results", "--help")
    assert done.returncode == 0
    assert "encircle results RUN_DIR" in done.stdout and "grid" in done.stdout and "run" in done.stdout
    done = run_cli(capsys, "results", "run", "--help")
    assert "--paper" in done.stdout and "table3" in done.stdout


def test_a_recipe_run_is_read_phase_by_phase_beside_its_recipes_paper(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``encircle results RUN_DIR`` of ``encircle train``'s run folder: the trials of its phases, in the recipe's
    order (not the folders' names'), beside the paper table the recipe names unless --paper says otherwise."""
    run = tmp_path / "run"
    write_trial(run / "zz_first" / "trial_a")
    write_trial(run / "aa_second" / "trial_b", n0=3)
    phases = [{"name": "zz_first"}, {"name": "aa_second"}]
    (run / "recipe.json").write_text(json.dumps({"paper": "table1", "phases": phases}))
    done = run_cli(capsys, "results", run)
    assert done.returncode == 0, done.stderr
    first, second = done.stdout.index("## zz_first/trial_a"), done.stdout.index("## aa_second/trial_b")
    assert first < second, done.stdout
    assert "95.4" in done.stdout, "the recipe's Table I final test stands beside ours"
    plain = run_cli(capsys, "results", run, "--paper", "none")
    assert "95.4" not in plain.stdout
