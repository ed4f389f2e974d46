"""Faults for robustness tests (``sim.disturbance``): each does what its name says, and ``eval`` / ``results
robustness`` apply them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rllib_encircle.cli import main
from rllib_encircle.evaluation import evaluate
from rllib_encircle.policies import ScriptedPolicy
from rllib_encircle.reports.robustness import CONDITIONS
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.disturbance import Disturbance, observe_disturbed
from rllib_encircle.sim.world import EncircleWorld

CONFIG = EnvConfig(n_robots=6, n_obstacles=2)


def world(seed: int = 0) -> EncircleWorld:
    w = EncircleWorld(CONFIG, num_worlds=20, seed=seed)
    w.reset()
    return w


def test_total_message_loss_leaves_every_robot_alone() -> None:
    lossy = EncircleWorld(CONFIG.replace(message_loss=1.0), num_worlds=20, seed=0)
    obs = lossy.reset()
    active = lossy.state.robot_active
    assert np.array_equal(obs["robot_mask"].sum(-1)[active], np.ones(active.sum()))  # each hears only itself
    assert not obs["adjacency"].any()
    assert world().geometry.comm.any()  # there were links to lose


def test_message_loss_drops_about_p_of_the_links_each_step_in_one_direction() -> None:
    clean, lossy = world(seed=1), EncircleWorld(CONFIG.replace(message_loss=0.3), num_worlds=20, seed=1)
    lossy.reset()
    assert np.array_equal(clean.state.robot_pos, lossy.state.robot_pos)  # the same layouts: drops draw apart
    kept, total, one_way = 0, 0, 0
    for _ in range(20):
        lossy._geom = None  # draw this step's links again (a new step would)
        geom = lossy.geometry
        assert not (geom.comm & ~clean.geometry.comm).any()  # no link is made up
        kept += int(geom.comm.sum())
        total += int(clean.geometry.comm.sum())
        one_way += int((geom.comm & ~geom.comm.transpose(0, 2, 1)).sum())
    assert 0.65 < kept / total < 0.75
    assert one_way > 0  # i may hear j while j misses i


def test_noise_changes_what_robots_sense_of_themselves_only() -> None:
    w = world()
    rng = np.random.default_rng(2)
    clean = w.observe()
    noisy = observe_disturbed(w.state, w.geometry, CONFIG, Disturbance(position_noise=0.02), rng)
    active = w.state.robot_active
    moved = np.abs(noisy["robots"][..., 2:4] - clean["robots"][..., 2:4])[active]  # (R, N, 2) positions
    assert 0.005 < moved[moved > 0].mean() < 0.05  # about sigma sqrt(2/pi) = 0.016
    assert np.array_equal(noisy["robots"][..., 0:2], clean["robots"][..., 0:2])  # velocities untouched
    assert np.array_equal(noisy["target"], clean["target"])
    assert np.array_equal(noisy["robot_mask"], clean["robot_mask"])  # who hears whom: the true geometry
    before = w.state.robot_pos.copy()
    observe_disturbed(w.state, w.geometry, CONFIG, Disturbance(velocity_noise=0.1), rng)
    assert np.array_equal(w.state.robot_pos, before)  # the physics never sees the noise


def test_a_robot_drops_out_at_its_step_and_the_rest_are_judged_alone() -> None:
    result = evaluate(ScriptedPolicy(CONFIG), CONFIG, episodes=30, seed=3, record_first=True,
                      disturbance=Disturbance(dropout_step=5))  # fmt: skip
    assert result.trajectory is not None
    counts = [int(s.robot_active.sum()) for s in result.trajectory]
    assert counts[:6] == [6] * 6 and all(c == 5 for c in counts[6:])  # gone after step 5
    assert result.success_rate > 0.5  # five robots can still encircle
    assert result.to_json_dict()["faults"]["dropout_step"] == 5
    w = EncircleWorld(EnvConfig(n_robots=2), num_worlds=1, seed=0)
    w.reset()
    with pytest.raises(ValueError, match="below 2 robots"):
        w.remove_robots(np.eye(1, 8, 0, dtype=bool))


@pytest.mark.parametrize(("field", "value"), [("position_noise", -0.1), ("velocity_noise", 2.0), ("dropout_step", 0)])
def test_bad_disturbance_names_its_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        Disturbance(**{field: value})


def test_clean_disturbance_changes_nothing() -> None:
    a = evaluate(ScriptedPolicy(CONFIG), CONFIG, episodes=20, seed=5)
    b = evaluate(ScriptedPolicy(CONFIG), CONFIG, episodes=20, seed=5, disturbance=Disturbance())
    assert np.array_equal(a.success, b.success) and np.array_equal(a.length, b.length)


def last_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.strip().splitlines()[-1]


def test_eval_fault_options_refuse_bad_values(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "m.json"
    cases = [
        (["--message-loss", "1.5"], "--message-loss"),
        (["--position-noise", "-1"], "--position-noise"),
        (["--comm-range", "0"], "--comm-range"),
        (["--robots", "2", "--dropout-step", "3"], "teams of 3 or more"),
        (["--message-loss", "0.2", "--report", "failures"], "leave out the fault options"),
    ]
    for extra, expected in cases:
        assert expected in last_error(capsys, ["eval", "--episodes", "2", "--json", str(out), *extra]), extra
    assert not out.exists()


def test_eval_and_results_robustness_apply_the_faults(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "loss.json"
    argv = ["eval", "--robots", "4", "--episodes", "10", "--message-loss", "0.5", "--comm-range", "0.5"]
    assert main([*argv, "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["config"]["message_loss"] == 0.5 and data["config"]["comm_range"] == 0.5
    assert "message_loss=0.5" in capsys.readouterr().out
    table = tmp_path / "robust.json"
    assert main(["results", "robustness", "--robots", "3", "--episodes", "4", "--json", str(table)]) == 0
    rows = json.loads(table.read_text())["conditions"]
    assert [r["condition"] for r in rows] == [c.label() for c in CONDITIONS]
    assert rows[-1]["comm_range"] == 0.4 and rows[1]["message_loss"] == 0.1
    printed = capsys.readouterr().out
    assert printed.count("\n| ") == len(CONDITIONS) + 2  # the header, its rule and one row per condition
