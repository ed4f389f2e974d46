"""``encircle eval --report failures`` (``rllib_encircle.reports.failures``): what blocks Definition 1 in the
episodes a policy fails."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rllib_encircle.policies.checkpoint_info import task_config
from rllib_encircle.policies.learned import load_policy
from rllib_encircle.policies.scripted import ScriptedParams, ScriptedPolicy
from rllib_encircle.reports.failures import failure_modes
from rllib_encircle.sim.config import EnvConfig
from tests.test_results_tool import run_cli

ROOT = Path(__file__).resolve().parents[1]
TABLE_III_BEST = ROOT / "rllib_encircle" / "pretrained" / "table3_best"  # trained on n = 2 ... 5 at v_T = 0.4


class PushRight:
    """Every robot pushes +x (action 0) at every step: the team leaves the circle and never encircles."""

    def compute_actions(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.zeros(len(obs["target"]), np.int64)


def test_a_team_that_only_pushes_right_fails_off_the_circle() -> None:
    config = EnvConfig(n_robots=4, n_obstacles=0)
    modes = failure_modes(PushRight(), config, episodes=20, seed=1)
    assert modes.success == 0.0 and modes.radius_ok == 0.0
    assert modes.worst_error[config.max_steps] > 0.3, modes.worst_error  # far from the 0.24 m circle
    assert set(modes.worst_error) == {10, 20, 30, 40, config.max_steps}
    assert modes.even_gap_deg == 90.0


def test_the_controller_fails_rarely_and_a_clean_run_has_no_failure_figures() -> None:
    config = task_config(3, 2, 0.0, frame="target", actions="fine")
    modes = failure_modes(ScriptedPolicy(config, ScriptedParams(slot_rule="bisector")), config, 40, seed=0)
    assert modes.success >= 0.9, modes
    if modes.success == 1.0:
        assert math.isnan(modes.best_worst_error) and math.isnan(modes.radius_ok)


def test_the_table_iii_student_at_n7_fails_near_the_circle_not_on_it() -> None:
    # Trained on n = 2 ... 5 only. At n = 7 a failed team comes within 0.07 m of Definition 1 at its best, then
    # hovers a robot or more 0.1-0.15 m off the circle (the obstacle-aware student keeps off what it sees), with
    # uneven gaps, instead of the paper-encoded student's stall on the circle.
    config = task_config(7, 2, 0.4, checkpoint=str(TABLE_III_BEST))
    modes = failure_modes(load_policy(TABLE_III_BEST), config, episodes=200, seed=0)
    assert 0.7 < modes.success < 0.95, modes
    assert modes.radius_ok < 0.3 and modes.spacing_ok < 0.1, modes
    assert modes.best_worst_error < 0.1 < modes.worst_error[config.max_steps] < 0.2, modes
    assert modes.worst_error[10] > 0.4 > modes.worst_error[20], modes.worst_error
    assert modes.min_gap_deg < 40 < 360 / 7 < 65 < modes.max_gap_deg, modes


def test_eval_report_and_its_errors(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["eval", "--robots", "3", "--episodes", "10", "--scripted-param", "slot_rule=bisector"]
    done = run_cli(capsys, *argv, "--report", "failures")
    assert done.returncode == 0, done.stderr
    report = done.stdout.split("\nfailures: 10 episodes side by side, seed 0\n")[1].splitlines()
    config = task_config(3, 2, 0.0)
    modes = failure_modes(ScriptedPolicy(config, ScriptedParams(slot_rule="bisector")), config, 10, seed=0)
    assert report[0] == f"S% {100 * modes.success:.1f} of 10 episodes; {round(10 * (1 - modes.success))} failed"
    for bad, words in [
        (["--checkpoint", "no/such/dir"], "argument --checkpoint"),
        (["--checkpoint", str(TABLE_III_BEST), "--scripted-param", "slot_rule=bisector"], "only the scripted policy"),
        (["--scripted-param", "slot_rule=spiral"], "slot_rule"),
        (["--robots", "1"], "--robots"),
        (["--episodes", "10001"], "argument --report: its episodes run side by side, at most 10,000"),
    ]:
        done = run_cli(capsys, "eval", "--report", "failures", *bad)
        assert done.returncode == 2 and words in done.stderr and "Traceback" not in done.stderr, done.stderr
        assert done.stdout == "", "refused before anything runs"
