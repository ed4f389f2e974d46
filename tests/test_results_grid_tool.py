"""``encircle results grid``: one policy tested on a grid of tasks (the paper's Table II or III) beside its figures."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rllib_encircle.evaluation import evaluate
from rllib_encircle.policies.checkpoint_info import task_config
from rllib_encircle.policies.learned import SampledPolicy, load_policy
from rllib_encircle.policies.scripted import ScriptedPolicy
from rllib_encircle.reports.grid import GRIDS
from tests.test_results_tool import run_cli, table_rows

ROOT = Path(__file__).resolve().parents[1]
MODULE = ROOT / "rllib_encircle" / "pretrained" / "table1_paper"  # 4 actions, target frame, trained n = 2


def test_grid_cells_are_the_evaluations_of_each_task(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "grid.json"
    argv = ["--robots", "3", "2", "--obstacles", "1", "2", "--target-speed", "0", "--episodes", "12", "--json", out]
    done = run_cli(capsys, "results", "grid", "--checkpoint", MODULE, "--paper", "table3", *argv)
    assert done.returncode == 0, done.stderr
    assert "trained n = 2, m = 2, v_T = 0.0), tested at v_T = 0.0 with greedy actions" in done.stdout
    _, success_table, free_table, _ = done.stdout.split("\n\n")
    success, free = table_rows(success_table), table_rows(free_table)
    assert [r[0] for r in success] == ["m = 1", "m = 2"] and all(len(r) == 3 for r in success + free)
    data = json.loads(out.read_text())
    assert (data["actions"], data["episodes"], data["paper"]) == ("greedy", 12, "table3")
    cells = {(c["n_obstacles"], c["n_robots"]): c for c in data["cells"]}
    assert sorted(cells) == [(1, 2), (1, 3), (2, 2), (2, 3)]
    assert all(c["target_speed"] == 0.0 and c["paper_success_pct"] is None for c in cells.values()), "v_T 0: none"
    # One cell again by hand: the same task, episodes and seed give the same figures.
    config = task_config(2, 1, 0.0, checkpoint=str(MODULE))
    assert (config.frame, config.noop_action) == ("target", False), "the frame comes from config.json"
    again = evaluate(load_policy(MODULE), config, episodes=12, seed=0).to_json_dict()
    extra = ("n_robots", "n_obstacles", "target_speed", "paper_success_pct")
    assert {k: v for k, v in cells[(1, 2)].items() if k not in extra} == {k: v for k, v in again.items()}
    # The table shows the JSON's figures, rows m and columns n (sorted).
    assert success[0][1] == f"{100 * cells[(1, 2)]['success_rate']:.1f}"
    assert free[1][2] == f"{100 * cells[(2, 3)]['collision_free_success_rate']:.1f}"


def test_each_sampled_cell_is_its_own_seeded_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sampled.json"
    argv = ["--robots", "2", "3", "--obstacles", "2", "--target-speed", "0", "--episodes", "10", "--sample"]
    done = run_cli(capsys, "results", "grid", "--checkpoint", MODULE, "--paper", "table3", *argv, "--json", out)
    assert done.returncode == 0, done.stderr
    assert "with sampled actions" in done.stdout
    cells = {c["n_robots"]: c for c in json.loads(out.read_text())["cells"]}
    config = task_config(3, 2, 0.0, checkpoint=str(MODULE))
    # The second cell's draws do not depend on the first cell's: a fresh sampler seeded like the command's.
    alone = evaluate(SampledPolicy(load_policy(MODULE), seed=0), config, episodes=10, seed=0).to_json_dict()
    assert cells[3]["mean_per_step_reward"] == alone["mean_per_step_reward"]
    assert cells[3]["success_rate"] == alone["success_rate"]


def test_paper_figures_sit_beside_ours_in_its_cells(capsys: pytest.CaptureFixture[str]) -> None:
    done = run_cli(capsys, "results", "grid", "--checkpoint", MODULE, "--paper", "table3", "--robots", "3",
                   "--obstacles", "4", "--episodes", "4")  # fmt: skip
    assert done.returncode == 0, done.stderr
    rows = table_rows(done.stdout.split("\n\n")[1])
    assert rows[0][0] == "m = 4" and rows[0][1].endswith(" / 84.2"), rows
    # Table II: rows by v_T, the paper's per-stage S% beside ours (the scripted controller, 4 actions).
    done = run_cli(capsys, "results", "grid", "--policy", "scripted", "--paper", "table2", "--robots", "2", "7",
                   "--target-speed", "0.2", "0.6", "--episodes", "4")  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("Policy scripted, tested at v_T = 0.2, 0.6 with greedy actions, 4 episodes")
    rows = table_rows(done.stdout.split("\n\n")[1])
    assert [r[0] for r in rows] == ["v_T = 0.2", "v_T = 0.6"], rows
    assert rows[0][1].endswith(" / 100.0") and rows[1][2].endswith(" / 96.0"), rows
    again = evaluate(ScriptedPolicy(task_config(7, 2, 0.6)), task_config(7, 2, 0.6), episodes=4, seed=0)
    assert rows[1][2] == f"{100 * again.success_rate:.1f} / 96.0"


def test_the_papers_grids() -> None:
    assert GRIDS["table3"].tasks()[:2] == [(3, 2, 0.4), (4, 2, 0.4)] and len(GRIDS["table3"].tasks()) == 15
    assert len(GRIDS["table2"].tasks()) == 21 and {v for _, _, v in GRIDS["table2"].tasks()} == {0.2, 0.4, 0.6}


def test_bad_input_is_one_line_naming_the_argument(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    grid = ["results", "grid", "--episodes", "2"]
    cases = [
        ([*grid, "--checkpoint", MODULE], "the following arguments are required: --paper"),
        ([*grid, "--checkpoint", MODULE, "--paper", "table1"], "argument --paper: invalid choice"),
        ([*grid, "--checkpoint", MODULE, "--paper", "table3", "--robots", "1"], "argument --robots: 1 is out of range"),
        ([*grid, "--checkpoint", tmp_path / "missing", "--paper", "table3"], "does not exist"),
        ([*grid, "--checkpoint", tmp_path, "--paper", "table3"], "no RLModule checkpoint"),
        ([*grid, "--checkpoint", MODULE, "--paper", "table3", "--frame", "world"], "trained with frame='target'"),
        ([*grid, "--paper", "table3", "--json", tmp_path], "argument --json"),
        ([*grid, "--paper", "table3", "--json", "/proc/x/grid.json"], "argument --json: cannot write"),
    ]
    for args, words in cases:
        done = run_cli(capsys, *args)
        assert done.returncode == 2, (args, done.stdout)
        assert "Traceback" not in done.stderr and words in done.stderr.strip().splitlines()[-1], done.stderr
        assert done.stdout == "", "refused before any cell runs"
