"""``tools/generalization_table.py``: a shipped policy tested on a grid of n and m (paper Table III format)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from rllib_encircle.cli import task_config
from rllib_encircle.evaluation import evaluate
from rllib_encircle.policies.learned import load_policy
from tests.test_curriculum_tools import load_tool, table_rows

ROOT = Path(__file__).resolve().parents[1]
MODULE = ROOT / "rllib_encircle" / "pretrained" / "stationary" / "stage00_n2_m2_v0.0"
generalization_table = load_tool("generalization_table")


def run_tool(*args: str | Path) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, str(ROOT / "tools" / "generalization_table.py"), *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=ROOT)


def test_grid_cells_are_the_evaluations_of_each_task(tmp_path: Path) -> None:
    out = tmp_path / "grid.json"
    done = run_tool(MODULE, "--robots", "3", "2", "--obstacles", "1", "2", "--episodes", "12", "--json", out)
    assert done.returncode == 0, done.stderr
    assert "trained n = 2, m = 2, v_T = 0.0), tested at v_T = 0.0 with greedy actions" in done.stdout
    _, success_table, free_table, _ = done.stdout.split("\n\n")
    success, free = table_rows(success_table), table_rows(free_table)
    assert [r[0] for r in success] == ["m = 1", "m = 2"] and all(len(r) == 3 for r in success + free)
    data = json.loads(out.read_text())
    assert (data["actions"], data["episodes"], data["target_speed"]) == ("greedy", 12, 0.0)
    cells = {(c["n_obstacles"], c["n_robots"]): c for c in data["cells"]}
    assert sorted(cells) == [(1, 2), (1, 3), (2, 2), (2, 3)]
    # One cell again by hand: the same task, episodes and seed give the same figures.
    config = task_config(2, 1, 0.0, checkpoint=str(MODULE))
    assert (config.frame, config.noop_action) == ("target", False), "the frame comes from config.json"
    again = evaluate(load_policy(MODULE), config, episodes=12, seed=0).to_json_dict()
    assert {**cells[(1, 2)], "n_robots": 0, "n_obstacles": 0} == {**again, "n_robots": 0, "n_obstacles": 0}
    # The table shows the JSON's figures, rows m and columns n (sorted).
    assert success[0][1] == f"{100 * cells[(1, 2)]['success_rate']:.1f}"
    assert free[1][2] == f"{100 * cells[(2, 3)]['collision_free_success_rate']:.1f}"


def test_each_sampled_cell_is_its_own_seeded_run(tmp_path: Path) -> None:
    from rllib_encircle.policies.learned import SampledPolicy

    out = tmp_path / "sampled.json"
    done = run_tool(MODULE, "--robots", "2", "3", "--obstacles", "2", "--episodes", "10", "--sample", "--json", out)
    assert done.returncode == 0, done.stderr
    cells = {c["n_robots"]: c for c in json.loads(out.read_text())["cells"]}
    config = task_config(3, 2, 0.0, checkpoint=str(MODULE))
    # The second cell's draws do not depend on the first cell's: a fresh sampler seeded like the tool's.
    alone = evaluate(SampledPolicy(load_policy(MODULE), seed=0), config, episodes=10, seed=0).to_json_dict()
    assert cells[3]["mean_per_step_reward"] == alone["mean_per_step_reward"]
    assert cells[3]["success_rate"] == alone["success_rate"]


def test_paper_figures_sit_beside_ours_at_its_speed() -> None:
    done = run_tool(MODULE, "--robots", "3", "--obstacles", "4", "--episodes", "4", "--target-speed", "0.4", "--paper")
    assert done.returncode == 0, done.stderr
    rows = table_rows(done.stdout)
    assert rows[0][0] == "m = 4" and rows[0][1].endswith(" / 84.2"), rows
    assert generalization_table.PAPER_TABLE_III[(2, 5)] == 99.8 and len(generalization_table.PAPER_TABLE_III) == 15


def test_bad_input_is_one_line_naming_the_argument(tmp_path: Path) -> None:
    cases = [
        ([MODULE, "--paper"], "argument --paper: Table III is at v_T = 0.4, not 0.0"),
        ([MODULE, "--robots", "1"], "argument --robots: 1 is out of range [2, 64]"),
        ([tmp_path / "missing"], "does not exist"),
        ([tmp_path], "no RLModule checkpoint"),
    ]
    for args, words in cases:
        done = run_tool(*args)
        assert done.returncode == 2, (args, done.stdout)
        assert "Traceback" not in done.stderr and words in done.stderr.strip().splitlines()[-1], done.stderr
