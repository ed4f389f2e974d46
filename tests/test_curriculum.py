"""The curriculum: config errors, stage advance on real env runners, its state in checkpoints, and real Tune
runs through ``encircle train`` (a run, a run killed with SIGKILL and resumed, W&B offline). The recipe
files themselves are tests/test_recipes.py's.

Every run is tiny (200 env steps per update) with a threshold of 0, so each evaluation passes its stage:
the stage sequence is then known in advance and the tests can check it update by update.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rllib_encircle.training import callbacks as cb
from rllib_encircle.training.config import MODULE_ID, TrainConfig
from rllib_encircle.training.curriculum import runner_task
from rllib_encircle.training.recipe import load_recipe
from rllib_encircle.training.recording import EPISODE_SLOTS

ROOT = Path(__file__).resolve().parents[1]
TINY = {
    "ppo": {"train_batch_size_per_learner": 200, "minibatch_size": 128, "num_epochs": 1},
    "env_runners": {"num_env_runners": 0, "num_envs_per_env_runner": 2},
    "evaluation": {"interval": 2, "episodes": 4, "final_episodes": 10},
    "curriculum": {"threshold": 0.0, "stages": [{"n_robots": 2}, {"n_robots": 3}, {"n_robots": 4}]},
    "stop": {"iterations": 6, "env_steps": None, "minutes": None},
    "record": {"enabled": False},
    "checkpoint_interval": 1,
    "metrics_window": 10,
}
"""Stages pass at updates 2, 4 and 6 (evaluations every 2 updates, threshold 0): done at update 6. Sampling on
the algorithm's own runner (no remote runner to start); the tests of what reaches remote runners add one."""
REMOTE = {"num_env_runners": 1, "num_envs_per_env_runner": 2}
"""One remote env runner: for the tests of what the curriculum pushes to runners."""
EXPECTED_STAGES = [0, 0, 1, 1, 2, 2]
"""The stage of updates 1..6 under TINY."""


def _write_yaml(path: Path, data: dict) -> Path:
    import yaml

    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def _results(trial_dir: Path) -> dict[int, dict]:
    """result.json by iteration (a re-run after a resume replaces the earlier line)."""
    rows = {}
    for line in (trial_dir / "result.json").read_text(encoding="utf-8").splitlines():
        if line.strip():
            row = json.loads(line)
            rows[int(row["training_iteration"])] = row
    return rows


def load_config(path: Path) -> TrainConfig:
    """The config of a one-phase recipe file."""
    (phase,) = load_recipe(path).phases
    return phase.config


def _phase_dir(run_dir: Path) -> Path:
    """The Tune run of a one-phase recipe run (its phase is named "train")."""
    return run_dir / "train"


def _trial_dir(run_dir: Path) -> Path:
    run_dir = _phase_dir(run_dir)
    trials = sorted(p for p in run_dir.glob("trial_*") if p.is_dir())
    assert len(trials) == 1, f"expected one trial in {run_dir}, got {trials}"
    return trials[0]


def _train(args: list[str], **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "rllib_encircle.cli", "train", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
        **kwargs,
    )


# --------------------------------------------------------------------------------------- config errors


@pytest.mark.parametrize(
    ("data", "words"),
    [
        ({"ppo": {"lr": 2.0}}, ["ppo.lr=2.0", "(0.0, 1.0]"]),
        ({"curriculum": {"stages": [{"n_robots": 3}, {"n_robots": 12}]}}, ["curriculum.stages[1]", "n_robots=12"]),
        ({"curriculum": {"stages": [{"robots": 3}]}}, ["curriculum.stages[0]", "robots"]),
        ({"curriculum": {"thresold": 0.8}}, ["thresold"]),
        ({"curriculum": {"metric": "reward"}}, ["curriculum.metric", "collision_free_success", "'reward'"]),
        ({"curriculum": {"consecutive": 0}}, ["curriculum.consecutive=0", "[1, 1000]"]),
        ({"curriculum": {"rehearsal": 1.0}}, ["curriculum.rehearsal=1.0", "[0.0, 1.0)"]),
        ({"curriculum": {"rehearsal": -0.5}}, ["curriculum.rehearsal=-0.5", "[0.0, 1.0)"]),
        (
            {"curriculum": {"start_stage": 3, "stages": [{"n_robots": 2}, {"n_robots": 3}]}},
            ["curriculum.start_stage=3", "[0, 1]", "2 stages"],
        ),
        ({"curriculum": {"start_stage": 1}}, ["curriculum.start_stage=1", "[0, 0]"]),
        ({"curriculum": {"max_updates": -1}}, ["curriculum.max_updates=-1", "[0, 1000000000]"]),
        (
            {"curriculum": {"max_updates": 5, "min_updates": 10}},
            ["curriculum.max_updates", "curriculum.min_updates (10)", "got 5"],
        ),
        ({"curriculum": {"keep_best": "yes"}}, ["curriculum.keep_best", "bool", "'yes'"]),
        ({"trainer": {}}, ["trainer"]),
    ],
)
def test_bad_config_files_name_the_file_and_the_field(tmp_path: Path, data: dict, words: list[str]) -> None:
    path = _write_yaml(tmp_path / "bad.yaml", data)
    with pytest.raises(ValueError) as err:
        load_config(path)
    message = str(err.value)
    assert "bad.yaml" in message and all(w in message for w in words), message
    assert "\n" not in message


def _main_exit(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    """``encircle ARGV`` in this process: its exit status and stderr (argparse errors exit 2)."""
    from rllib_encircle.cli import main

    try:
        status = main(list(argv))
    except SystemExit as exit_:
        status = int(exit_.code or 0)
    return status, capsys.readouterr().err


def test_cli_rejects_bad_files_before_ray_starts(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import ray

    (tmp_path / "broken.yaml").write_text("ppo: {lr: [", encoding="utf-8")
    for argv in (["--config", str(tmp_path / "broken.yaml")], ["--config", str(tmp_path / "missing.yaml")]):
        status, err = _main_exit(capsys, "train", *argv, "--storage", str(tmp_path))
        assert status == 2, err
        last = err.strip().splitlines()[-1]
        assert "Traceback" not in err and last.startswith("encircle train: error: ") and ".yaml" in last
    assert not ray.is_initialized(), "refused before Ray starts"
    assert not list(tmp_path.rglob("*.json")), "nothing may be written for a bad config"


# ------------------------------------------------------------------------- stage advance, checkpoints


def _evals(state, figures: list[dict], **rule) -> list[bool]:
    """Judge one evaluation per update of a stage; the pass decisions in order."""
    from rllib_encircle.training.curriculum import judge_evaluation

    decisions = []
    for f in figures:
        state.updates_in_stage += 1
        decisions.append(judge_evaluation(state, f, 0.9, **rule))
    return decisions


def test_pass_rule_counts_evaluations_in_a_row_on_the_chosen_metric() -> None:
    from rllib_encircle.training.curriculum import CurriculumState

    def fig(success: float, free: float) -> dict:
        return {"success": success, "collision_free_success": free}

    seq = [fig(0.92, 0.5), fig(0.85, 0.6), fig(0.90, 0.91), fig(0.95, 0.93), fig(0.97, 0.7)]
    # The paper's rule: any evaluation at 90 % success passes.
    assert _evals(CurriculumState(), seq) == [True, False, True, True, True]
    # Two in a row: 0.92 then 0.85 resets; 0.90 and 0.95 pass at the fourth.
    state = CurriculumState()
    assert _evals(state, seq, consecutive=2) == [False, False, False, True, True]
    assert state.evals_in_row == 3
    # On collision-free success: only the third and fourth evaluations meet it.
    assert _evals(CurriculumState(), seq, metric="collision_free_success") == [False, False, True, True, False]
    assert _evals(CurriculumState(), seq, metric="collision_free_success", consecutive=2) == [
        False,
        False,
        False,
        True,
        False,
    ]
    # min_updates holds a stage back even when the evaluations are in a row already.
    assert _evals(CurriculumState(), seq, consecutive=2, min_updates=5) == [False, False, False, False, True]
    # The count is part of the saved state; a checkpoint written before it existed reads as 0.
    assert CurriculumState.from_dict(state.to_dict()).evals_in_row == 3
    old = {"stage": 1, "updates_in_stage": 7, "done": False, "passed": []}
    assert CurriculumState.from_dict(old).evals_in_row == 0
    # So are the stage budget's records and the current stage's latest figures (a resumed run whose
    # budget runs out before its next evaluation still records them); older checkpoints read as empty.
    spent = CurriculumState(stage=2, budget_spent=[{"stage": 1, "success": 0.7}], last_eval={"success": 0.8})
    assert CurriculumState.from_dict(spent.to_dict()) == spent
    assert (CurriculumState.from_dict(old).budget_spent, CurriculumState.from_dict(old).last_eval) == ([], None)
    # And the stage's best-evaluated module (curriculum.keep_best): a resumed run compares with it.
    kept = CurriculumState(stage_best={"iteration": 15, "figure": 0.93, "module_dir": "stages/best/x"})
    assert CurriculumState.from_dict(kept.to_dict()) == kept and CurriculumState.from_dict(old).stage_best is None


# Greedy success (%) of the n = 3 stage of a quick-start run that stalled (evaluations every 5 updates,
# stage updates 5 ... 230; README), read from its result.json.
STALLED_N3 = [0, 0, 0, 1, 1, 1, 1, 6, 7, 7, 9, 8, 26, 35, 34, 34, 38, 27, 41, 35, 53, 44, 50, 55, 53, 45, 67]
STALLED_N3 += [57, 47, 50, 54, 48, 56, 60, 61, 66, 54, 59, 47, 57, 73, 72, 61, 65, 65, 55]


def _plateau_drops(figures: list[int], **rule) -> list[tuple[int, float]]:
    """(stage update, new rate) of each drop when ``figures`` (%, every 5 updates) meet the plateau rule."""
    from rllib_encircle.training.curriculum import CurriculumState, judge_plateau
    from rllib_encircle.training.plateau import PlateauRule

    state, drops = CurriculumState(), []
    for k, figure in enumerate(figures, start=1):
        lr = judge_plateau(state, figure / 100, PlateauRule(**rule))
        if lr is not None:
            drops.append((5 * k, lr))
    return drops


def test_the_plateau_rule_on_a_stalled_stage_and_on_stages_that_start_at_zero() -> None:
    quick = {"patience": 4, "factor": 0.2, "min_lr": 1e-5, "base_lr": 5e-4, "floor": 0.5}  # quickstart.yaml's
    lowered = [(155, 1e-4), (175, 2e-5), (195, 1e-5)]
    assert _plateau_drops(STALLED_N3, **quick) == [(u, pytest.approx(lr)) for u, lr in lowered]
    # A clean clone's quick start that rose to 66 % and fell back: once its best reached 50 %, the falls count.
    fell = [2, 3, 9, 7, 14, 13, 15, 20, 32, 40, 50, 50, 48, 42, 52, 50, 57, 66, 46, 53, 43, 39, 37, 33, 28, 54]
    assert _plateau_drops(fell, **quick) == [(110, pytest.approx(1e-4)), (130, pytest.approx(2e-5))]
    # The n = 3 stages of the first two quick starts with a plateau rule (the first had no floor, and took
    # its 1-2 % for a plateau at update 25); with the floor none of it counts.
    first, second = [2, 1, 1, 2, 2, 1, 2, 3], [2, 1, 1, 1, 1, 0, 2, 0, 0, 2, 2, 2, 3, 2, 4, 4]
    assert _plateau_drops(first, **{**quick, "floor": 0.0}) == [(25, pytest.approx(1e-4))]
    assert _plateau_drops(first, **quick) == [] and _plateau_drops(second, **quick) == []
    assert _plateau_drops([60, 70, 80, 85, 89, 90], **quick) == [], "a stage that keeps improving keeps its rate"
    assert _plateau_drops(STALLED_N3, **{**quick, "patience": 0}) == [], "patience 0: the paper's fixed rate"
    assert _plateau_drops([100] * 16, **quick) == [], "a saturated stage is not on a plateau"
    assert _plateau_drops([100, 99, 98, 97, 96], **quick) == [(25, pytest.approx(1e-4))], "a fall from 100 % is"
    flat = _plateau_drops([60] * 40, **quick)
    assert [lr for _, lr in flat] == pytest.approx([1e-4, 2e-5, 1e-5]), "never below min_lr, then no more drops"


def test_the_pass_rule_reaches_the_callback() -> None:
    from rllib_encircle.training.curriculum import CurriculumCallback
    from rllib_encircle.training.ppo_config import build_ppo_config

    cfg = TrainConfig.from_dict({"curriculum": {"consecutive": 2, "metric": "collision_free_success"}})
    built = [c() for c in build_ppo_config(cfg).callbacks_class if getattr(c, "func", None) is CurriculumCallback]
    assert len(built) == 1
    assert (built[0].metric, built[0].consecutive, built[0].threshold) == ("collision_free_success", 2, 0.9)
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg


def test_every_curriculum_field_survives_the_trials_config_and_reaches_the_callback() -> None:
    """A run's config travels as ``to_dict`` (config.json, Tune's params): no field may be left behind."""
    import dataclasses

    from rllib_encircle.training.config import CurriculumParams
    from rllib_encircle.training.curriculum import CurriculumCallback
    from rllib_encircle.training.ppo_config import build_ppo_config

    changed = {
        "stages": [{"n_robots": 2}, {"n_robots": 3}],
        "threshold": 0.8,
        "min_updates": 3,
        "max_updates": 40,
        "metric": "collision_free_success",
        "consecutive": 2,
        "rehearsal": 0.3,
        "start_stage": 1,
        "plateau_patience": 4,
        "plateau_floor": 0.5,
        "plateau_lr_factor": 0.5,
        "plateau_min_lr": 2e-5,
        "keep_best": True,
    }
    assert sorted(changed) == sorted(f.name for f in dataclasses.fields(CurriculumParams)), "a field is untested"
    defaults = CurriculumParams()
    assert all(getattr(defaults, k) != v for k, v in changed.items() if k != "stages"), "each off its default"
    cfg = TrainConfig.from_dict({"ppo": {"lr": 3e-4}, "curriculum": changed})
    again = TrainConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert again == cfg
    built = [c() for c in build_ppo_config(again).callbacks_class if getattr(c, "func", None) is CurriculumCallback]
    plateau = built[0].plateau
    assert (plateau.patience, plateau.factor, plateau.min_lr, plateau.base_lr, plateau.floor) == (
        4,
        0.5,
        2e-5,
        3e-4,
        0.5,
    )
    assert (built[0].max_updates, built[0].min_updates, built[0].start_stage) == (40, 3, 1)
    assert built[0].keep_best is True


def test_rehearsal_and_start_stage_reach_the_env_config_and_the_callback() -> None:
    from rllib_encircle.training.curriculum import CurriculumCallback
    from rllib_encircle.training.ppo_config import build_ppo_config
    from rllib_encircle.training.rehearsal import REHEARSAL_KEY

    cfg = TrainConfig.from_dict({"curriculum": {**TINY["curriculum"], "rehearsal": 0.3, "start_stage": 2}})
    ppo = build_ppo_config(cfg)
    assert ppo.env_config["n_robots"] == 4, "the runners start at the start stage's task"
    assert ppo.env_config[REHEARSAL_KEY] == {
        "tasks": [{"n_robots": n, "n_obstacles": 2, "target_speed": 0.0} for n in (2, 3)],
        "probability": 0.3,
    }
    built = [c() for c in ppo.callbacks_class if getattr(c, "func", None) is CurriculumCallback]
    assert (built[0].start_stage, built[0].rehearsal) == (2, 0.3)
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg
    plain = build_ppo_config(TrainConfig.from_dict({"curriculum": TINY["curriculum"]}))
    assert plain.env_config[REHEARSAL_KEY] == {"tasks": [], "probability": 0.0}


def test_start_stage_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import argparse

    from rllib_encircle.cli.train import add_train_arguments, recipe_from_args

    parser = add_train_arguments(argparse.ArgumentParser())
    config = _write_yaml(tmp_path / "three.yaml", {"curriculum": TINY["curriculum"]})
    args = parser.parse_args(["--config", str(config), "--start-stage", "2"])
    assert recipe_from_args(args).phases[0].config.curriculum.start_stage == 2
    with pytest.raises(ValueError, match=r"argument --start-stage: curriculum.start_stage=3 is out of range \[0, 2\]"):
        recipe_from_args(parser.parse_args(["--config", str(config), "--start-stage", "3"]))
    status, err = _main_exit(capsys, "train", "--resume", str(tmp_path), "--start-stage", "1")
    assert status == 2 and "drop --start-stage" in err, err


def test_rehearsal_reaches_the_training_runners_and_survives_a_checkpoint(tmp_path: Path) -> None:
    import ray
    from ray.rllib.algorithms.algorithm import Algorithm

    from rllib_encircle.training.ppo_config import build_ppo_config

    data = {**TINY, "evaluation": {**TINY["evaluation"], "interval": 1}}
    data["curriculum"] = {**TINY["curriculum"], "rehearsal": 0.5, "start_stage": 1}
    data["env_runners"] = {**REMOTE, "restart_delay_s": 0.0}
    cfg = TrainConfig.from_dict(data)

    def runner_tasks(algo) -> list[tuple[int, list[int], float]]:
        def read(r) -> tuple[int, list[int], float]:
            task, tasks, probability = runner_task(r)
            return task.n_robots, [t.n_robots for t in tasks], probability

        return algo.env_runner_group.foreach_env_runner(read, local_env_runner=False)

    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        algo = build_ppo_config(cfg).build_algo()
        assert algo.curriculum_state.stage == 1 and algo.curriculum_state.passed == []
        assert runner_tasks(algo) == [(3, [2], 0.5)]
        first = algo.train()
        assert first["curriculum"]["stage"] == 1 and first["curriculum"]["passed"] is True
        assert first["curriculum"]["rehearsal"] == 0.5
        runners = first["env_runners"]
        assert 0.0 <= runners[cb.REHEARSED] <= 1.0 and runners[cb.N_ROBOTS] <= 3.0
        # n = 2 episodes (rehearsed) pull the mean team size below the stage's 3 by their share
        assert runners[cb.N_ROBOTS] == pytest.approx(3.0 - runners[cb.REHEARSED])
        assert runner_tasks(algo) == [(4, [2, 3], 0.5)], "the next stage rehearses every stage before it"
        checkpoint = tmp_path / "ckpt"
        algo.save_to_path(str(checkpoint))
        # A crashed env runner is recreated from the env_config (stage 1's task): it must get stage 2's.
        # (Without the callback's hook it came back at n = 3 and stayed there.)
        died = algo.env_runner_group.foreach_env_runner(lambda r: os._exit(1), local_env_runner=False)
        assert died == [], "RLlib takes the dead runner out of service: no answer"
        # Updates find the runner dead until Ray has restarted its process (seconds on a loaded machine);
        # the update after that brings it back into service.
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:
            algo.train()
            if algo.env_runner_group.num_healthy_remote_workers() == 1:
                break
            time.sleep(1.0)
        assert algo.env_runner_group.num_remote_worker_restarts() >= 1, "the runner was not recreated"
        assert runner_tasks(algo) == [(4, [2, 3], 0.5)], "a recreated runner continues at the stage"
        algo.stop()
        restored = Algorithm.from_checkpoint(str(checkpoint))
        try:
            assert restored.curriculum_state.stage == 2
            assert runner_tasks(restored) == [(4, [2, 3], 0.5)], "a restored run rehearses as before"
        finally:
            restored.stop()
    finally:
        ray.shutdown()


def test_the_console_shows_the_stages_own_success_under_rehearsal() -> None:
    from rllib_encircle.training.progress import format_row

    row = {"iteration": 3, "env_steps": 12000, "env_steps_per_s": 500.0, "time_s": 60.0, "curriculum_stage": 3}
    row.update(train_success=0.4, train_collision_free_success=0.2, train_mpr=-0.4, train_episode_length=40.0)
    assert "train CF%= 20.0 S%= 40.0" in format_row({**row, "train_rehearsed": 0.0}), "collision-free first"
    line = format_row({**row, "train_rehearsed": 0.41, "train_stage_success": 0.62})
    assert "stage S%= 62.0 rehearsed  41.0%" in line and "train S%" not in line


def test_stage_advance_reaches_the_runners_and_survives_a_checkpoint(tmp_path: Path) -> None:
    import ray
    from ray.rllib.algorithms.algorithm import Algorithm

    from rllib_encircle.training.algorithm import EncirclePPO
    from rllib_encircle.training.ppo_config import build_ppo_config

    cfg = TrainConfig.from_dict({**TINY, "evaluation": {**TINY["evaluation"], "interval": 1}, "env_runners": REMOTE})

    def runner_teams(algo) -> list[int]:
        return algo.env_runner_group.foreach_env_runner(lambda r: runner_task(r)[0].n_robots, local_env_runner=False)

    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        algo = build_ppo_config(cfg).build_algo()
        assert isinstance(algo, EncirclePPO) and runner_teams(algo) == [2]
        home_results = Path.home() / "ray_results"
        assert not Path(algo.logdir).is_relative_to(home_results), "tests write nothing to ~/ray_results (conftest)"
        waits = algo.env_runner_group.foreach_env_runner(
            lambda r: os.environ.get("OMP_WAIT_POLICY"), local_env_runner=False
        )
        assert waits == ["PASSIVE"], "the env runners inherit passive OpenMP waiting (rllib_encircle/__init__.py)"
        first = algo.train()
        assert first["curriculum"]["stage"] == 0 and first["curriculum"]["passed"] is True
        assert first["eval"]["episodes"] == 4 and 0.0 <= first["eval"]["success"] <= 1.0
        assert algo.curriculum_state.stage == 1 and runner_teams(algo) == [3], "stage 1's task reached the runner"
        # evaluation.explore: sampled actions, seeded by the round, differ from the greedy ones
        from rllib_encircle.training.curriculum import evaluate_module

        env = cfg.stage_envs()[1]
        greedy = evaluate_module(algo, MODULE_ID, env, 6, cfg.seed, 7)
        sampled = [evaluate_module(algo, MODULE_ID, env, 6, cfg.seed, 7, explore=True) for _ in range(2)]
        assert greedy["explore"] is False and sampled[0]["explore"] is True
        assert {**sampled[0], "time_s": 0} == {**sampled[1], "time_s": 0}, "a round's draws are seeded"
        assert sampled[0]["mpr"] != greedy["mpr"]

        checkpoint = tmp_path / "ckpt"
        algo.save_to_path(str(checkpoint))
        algo.stop()

        restored = Algorithm.from_checkpoint(str(checkpoint))
        try:
            assert isinstance(restored, EncirclePPO)
            assert restored.curriculum_state.stage == 1 and restored.curriculum_state.updates_in_stage == 0
            assert restored.curriculum_state.passed[0]["iteration"] == 1
            assert runner_teams(restored) == [3], "a restored run must continue at its stage, not at stage 0"
            second = restored.train()
            assert second["training_iteration"] == 2 and second["curriculum"]["stage"] == 1
            assert second["env_runners"]["encircle_n_robots"] == 3.0
        finally:
            restored.stop()

        # A first stage that differs from the env section is what the runners sample from update 1.
        moving = TrainConfig.from_dict(
            {**TINY, "env_runners": REMOTE, "curriculum": {"stages": [{"n_robots": 4, "target_speed": 0.4}]}}
        )
        assert (moving.env.n_robots, moving.env.target_speed) == (2, 0.0)
        other = build_ppo_config(moving).build_algo()
        try:
            tasks = other.env_runner_group.foreach_env_runner(
                lambda r: (runner_task(r)[0].n_robots, runner_task(r)[0].target_speed),
                local_env_runner=False,
            )
            assert tasks == [(4, 0.4)], tasks
            assert other.train()["env_runners"]["encircle_n_robots"] == 4.0
        finally:
            other.stop()
    finally:
        ray.shutdown()


# ----------------------------------------------------------------------------------------- Tune runs


def _tune_run(
    tmp_path: Path, data: dict, name: str, extra: tuple[str, ...] = (), **kwargs
) -> tuple[subprocess.CompletedProcess, Path, Path, dict[int, dict]]:
    """``encircle train`` on ``data`` under ``tmp_path/runs/name``: the process, run dir, trial dir and rows."""
    config = _write_yaml(tmp_path / f"{name}.yaml", data)
    done = _train(["--config", str(config), "--storage", str(tmp_path / "runs"), "--name", name, *extra], **kwargs)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    run_dir = tmp_path / "runs" / name
    trial = _trial_dir(run_dir)
    return done, run_dir, trial, _results(trial)


def _results_table(run_dir: Path) -> str:
    """``encircle results RUN_DIR``'s output (it must succeed)."""
    table = subprocess.run(
        [sys.executable, "-m", "rllib_encircle.cli", "results", str(run_dir)], capture_output=True, text=True, cwd=ROOT
    )
    assert table.returncode == 0, table.stdout + table.stderr
    return table.stdout


def test_tune_run_follows_the_curriculum_and_stops_when_done_and_logs_to_wandb_offline(tmp_path: Path) -> None:
    """Also W&B without credentials: offline files, and the key given to wandb itself is never written."""
    secret = "0123456789abcdef-not-a-real-key-0123456789"
    env = {k: v for k, v in os.environ.items() if not k.startswith("WANDB_")}
    env.update(WANDB_API_KEY=secret, WANDB_MODE="offline", WANDB_DIR=str(tmp_path / "wandb_home"))
    env["WANDB_CONFIG_DIR"] = str(tmp_path / "wandb_config")
    data = {**TINY, "stop": {**TINY["stop"], "iterations": 50}}
    done, run_dir, trial, rows = _tune_run(tmp_path, data, "tiny", ("--wandb",), env=env)
    config = tmp_path / "tiny.yaml"
    assert sorted(rows) == [1, 2, 3, 4, 5, 6], "the finished curriculum stops the run, not the iteration limit"
    assert [rows[i]["curriculum"]["stage"] for i in range(1, 7)] == EXPECTED_STAGES
    assert [rows[i]["curriculum"]["n_robots"] for i in range(1, 7)] == [2, 2, 3, 3, 4, 4]
    assert [rows[i]["curriculum"]["updates_in_stage"] for i in range(1, 7)] == [1, 2, 1, 2, 1, 2]
    assert [i for i in rows if "eval" in rows[i]] == [2, 4, 6]
    assert rows[2]["eval"]["explore"] is False, "greedy evaluation by default, the paper's rule"
    assert rows[6]["curriculum"]["done"] and not rows[5]["curriculum"]["done"]
    # the training episodes ran the stage's team size once the runner reset into it
    assert rows[6]["env_runners"]["encircle_n_robots"] == 4.0
    final = json.loads((trial / "final_test.json").read_text())["test"]
    assert (final["episodes"], final["n_robots"], final["stage"]) == (10, 4, 2)
    assert final["explore"] is False and "greedy" not in final
    assert TrainConfig.from_dict(json.loads((_phase_dir(run_dir) / "config.json").read_text())) == load_config(config)
    from rllib_encircle.policies.learned import load_policy

    stages = sorted(p.name for p in (trial / "stages").iterdir())
    assert stages == ["stage00_n2_m2_v0.0", "stage01_n3_m2_v0.0", "stage02_n4_m2_v0.0"], stages
    assert load_policy(trial / "stages" / stages[1]).module is not None
    stage_env = json.loads((trial / "stages" / stages[1] / "config.json").read_text())["env"]
    assert (stage_env["n_robots"], stage_env["frame"]) == (3, "target"), "eval reads the frame from here"
    assert json.loads((trial / "stages" / stages[1] / "config.json").read_text())["explore"] is False
    checkpoints = sorted(trial.glob("checkpoint_*"))
    assert 1 <= len(checkpoints) <= 2, "Tune keeps the last two"
    assert (checkpoints[-1] / "learner_group" / "learner" / "rl_module" / MODULE_ID).is_dir()
    lines = [line for line in done.stdout.splitlines() if line.startswith("stage")]
    assert len(lines) == 6 and "PASSED" in lines[1] and "curriculum done" in lines[5], done.stdout
    # the tools read the run
    table = _results_table(run_dir)
    assert "| 2 | 4 |" in table, table
    assert not (trial / "episodes").exists(), "recording off (record.enabled false) writes no episodes/ folder"
    assert list(tmp_path.rglob("offline-run-*")), f"no offline W&B run under {tmp_path}"
    assert secret not in done.stdout + done.stderr
    for path in tmp_path.rglob("*"):
        if path.is_file() and path.stat().st_size < 50_000_000:
            assert secret.encode() not in path.read_bytes(), f"the W&B key was written to {path}"


def test_a_stage_budget_moves_an_unpassed_run_on_and_ends_it(tmp_path: Path) -> None:
    """Threshold 1.0 on 4 episodes of an untrained policy: no stage passes, each ends on its budget of 3.

    Evaluations come every 2 updates, so stage 0's budget runs out on update 3, which has no evaluation
    (its figure is update 2's); stage 1's on update 6, which has one.
    """
    data = {
        **TINY,
        "curriculum": {"threshold": 1.0, "max_updates": 3, "stages": [{"n_robots": 2}, {"n_robots": 3}]},
        "stop": {**TINY["stop"], "iterations": 50},
    }
    done, run_dir, trial, rows = _tune_run(tmp_path, data, "budget")
    assert sorted(rows) == [1, 2, 3, 4, 5, 6], "the last stage's spent budget ends the run"
    cur = [rows[i]["curriculum"] for i in range(1, 7)]
    assert [c["stage"] for c in cur] == [0, 0, 0, 1, 1, 1]
    assert [c["updates_in_stage"] for c in cur] == [1, 2, 3, 1, 2, 3]
    assert [c["budget_spent"] for c in cur] == [False, False, True, False, False, True]
    assert not any(c["passed"] for c in cur) and [c["done"] for c in cur] == [False] * 5 + [True]
    assert [i for i in rows if "eval" in rows[i]] == [2, 4, 6]
    final = json.loads((trial / "final_test.json").read_text())["test"]
    assert (final["n_robots"], final["stage"]) == (3, 1)
    stages = sorted(p.name for p in (trial / "stages").iterdir())
    assert stages == ["stage00_n2_m2_v0.0", "stage01_n3_m2_v0.0"], stages
    assert json.loads((trial / "stages" / stages[0] / "config.json").read_text())["passed"] is False
    # The last checkpoint's curriculum state (what a resume reads) records both budgets, with the figures of
    # the evaluation each stage ended after: update 2's for stage 0, update 6's for stage 1.
    import pickle

    from rllib_encircle.training.algorithm import STATE_KEY
    from rllib_encircle.training.curriculum import CurriculumState

    with open(sorted(trial.glob("checkpoint_*"))[-1] / "algorithm_state.pkl", "rb") as f:
        saved = CurriculumState.from_dict(pickle.load(f)[STATE_KEY])
    records = saved.budget_spent
    assert [(r["stage"], r["updates"], r["iteration"]) for r in records] == [(0, 3, 3), (1, 3, 6)]
    assert records[0]["success"] == rows[2]["eval"]["success"] and records[1]["success"] == rows[6]["eval"]["success"]
    assert saved.passed == [] and saved.done and records[1]["module_dir"] == "stages/stage01_n3_m2_v0.0"
    lines = [line for line in done.stdout.splitlines() if line.startswith("stage")]
    assert "BUDGET SPENT" in lines[2] and "PASSED" not in done.stdout and "curriculum done" in lines[5]
    table = _results_table(run_dir)
    assert table.count("budget of 3 updates spent, not passed") == 2, table
    assert "2 of 2 stages run (done; 2 of them ended unpassed on their update budget" in table, table
    # stage 0's figure is that of its last evaluation (update 2), not missing
    assert "last eval @ 2 (budget" in table and "last eval @ 6 (budget" in table, table


def test_keep_best_saves_the_best_evaluated_module_and_the_final_test_runs_it_too(tmp_path: Path) -> None:
    """A trained n = 2 module at a learning rate of 0.001: its evaluations move from update to update. With
    ``keep_best`` the module of the best one (of equal ones, the later) is in ``stages/best/``; evaluated again
    on that round's episodes it gives the same figure, and the final test runs it beside the last module."""
    from rllib_encircle.policies.learned import load_policy
    from rllib_encircle.training.curriculum import CurriculumState, policy_figures
    from rllib_encircle.training.recording import eval_round_seed

    pretrained = ROOT / "rllib_encircle" / "pretrained" / "table1_paper"
    data = {
        **TINY,
        "ppo": {**TINY["ppo"], "lr": 1e-3},
        "evaluation": {"interval": 1, "episodes": 20, "final_episodes": 30},
        # no pass (1,000 evaluations in a row): the stage trains its whole budget of 5 updates
        "curriculum": {
            "threshold": 1.0,
            "consecutive": 1000,
            "max_updates": 5,
            "keep_best": True,
            "stages": [{"n_robots": 2}],
        },
        "stop": {**TINY["stop"], "iterations": 50},
    }
    config = _write_yaml(tmp_path / "best.yaml", data)
    done = _train(["--config", str(config), "--out", str(tmp_path / "best"), "--restore", str(pretrained)])
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    trial = _trial_dir(tmp_path / "best")
    rows = _results(trial)
    assert sorted(rows) == [1, 2, 3, 4, 5]
    evals = [rows[i]["eval"]["success"] for i in range(1, 6)]
    running = [max(j for j in range(1, i + 1) if evals[j - 1] == max(evals[:i])) for i in range(1, 6)]
    assert [rows[i]["curriculum"]["best_module"]["iteration"] for i in range(1, 6)] == running, evals
    best_it = running[-1]
    kept_lines = [line for line in done.stdout.splitlines() if "best of stage, kept" in line]
    assert len(kept_lines) == sum(evals[i - 1] >= max(evals[: i - 1], default=-1.0) for i in range(1, 6)), evals

    best_dir = trial / "stages" / "best" / "stage00_n2_m2_v0.0"
    saved = json.loads((best_dir / "config.json").read_text())
    assert (saved["best"]["iteration"], saved["best"]["figure"], saved["passed"]) == (best_it, max(evals), None)
    env = load_config(config).stage_envs()[0]
    again = policy_figures(load_policy(best_dir), env, 20, eval_round_seed(load_config(config).seed, best_it))
    assert again["success"] == evals[best_it - 1], "the kept module is the one that evaluation ran"
    last = load_policy(trial / "stages" / "stage00_n2_m2_v0.0").module.state_dict()
    kept = load_policy(best_dir).module.state_dict()
    same = all(bool((last[k] == kept[k]).all()) for k in last)
    assert same == (best_it == 5), "the best module is the last one only when the last evaluation is the best"

    final = json.loads((trial / "final_test.json").read_text())["test"]
    best = final["best_module"]
    assert (best["episodes"], best["updates"], best["evaluation"]) == (30, best_it, max(evals))
    assert Path(best["checkpoint"]) == best_dir and Path(final["checkpoint"]).name.startswith("checkpoint_")
    if best_it == 5:
        assert best["success"] == final["success"], "the same module on the same episodes"
    assert "final test of the stage's best-evaluated module" in done.stdout
    # The stage's record in the last checkpoint, and the results table, name it too.
    import pickle

    from rllib_encircle.training.algorithm import STATE_KEY

    with open(sorted(trial.glob("checkpoint_*"))[-1] / "algorithm_state.pkl", "rb") as f:
        state = CurriculumState.from_dict(pickle.load(f)[STATE_KEY])
    assert state.budget_spent[0]["best"]["module_dir"] == "stages/best/stage00_n2_m2_v0.0"
    assert f"best-evaluated module (its update {best_it})" in _results_table(tmp_path / "best")


def test_a_plateau_lowers_the_learning_rate_per_stage_and_a_restore_keeps_it(tmp_path: Path) -> None:
    """Threshold 1.0 on 4 episodes of an untrained policy, an evaluation every update, patience 1.

    Every evaluation that does not beat the stage's best halves the rate (to 1e-4 at least); stage 1 starts
    again at ppo.lr. The rates are replayed from the recorded evaluations with the rule itself, and read
    back from what the learner logged it trained with; an algorithm restored from the last checkpoint
    trains its next update at the rate the run had reached.
    """
    from rllib_encircle.training.curriculum import CurriculumState, judge_plateau
    from rllib_encircle.training.plateau import PlateauRule

    base, floor = 5e-4, 1e-4
    data = {
        **TINY,
        "ppo": {**TINY["ppo"], "lr": base},
        "evaluation": {**TINY["evaluation"], "interval": 1},
        "curriculum": {
            "threshold": 1.0,
            "max_updates": 4,
            "plateau_patience": 1,
            "plateau_lr_factor": 0.5,
            "plateau_min_lr": floor,
            "stages": [{"n_robots": 2}, {"n_robots": 3}],
        },
        "stop": {**TINY["stop"], "iterations": 50},
    }
    done, run_dir, trial, rows = _tune_run(tmp_path, data, "plateau")
    assert sorted(rows) == list(range(1, 9))
    cur = [rows[i]["curriculum"] for i in range(1, 9)]
    assert [c["stage"] for c in cur] == [0] * 4 + [1] * 4
    # Replay: per stage, from ppo.lr and no best, each evaluation's success through the rule.
    rule, expected = PlateauRule(1, 0.5, floor, base), []
    for i in range(1, 9):
        if rows[i]["curriculum"]["updates_in_stage"] == 1:
            replay = CurriculumState()
        judge_plateau(replay, rows[i]["eval"]["success"], rule)
        expected.append(replay.lr if replay.lr is not None else base)
    assert [c["lr"] for c in cur] == pytest.approx(expected)
    before = [base if c["updates_in_stage"] == 1 else expected[k - 1] for k, c in enumerate(cur)]
    assert [c["lr_lowered"] for c in cur] == [a < b for a, b in zip(expected, before, strict=True)]
    assert min(expected) < base, f"no evaluation lowered the rate: {[rows[i]['eval']['success'] for i in rows]}"
    # What the learner trained each update with: the rate in force after the update before it (ppo.lr when
    # a stage starts).
    trained = [rows[i]["learners"][MODULE_ID]["default_optimizer_learning_rate"] for i in range(1, 9)]
    assert trained == pytest.approx(before), (trained, before)
    lines = [line for line in done.stdout.splitlines() if line.startswith("stage")]
    for c, line in zip(cur, lines, strict=True):
        assert ("lr -> " in line) == c["lr_lowered"], line
    table = _results_table(run_dir)
    for stage in (0, 1):
        drops = [f"{c['updates_in_stage']} (to {c['lr']:.1e})" for c in cur if c["lr_lowered"] and c["stage"] == stage]
        words = f"stage {stage} (n = {stage + 2}) at update{'s' if len(drops) > 1 else ''} {', '.join(drops)}"
        assert (words in table) == bool(drops), table
    plot = subprocess.run(
        [
            sys.executable,
            "-m",
            "rllib_encircle.cli",
            "plot",
            str(_phase_dir(run_dir)),
            "--out",
            str(tmp_path / "curve.png"),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert plot.returncode == 0 and (tmp_path / "curve.png").stat().st_size > 10_000, plot.stderr
    # The checkpoint keeps the rate: a restored algorithm trains its next update at it, not at ppo.lr.
    import pickle

    import ray
    from ray.rllib.algorithms.algorithm import Algorithm

    from rllib_encircle.training.algorithm import STATE_KEY
    from rllib_encircle.training.plateau import learning_rates

    last = sorted(trial.glob("checkpoint_*"))[-1]
    with open(last / "algorithm_state.pkl", "rb") as f:
        saved = CurriculumState.from_dict(pickle.load(f)[STATE_KEY])
    assert saved.lr == pytest.approx(expected[-1]) and len(saved.lr_drops) == sum(c["lr_lowered"] for c in cur)
    if expected[-1] == base:
        return  # stage 1 never lowered its rate: nothing to restore (checked above for stage 0 or 1)
    from rllib_encircle.training import rehearsal

    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        rehearsal.register()  # the training env's name, in this Ray session (build_ppo_config does it in a run)
        restored = Algorithm.from_checkpoint(str(last))
        try:
            assert learning_rates(restored) == pytest.approx([expected[-1]])
            after = restored.train()
            assert after["learners"][MODULE_ID]["default_optimizer_learning_rate"] == pytest.approx(expected[-1])
        finally:
            restored.stop()
    finally:
        ray.shutdown()


def _wait_for(predicate, timeout: float, what: str, proc: subprocess.Popen) -> None:
    t0 = time.monotonic()
    while not predicate():
        if proc.poll() is not None:
            raise AssertionError(f"the run ended (rc {proc.returncode}) before {what}")
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.5)


def test_a_killed_run_keeps_the_stage_modules_and_episodes_it_wrote(tmp_path: Path) -> None:
    # No checkpoint before the kill. Update 1 records an episode, and a periodic sync of the working dir
    # (Tune's way) would come then and next 300 s later: stage 0 passes at update 2 (two evaluations in a
    # row), so only a copy made when the files are written puts its module there within the deadline.
    data = {
        **TINY,
        "evaluation": {**TINY["evaluation"], "interval": 1},
        "curriculum": {**TINY["curriculum"], "consecutive": 2, "stages": [{"n_robots": 2 + i % 2} for i in range(100)]},
        "checkpoint_interval": 1000,
        "record": {"enabled": True, "episodes": 1, "interval": 1},
        "stop": {**TINY["stop"], "iterations": 1000},
    }  # 100 stages of 2 updates: the run is far from its end (and its end checkpoint) when it is killed
    config = _write_yaml(tmp_path / "tiny.yaml", data)
    run_dir = tmp_path / "runs" / "killed"
    log = open(tmp_path / "run.log", "w")  # noqa: SIM115 (closed below)
    started = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-m", "rllib_encircle.cli", "train", "--config", str(config), "--out", str(run_dir)],
        stdout=log,
        stderr=subprocess.STDOUT,
        cwd=ROOT,
        start_new_session=True,
    )
    stage = "stage00_n2_m2_v0.0"
    try:

        def stage_and_episode_written() -> bool:
            return bool(list(_phase_dir(run_dir).glob(f"trial_*/stages/{stage}/config.json"))) and bool(
                list(_phase_dir(run_dir).glob(f"trial_*/episodes/train_s000_e{2 * EPISODE_SLOTS:08d}.mcap"))
            )

        _wait_for(stage_and_episode_written, 200, "stage 0's module and update 2's episode in the trial dir", proc)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # no clean-up: whatever is in the trial dir now is what survives
        proc.wait(timeout=30)
        log.close()
    assert time.monotonic() - started < 290, "inside Tune's sync period, so the sync cannot be what wrote them"
    trial = _trial_dir(run_dir)
    assert not list(trial.glob("checkpoint_*")), "the files must not have come with a checkpoint"
    from rllib_encircle.episode_log import read_episode
    from rllib_encircle.policies.learned import load_policy

    assert load_policy(trial / "stages" / stage).module is not None, "the module is whole"
    assert json.loads((trial / "stages" / stage / "config.json").read_text())["stage"] == 0
    assert not [p.name for p in (trial / "stages").iterdir() if p.name.startswith(".")], "no half-copied folder"
    episode = read_episode(trial / "episodes" / f"train_s000_e{2 * EPISODE_SLOTS:08d}.mcap")
    assert episode.meta.policy_kind == "training" and len(episode.scenes) >= 2, "a complete, readable episode"


def test_rllibs_own_validation_refuses_a_phase_before_anything_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A rollout fragment that cannot make the train batch passes our checks; RLlib's own refuses it, named."""
    import ray

    config = _write_yaml(tmp_path / "frag.yaml", {"env_runners": {"rollout_fragment_length": 1000}})
    status, err = _main_exit(capsys, "train", "--config", str(config), "--out", str(tmp_path / "run"))
    last = err.strip().splitlines()[-1]
    assert status == 2 and last.startswith("encircle train: error: phase train: RLlib refuses the PPO config: "), err
    assert "rollout_fragment_length" in last and "Traceback" not in err
    assert not (tmp_path / "run").exists() and not ray.is_initialized()
    with pytest.raises(ValueError, match=r"ppo\.minibatch_size=5000 must be at most ppo\.train_batch_size_per_learner"):
        TrainConfig.from_dict({"ppo": {"minibatch_size": 5000}})
