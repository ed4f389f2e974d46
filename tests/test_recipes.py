"""Recipes: the shipped files in tune_configs/, the recipe format (extends, stage grids, phases, --set), and a
real recipe run of three phases killed with SIGKILL in its second and resumed (this is also the test that a
Tune run killed mid-curriculum resumes at its stage)."""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from rllib_encircle.cli import main
from rllib_encircle.policies.learned import load_policy
from rllib_encircle.policies.scripted import KEEP_CLEAR
from rllib_encircle.training.algorithm import RESTORED_KEY, optimizer_moments
from rllib_encircle.training.config import MODULE_ID, TrainConfig
from rllib_encircle.training.recipe import (
    ImitatePhase,
    RecipeError,
    TrainPhase,
    load_recipe,
    parse_overrides,
    read_yaml,
    recipe_from_data,
    recipe_from_dict,
    resolve_file,
)
from rllib_encircle.training.result_rewind import rewind_result_files
from rllib_encircle.training.state_digest import state_digest

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "tune_configs"
RECIPES = sorted(CONFIGS.glob("*.yaml"))
PAPER_TABLE_I = [2, 3, 4, 5, 6, 7, 8]


def _leaves(data: dict, prefix: str = "") -> dict[str, object]:
    """Dotted leaves of a nested dict: {"ppo.lr": 1e-4, ...}."""
    out: dict[str, object] = {}
    for key, value in data.items():
        if isinstance(value, dict) and value:
            out.update(_leaves(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _train_phases(name: str) -> list[TrainPhase]:
    return [p for p in load_recipe(CONFIGS / f"{name}.yaml").phases if isinstance(p, TrainPhase)]


# ------------------------------------------------------------------------------------------ shipped


def test_the_house_keeps_at_most_ten_recipe_files_and_no_stage_list_twice() -> None:
    files = sorted(CONFIGS.rglob("*.y*ml"))
    assert len(files) <= 10, f"at most 10 files in tune_configs/, got {[str(f) for f in files]}"
    stage_lists = [
        yaml.safe_load(f.read_text()).get("curriculum", {}).get("stages")
        for f in files
        if "stages" in yaml.safe_load(f.read_text()).get("curriculum", {})
    ]
    texts = [json.dumps(s, sort_keys=True) for s in stage_lists]
    assert len(texts) == len(set(texts)), f"a stage list is written twice: {texts}"


@pytest.mark.parametrize("path", RECIPES, ids=lambda p: p.name)
def test_every_recipe_loads_validates_and_round_trips(path: Path) -> None:
    recipe = load_recipe(path)
    assert recipe.title and recipe.phases, f"{path.name}: a title and at least one phase"
    assert recipe_from_dict(json.loads(json.dumps(recipe.to_dict()))) == recipe
    for phase in recipe.phases:
        if isinstance(phase, TrainPhase):
            cfg = phase.config
            assert cfg.evaluation.final_episodes == 500, "every recipe ends with the paper's 500-episode test"
            assert cfg.env.n_obstacles == 2 and cfg.env.frame == "target"


def test_the_paper_recipes_are_the_papers_curricula_with_its_network_and_reward() -> None:
    (t1,) = _train_phases("table1_paper")
    assert [e.n_robots for e in t1.config.stage_envs()] == PAPER_TABLE_I
    assert {e.target_speed for e in t1.config.stage_envs()} == {0.0}
    (t2,) = _train_phases("table2_paper")
    assert [(e.target_speed, e.n_robots) for e in t2.config.stage_envs()] == [
        (v, n) for v in (0.2, 0.4, 0.6) for n in PAPER_TABLE_I
    ]
    (t3,) = _train_phases("table3_paper")
    assert [(e.n_robots, e.target_speed) for e in t3.config.stage_envs()] == [(n, 0.4) for n in (2, 3, 4, 5)]
    for phase in (t1, t2, t3):
        cfg = phase.config
        assert cfg.env.n_actions == 4, "the paper's four pushes"
        assert cfg.model == TrainConfig().model, "the paper's network"
        assert cfg.ppo.teacher_coeff == 0.0 and cfg.curriculum.threshold == 0.9
        assert cfg.evaluation.explore is False, "greedy evaluation, the paper's rule"
    assert t3.restore == "pretrained:table1_paper"


def test_the_best_routes_run_the_papers_team_sizes_from_a_clone() -> None:
    for table, paper in (("table1_best", "table1_paper"), ("table2_best", "table2_paper")):
        best, base = load_recipe(CONFIGS / f"{table}.yaml"), _train_phases(paper)[0]
        assert isinstance(best.phases[0], ImitatePhase) and best.phases[0].restore == "none"
        assert all(p.restore == "previous" for p in best.phases[1:]), "each phase continues the one before"
        last = [p for p in best.phases if isinstance(p, TrainPhase)][-1]
        fastest = max(e.target_speed for e in base.config.stage_envs())
        paper_stages = [(e.n_robots, e.target_speed) for e in base.config.stage_envs() if e.target_speed == fastest]
        assert [(e.n_robots, e.target_speed) for e in last.config.stage_envs()] == paper_stages, table
        assert [p.name for p in best.phases] == ["clone", "curriculum", "n8_best"], table
        clone = best.phases[0]
        assert isinstance(clone, ImitatePhase) and isinstance(last, TrainPhase)
        assert clone.params.teacher_params == last.config.ppo.teacher_params, "the clone's controller is PPO's teacher"
        assert clone.params.model_config["gacm_attention"] == "gatv2" == last.config.model["gacm_attention"]
        assert clone.params.env.n_actions == 9 == last.config.env.n_actions, "the clone is the network PPO continues"
        assert last.keep == "best" and last.config.curriculum.keep_best
        assert last.config.curriculum.metric == "collision_free_success"
        assert last.config.curriculum.start_stage == len(paper_stages) - 1, "the last phase trains at n = 8"
    t1 = load_recipe(CONFIGS / "table1_best.yaml")
    t1_clone, t1_last = t1.phases[0], t1.phases[-1]
    assert isinstance(t1_clone, ImitatePhase) and isinstance(t1_last, TrainPhase)
    assert t1_last.config.ppo.teacher_coeff == 0.5
    t1_teacher = t1_last.config.ppo.teacher_params  # straddling rings included
    assert {k: t1_teacher.get(k) for k in KEEP_CLEAR} == KEEP_CLEAR, "the teacher is --policy scripted_clear"
    assert t1_clone.params.model_config["nearby_hidden"] == 32 == t1_last.config.model["nearby_hidden"]
    t2_last = load_recipe(CONFIGS / "table2_best.yaml").phases[-1]
    assert isinstance(t2_last, TrainPhase)
    teacher = t2_last.config.ppo.teacher_params
    assert teacher["obstacle_contact_weight"] > 0 and teacher["team_physics"], "the contact-pricing teacher"
    t2_clone = load_recipe(CONFIGS / "table2_best.yaml").phases[0]
    assert isinstance(t2_clone, ImitatePhase)
    assert t2_clone.params.model_config["nearby_hidden"] == 32 == t2_last.config.model["nearby_hidden"]
    assert t2_clone.params.teacher_params == teacher and teacher["passing_margin"] == 0.01, "1 cm wide in both"
    t3_clone, t3_train = load_recipe(CONFIGS / "table3_best.yaml").phases
    assert isinstance(t3_clone, ImitatePhase) and isinstance(t3_train, TrainPhase)
    assert t3_clone.params.model_config["nearby_hidden"] == 32 == t3_train.config.model["nearby_hidden"]
    t3_teacher = t3_train.config.ppo.teacher_params
    assert t3_clone.params.teacher_params == t3_teacher and t3_teacher["passing_margin"] == 0.01, "1 cm wide in both"


def test_the_quick_start_is_table_i_cut_to_two_stages() -> None:
    (quick,) = _train_phases("quickstart")
    (table1,) = _train_phases("table1_paper")
    assert [e.n_robots for e in quick.config.stage_envs()] == [2, 3]
    changed = {
        k: v
        for k, v in _leaves(quick.config.to_dict()).items()
        if _leaves(table1.config.to_dict()).get(k) != v and not k.startswith("curriculum.stages")
    }
    assert changed == {
        "env.noop_action": True,
        "ppo.num_epochs": 3,
        "ppo.minibatch_size": 512,
        "evaluation.episodes": 200,
        "curriculum.threshold": 0.92,
        "curriculum.consecutive": 2,
        "curriculum.plateau_patience": 4,
        "curriculum.plateau_floor": 0.5,
        "stop.env_steps": 3_000_000,
        "stop.minutes": 90,
    }


def test_every_shipped_module_card_names_an_existing_recipe() -> None:
    cards = sorted((ROOT / "rllib_encircle" / "pretrained").glob("*/card.json"))
    assert 1 <= len(cards) <= 5
    for card_path in cards:
        card = json.loads(card_path.read_text())
        recipe = load_recipe(ROOT / card["recipe"])
        assert card["command"].startswith(f"encircle train --config {card['recipe']}"), card["command"]
        uses = any(isinstance(p, ImitatePhase) or p.config.ppo.teacher_coeff > 0 for p in recipe.phases)
        assert card["uses_controller"] == uses, f"{card_path}: uses_controller must follow its recipe"


# ------------------------------------------------------------------------------------------- format


def test_yaml_numbers_duplicate_keys_and_empty_files(tmp_path: Path) -> None:
    (tmp_path / "num.yaml").write_text("ppo:\n  lr: 1e-4\n  gamma: .99\nseed: 3\n")
    assert read_yaml(tmp_path / "num.yaml") == {"ppo": {"lr": 1e-4, "gamma": 0.99}, "seed": 3}
    (tmp_path / "dup.yaml").write_text("ppo:\n  lr: 1e-4\n  lr: 2e-4\n")
    with pytest.raises(RecipeError, match=r"dup\.yaml is not valid YAML: duplicate key 'lr' \(line 3\)"):
        read_yaml(tmp_path / "dup.yaml")
    (tmp_path / "empty.yaml").write_text("# nothing\n")
    with pytest.raises(RecipeError, match=r"empty\.yaml is empty"):
        read_yaml(tmp_path / "empty.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n")
    with pytest.raises(RecipeError, match=r"list\.yaml must hold a mapping"):
        read_yaml(tmp_path / "list.yaml")


def test_extends_merges_mappings_and_replaces_lists(tmp_path: Path) -> None:
    (tmp_path / "base.yaml").write_text("ppo: {lr: 0.001, gamma: 0.9}\ncurriculum: {stages: {n_robots: [2, 3]}}\n")
    (tmp_path / "part.yaml").write_text("ppo: {entropy_coeff: 0.0}\n")
    (tmp_path / "top.yaml").write_text("extends: [base.yaml, part.yaml]\nppo: {lr: 0.0002}\n")
    (phase,) = load_recipe(tmp_path / "top.yaml").phases
    assert (phase.config.ppo.lr, phase.config.ppo.gamma, phase.config.ppo.entropy_coeff) == (2e-4, 0.9, 0.0)
    assert [s["n_robots"] for s in phase.config.curriculum.stages] == [2, 3]
    (tmp_path / "loop.yaml").write_text("extends: loop.yaml\n")
    with pytest.raises(RecipeError, match="nested more than"):
        resolve_file(tmp_path / "loop.yaml")


@pytest.mark.parametrize(
    ("data", "overrides", "words"),
    [
        ({"phases": []}, {}, ["phases must be a non-empty list"]),
        ({"phases": [{"name": "a"}]}, {}, ["phase a must have exactly one of train or imitate"]),
        ({"phases": [{"name": "A b", "train": {}}]}, {}, ["phases[0]: name must be a folder name"]),
        ({"phases": [{"name": "a", "train": {}, "restore": "previous"}]}, {}, ["restore: previous", "first phase"]),
        ({"phases": [{"name": "a", "train": {}, "keep": "best"}]}, {}, ["keep: best needs curriculum.keep_best"]),
        ({"phases": [{"name": "a", "imitate": {"epoch": 2}}]}, {}, ["unknown imitate keys ['epoch']"]),
        ({"phases": [{"name": "a", "train": {}, "until_stage": 3}]}, {}, ["until_stage must be a stage index"]),
        ({"phases": [{"name": "a", "train": {"ppo": {"lr": -1}}}]}, {}, ["phase a: ppo.lr=-1"]),
        ({"paper": "table4"}, {}, ["paper must be one of"]),
        ({"curriculum": {"stages": {"n_robots": 3}}}, {}, ["curriculum.stages.n_robots must be a non-empty list"]),
        ({}, {"ppo.lr": -1}, ["argument --set ppo.lr: ppo.lr=-1"]),
        ({}, {"nope.lr": 1}, ["argument --set: 'nope.lr' starts with neither"]),
        ({"phases": [{"name": "a", "imitate": {}}]}, {"a.epochs": 0}, ["argument --set a.epochs: epochs=0"]),
    ],
)
def test_bad_recipes_name_the_file_or_option_and_the_field(data: dict, overrides: dict, words: list[str]) -> None:
    with pytest.raises(RecipeError) as err:
        recipe_from_data(data, "r.yaml", overrides)
    message = str(err.value)
    assert all(w in message for w in words) and "\n" not in message, message


def test_set_overrides_every_train_phase_or_one_by_name() -> None:
    data = {"phases": [{"name": "a", "train": {"ppo": {"lr": 1e-3}}}, {"name": "b", "train": {}}]}
    a, b = recipe_from_data(data, "r.yaml", parse_overrides(["ppo.gamma=0.9", "b.ppo.lr=2e-4"])).phases
    assert (a.config.ppo.lr, a.config.ppo.gamma, b.config.ppo.lr, b.config.ppo.gamma) == (1e-3, 0.9, 2e-4, 0.9)
    with pytest.raises(RecipeError, match="must be KEY=VALUE"):
        parse_overrides(["ppo.lr"])


def test_a_stage_grid_is_every_combination_first_key_outermost() -> None:
    (phase,) = recipe_from_data({"curriculum": {"stages": {"target_speed": [0.2, 0.4], "n_robots": [2, 3]}}}).phases
    assert [(e.target_speed, e.n_robots) for e in phase.config.stage_envs()] == [(0.2, 2), (0.2, 3), (0.4, 2), (0.4, 3)]


# ------------------------------------------------------------------------------------ a real recipe run

TINY_TRAIN = {
    "ppo": {"train_batch_size_per_learner": 200, "minibatch_size": 128, "num_epochs": 1},
    "env_runners": {"num_env_runners": 0, "num_envs_per_env_runner": 2},
    "evaluation": {"interval": 2, "episodes": 4, "final_episodes": 10, "explore": True},
    "curriculum": {"threshold": 0.0, "stages": [{"n_robots": 2}, {"n_robots": 3}, {"n_robots": 4}]},
    "stop": {"iterations": 50, "env_steps": None, "minutes": None},
    "record": {"enabled": False},
    "checkpoint_interval": 1,
    "metrics_window": 10,
    "paper": "table1",
    "title": "tiny",
    "phases": [
        {"name": "clone", "imitate": {"team_sizes": [2], "episodes": 8, "rounds": 1, "epochs": 1}},
        {"name": "first", "train": {}},
        # one update at lr 1e-12 leaves the weights it starts from as they were: the first phase's last module
        {"name": "second", "train": {"ppo": {"lr": 1e-12}, "curriculum": {"start_stage": 2, "max_updates": 1}}},
    ],
}
"""The first train phase: stages pass at updates 2, 4 and 6 (sampled-action evaluations every 2 updates,
threshold 0), so its stage sequence is known in advance; the second trains one update at n = 4."""
EXPECTED_STAGES = [0, 0, 1, 1, 2, 2]
CHECKPOINT_EVERY = 3
"""Checkpoints of the killed run (after updates 3 and 6): a kill after update 4 or 5 makes updates run again."""
SLOW_BATCH = 1000
"""Env steps per update of the killed phase: its updates take seconds, so the kill lands before update 6."""


def _results(trial: Path) -> dict[int, dict]:
    rows = [json.loads(line) for line in (trial / "result.json").read_text().splitlines() if line.strip()]
    return {int(r["training_iteration"]): r for r in rows}


def _cli(*args: str) -> subprocess.CompletedProcess:
    argv = [sys.executable, "-m", "rllib_encircle.cli", "train", *args]
    return subprocess.run(argv, capture_output=True, text=True, cwd=ROOT, timeout=600)


def test_a_recipe_killed_in_its_second_phase_resumes_there_at_its_stage_and_finishes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """SIGKILL (the driver and its Ray, no clean-up) after 4 updates of the first train phase, whose checkpoints
    come every 3; --resume skips the clone, continues that phase at its stage from its last checkpoint (the
    updates after it run again, their old result lines gone), then runs the last phase from it."""
    recipe = tmp_path / "tiny.yaml"
    phases = [dict(phase) for phase in TINY_TRAIN["phases"]]
    phases[1]["train"] = {"ppo": {"train_batch_size_per_learner": SLOW_BATCH}}  # seconds between updates 4 and 6
    recipe.write_text(yaml.safe_dump({**TINY_TRAIN, "checkpoint_interval": CHECKPOINT_EVERY, "phases": phases}))
    run_dir = tmp_path / "run"
    log = open(tmp_path / "first.log", "w")  # noqa: SIM115 (closed below)
    argv = [sys.executable, "-m", "rllib_encircle.cli", "train", "--config", str(recipe), "--out", str(run_dir)]
    # Tune records a checkpoint in the state --resume reads within 1 s (10 s by default: update 3's could be missing)
    env = {**os.environ, "TUNE_GLOBAL_CHECKPOINT_S": "1"}
    proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT, env=env, start_new_session=True)
    deadline = time.monotonic() + 300
    try:
        while True:
            results = list((run_dir / "first").glob("trial_*/result.json"))
            if results and len(results[0].read_text().splitlines()) >= 4:
                break
            assert proc.poll() is None, (tmp_path / "first.log").read_text()[-3000:]
            assert time.monotonic() < deadline, "the first train phase made no 4 updates in 300 s"
            time.sleep(0.1)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # its own process group: the driver and the Ray it started
        proc.wait(timeout=30)
        log.close()
    assert (run_dir / "clone" / "phase.json").is_file(), "the clone finished before the kill"
    assert not (run_dir / "first" / "phase.json").exists() and not (run_dir / "second").exists()
    (trial,) = (run_dir / "first").glob("trial_*")
    before = _results(trial)
    assert len(before) >= 4 and not (trial / "final_test.json").exists()
    saved = {}  # iteration -> the digests of the checkpoint Tune made after it, read from the files
    for checkpoint in trial.glob("checkpoint_*"):  # checkpoint_00000K: after update 3 (K + 1)
        learner = checkpoint / "learner_group" / "learner"
        with contextlib.suppress(OSError, EOFError, pickle.UnpicklingError):  # one cut short by the kill
            module_state = pickle.loads((learner / "rl_module" / MODULE_ID / "module_state.pkl").read_bytes())
            optimizer_state = pickle.loads((learner / "state.pkl").read_bytes())["optimizer"]
            saved[CHECKPOINT_EVERY * (int(checkpoint.name.split("_")[1]) + 1)] = {
                "module_sha256": state_digest(module_state),
                "optimizer_sha256": state_digest(optimizer_moments(optimizer_state)),
            }

    with pytest.raises(SystemExit) as refused:  # in this process: it stops before anything is loaded
        main(["train", "--resume", str(run_dir), "--robots", "3"])
    assert refused.value.code == 2 and "drop --robots" in capsys.readouterr().err
    done = _cli("--resume", str(run_dir))
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "phase 1/3 clone: done before" in done.stdout, done.stdout
    rows = _results(trial)
    assert sorted(rows) == [1, 2, 3, 4, 5, 6], "the first phase resumed and finished its curriculum"
    lines = [json.loads(line) for line in (trial / "result.json").read_text().splitlines() if line.strip()]
    iterations = [line["training_iteration"] for line in lines]
    assert iterations == [1, 2, 3, 4, 5, 6], f"result lines lost or repeated across the kill: {iterations}"
    restored = [row for row in lines if RESTORED_KEY in row]
    assert len(restored) == 1, "exactly one result comes right after a restore (none: Tune's state named no checkpoint)"
    resumed_at = restored[0]["training_iteration"]
    assert restored[0][RESTORED_KEY] == saved[resumed_at - 1], "the learner went on from the checkpoint's state"
    rerun = sorted(i for i in before if i >= resumed_at)
    assert resumed_at == CHECKPOINT_EVERY + 1 and rerun, f"killed after {sorted(before)}: no update ran again"
    print(f"\nkilled after update {max(before)}, resumed at {resumed_at}: updates {rerun} ran again")
    assert [rows[i]["curriculum"]["stage"] for i in range(1, 7)] == EXPECTED_STAGES, "resumed at its stage"
    assert [rows[i]["curriculum"]["updates_in_stage"] for i in range(1, 7)] == [1, 2, 1, 2, 1, 2]
    assert rows[6]["curriculum"]["done"]
    for i in before:  # the updates before the last checkpoint were kept, not run again from scratch
        if i < resumed_at:
            steps_then = before[i]["env_runners"]["num_env_steps_sampled_lifetime"]
            assert rows[i]["env_runners"]["num_env_steps_sampled_lifetime"] == steps_then
    steps = [rows[i]["env_runners"]["num_env_steps_sampled_lifetime"] for i in range(1, 7)]
    assert steps == sorted(steps) and steps[-1] >= 6 * SLOW_BATCH, f"env-step counts continue across the kill: {steps}"
    assert all(rows[i]["eval"]["explore"] is True for i in (2, 4, 6)), "the resumed run keeps its evaluation rule"
    final = json.loads((trial / "final_test.json").read_text())["test"]
    assert final["n_robots"] == 4 and final["explore"] is True
    assert final["greedy"]["episodes"] == final["episodes"] == 10, "the paper's greedy figures beside the sampled"
    stage_configs = [json.loads(p.read_text()) for p in sorted(trial.glob("stages/*/config.json"))]
    assert [c["stage"] for c in stage_configs] == [0, 1, 2] and all(c["explore"] for c in stage_configs)

    clone = json.loads((run_dir / "clone" / "phase.json").read_text())
    first = json.loads((run_dir / "first" / "phase.json").read_text())
    second = json.loads((run_dir / "second" / "phase.json").read_text())
    warm = json.loads((run_dir / "first" / "warm_start.json").read_text())["module_dir"]
    assert warm == str(Path(clone["module"]).resolve()), "the first train phase continued the clone"
    warm = json.loads((run_dir / "second" / "warm_start.json").read_text())["module_dir"]
    assert warm.startswith(first["module"]), "the second phase continued the first phase's last checkpoint"
    source = load_policy(first["module"]).module.state_dict()
    trained = load_policy(second["module"]).module.state_dict()
    for key, value in source.items():  # a fresh module would differ entirely
        assert (trained[key] - value).abs().max() < 1e-6, f"{key}: the second phase did not start from the first's"
    assert (second["updates"], first["updates"]) == (1, 6)
    assert second["test"]["episodes"] == 10 and second["test"]["n_robots"] == 4
    table = (run_dir / "table.md").read_text()
    assert "| second | n = 4, m = 2, v_T = 0 | 1 | 200 |" in table and "| 93.0 |" in table, table  # paper: 93 at n = 4
    assert table.strip() in done.stdout
    assert recipe_from_dict(json.loads((run_dir / "recipe.json").read_text())).phases[2].name == "second"


def test_rewinding_the_result_files_keeps_the_updates_before_the_restored_one(tmp_path: Path) -> None:
    rows = [{"training_iteration": i, "x": i * 10} for i in (1, 2, 3, 4, 5)]
    (tmp_path / "result.json").write_text("".join(json.dumps(r) + "\n" for r in rows) + '{"training_iter')
    (tmp_path / "progress.csv").write_text("x,training_iteration\n" + "".join(f"{i * 10},{i}\n" for i in range(1, 6)))
    with (tmp_path / "result.json").open("a") as logger:  # a logger's handle, as Tune holds it: append mode
        assert rewind_result_files(tmp_path, 4) == 3, "updates 4 and 5 and the line cut by the kill go"
        logger.write(json.dumps({"training_iteration": 4, "x": 41}) + "\n")
    got = [json.loads(line) for line in (tmp_path / "result.json").read_text().splitlines()]
    assert got == [*rows[:3], {"training_iteration": 4, "x": 41}], "the logger's next line lands after update 3"
    assert (tmp_path / "progress.csv").read_text() == "x,training_iteration\n10,1\n20,2\n30,3\n"
    assert rewind_result_files(tmp_path, 9) == 0 and len(got) == 4, "nothing after the restored update: no change"


def test_validating_a_recipe_loads_neither_torch_nor_ray() -> None:
    code = (
        "import sys; from rllib_encircle.training.recipe import load_recipe; "
        "[load_recipe(f'tune_configs/{n}.yaml') for n in ('quickstart', 'table1_best', 'table2_best')]; "
        "print(sorted(m for m in ('torch', 'ray', 'ray.rllib') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]", f"validating a recipe imported {done.stdout.strip()}"


def test_a_run_stopped_with_ctrl_c_is_not_marked_finished_and_resumes_where_it_stopped(tmp_path: Path) -> None:
    """SIGINT (Ctrl-C) to the driver: Tune saves its state and returns early. That must not count as the phase's
    end (no phase.json, no final test, exit status 130 and a line that says --resume), and --resume must continue
    from there: every update once, the curriculum done."""
    recipe = tmp_path / "tiny.yaml"
    recipe.write_text(yaml.safe_dump({**TINY_TRAIN, "phases": [{"name": "first", "train": {}}]}))
    run_dir = tmp_path / "run"
    argv = [sys.executable, "-m", "rllib_encircle.cli", "train", "--config", str(recipe), "--out", str(run_dir)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT,
                            start_new_session=True)  # fmt: skip
    deadline = time.monotonic() + 300
    try:
        while True:
            results = list((run_dir / "first").glob("trial_*/result.json"))
            if results and len(results[0].read_text().splitlines()) >= 2:
                break
            assert proc.poll() is None, "the run ended before it could be interrupted"
            assert time.monotonic() < deadline, "the train phase made no 2 updates in 300 s"
            time.sleep(0.2)
        os.kill(proc.pid, signal.SIGINT)  # the driver only, as `kill -INT`
        output, _ = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
    assert proc.returncode == 130, output[-3000:]
    assert f"continue it with: encircle train --resume {run_dir}\n" in output, output[-3000:]
    assert "Traceback" not in output.split("Stop signal received")[-1], output[-3000:]
    assert not (run_dir / "first" / "phase.json").exists(), "an interrupted phase must not be marked finished"
    (trial,) = (run_dir / "first").glob("trial_*")
    before = _results(trial)
    assert 2 <= len(before) < 6 and not (trial / "final_test.json").exists()
    done = _cli("--resume", str(run_dir))
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    rows = _results(trial)
    assert sorted(rows) == [1, 2, 3, 4, 5, 6], "every update once: none lost, none repeated"
    assert rows[6]["curriculum"]["done"] and (trial / "final_test.json").is_file()
    assert (run_dir / "first" / "phase.json").is_file()
