"""Imitation of the scripted controller: returns, demonstrations, the fit, the module dir, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rllib_encircle.evaluation import evaluate
from rllib_encircle.offline.imitation import (
    ImitationParams,
    build_module,
    collect,
    discounted_returns,
    fit,
    imitate,
    starting_policy,
)
from rllib_encircle.policies.base import hide_obstacles
from rllib_encircle.policies.learned import load_policy
from rllib_encircle.policies.scripted import ScriptedPolicy
from rllib_encircle.sim import EnvConfig

ROOT = Path(__file__).resolve().parents[1]
ENV = EnvConfig(n_robots=2, n_obstacles=1, frame="target")


def test_discounted_returns_stop_at_each_robots_episode_end() -> None:
    # Two worlds of one robot; the second ends after step 1 (not alive at step 2).
    rewards = np.array([[[1.0], [2.0]], [[1.0], [2.0]], [[1.0], [5.0]]])  # (T=3, B=2, N=1)
    alive = np.array([[[True], [True]], [[True], [True]], [[True], [False]]])
    g = discounted_returns(rewards, alive, 0.5)
    assert g[:, 0, 0].tolist() == [1.75, 1.5, 1.0]
    assert g[:, 1, 0].tolist() == [3.0, 2.0, 0.0], "the dead step's reward must not leak into the return"


def test_scripted_demonstrations_are_the_controllers_episodes() -> None:
    demos, success = collect(None, ENV, episodes=12, seed=4, gamma=0.99, reward_scale=0.1)
    # The same episodes as evaluate() runs with one world per episode.
    reference = evaluate(ScriptedPolicy(ENV), ENV, episodes=12, seed=4, num_worlds=12)
    assert success == reference.success_rate
    assert len(demos) == int(reference.length.sum()) * ENV.n_robots, "one row per robot and step"
    assert demos.obs["robots"].shape == (len(demos), ENV.max_robots, 5)
    # Labels are the scripted actions of those very observations.
    assert np.array_equal(ScriptedPolicy(ENV).compute_actions(demos.obs), demos.actions)
    # Returns: the first row of each robot's episode sums the scaled rewards (all negative here).
    assert (demos.returns <= 0).all() and demos.returns.min() > -0.1 * 2 * 4 * 50


def test_fit_learns_the_scripted_actions() -> None:
    demos, _ = collect(None, ENV, episodes=40, seed=0, gamma=0.99, reward_scale=0.1)
    import torch

    module = build_module(ENV, seed=0)
    params = ImitationParams(team_sizes=(2,), epochs=6, minibatch_size=256, env=ENV)
    optimizer = torch.optim.Adam(module.parameters(), lr=params.lr)
    first = fit(
        module,
        demos,
        ImitationParams(team_sizes=(2,), epochs=1, minibatch_size=256, env=ENV),
        optimizer,
        np.random.default_rng(0),
    )
    later = fit(module, demos, params, optimizer, np.random.default_rng(1))
    assert later["action_loss"] < first["action_loss"] and later["value_loss"] < first["value_loss"]
    assert later["agreement"] > 0.4, "well above the 25 % of a uniform guess over four actions"


def test_imitate_writes_a_module_dir_that_eval_and_restore_read(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    out = Path("bc")  # relative, as a user types it
    params = ImitationParams(team_sizes=(2, 3), episodes=10, rounds=2, epochs=1, env=ENV)
    lines: list[str] = []
    summary = imitate(params, out, log=lines.append)
    assert [r["round"] for r in summary["rounds"]] == [0, 1] and len(lines) == 2
    assert summary["rounds"][0]["acting"] == "scripted" and summary["rounds"][1]["acting"] == "module (greedy)"
    assert summary["rounds"][1]["rows"] > summary["rounds"][0]["rows"], "DAgger rounds add to the data"
    saved = json.loads((out / "imitation.json").read_text())
    assert saved["params"]["team_sizes"] == [2, 3] and len(saved["rounds"]) == 2
    assert EnvConfig.from_kwargs(**json.loads((out / "config.json").read_text())["env"]).frame == "target"
    policy = load_policy(out)
    result = evaluate(policy, ENV.replace(n_robots=3), episodes=4, seed=0)
    assert result.episodes == 4 and not list(tmp_path.glob(".*tmp"))


def test_init_continues_from_the_given_weights(tmp_path: Path) -> None:
    first = tmp_path / "first"
    imitate(ImitationParams(team_sizes=(2,), episodes=6, rounds=1, epochs=1, env=ENV), first, log=lambda _: None)
    start = starting_policy(ENV, first)
    weights = {k: v.clone() for k, v in start.module.state_dict().items()}

    def largest_change(path: Path) -> float:
        moved = load_policy(path).module.state_dict()
        return max(float((moved[k] - w).abs().max()) for k, w in weights.items())

    # A learning rate of ~0 leaves the weights where they start: the output is the init's weights, not
    # those of a fresh module of the same seed.
    still = ImitationParams(team_sizes=(3,), episodes=4, rounds=1, epochs=1, lr=1e-12, env=ENV)
    summary = imitate(still, tmp_path / "second", log=lambda _: None, init=start)
    assert summary["init"] == str(first.resolve())
    assert largest_change(tmp_path / "second") < 1e-6
    fresh = imitate(still, tmp_path / "fresh", log=lambda _: None)
    assert fresh["init"] is None
    assert largest_change(tmp_path / "fresh") > 1e-3


def test_init_of_another_action_set_is_refused(tmp_path: Path) -> None:
    imitate(
        ImitationParams(team_sizes=(2,), episodes=4, rounds=1, epochs=1, env=ENV), tmp_path / "m", log=lambda _: None
    )
    assert starting_policy(ENV.replace(noop_action=True), tmp_path / "m").n_actions == 5, "fewer actions: widened"
    imitate(
        ImitationParams(team_sizes=(2,), episodes=4, rounds=1, epochs=1, env=ENV.replace(noop_action=True)),
        tmp_path / "noop",
        log=lambda _: None,
    )
    with pytest.raises(ValueError, match=r"has 5 actions; this task has 4"):
        starting_policy(ENV, tmp_path / "noop")
    with pytest.raises(ValueError, match=r"the task's action set \('custom'\) lacks \['noop'\]"):
        starting_policy(ENV.replace(fine_actions=True), tmp_path / "noop")
    run = [sys.executable, "-m", "rllib_encircle.cli", "imitate", "--out", str(tmp_path / "x"), "--init"]
    world = subprocess.run([*run, str(tmp_path / "m"), "--frame", "world"], capture_output=True, text=True, cwd=ROOT)
    assert world.returncode == 2 and "was trained in the 'target' frame; this task uses --frame 'world'" in world.stderr
    assert "Traceback" not in world.stderr and not (tmp_path / "x").exists()


def test_several_speeds_demonstrate_every_team_size_at_each(tmp_path: Path) -> None:
    params = ImitationParams(team_sizes=(2, 3), target_speeds=(0.0, 0.6), episodes=4, rounds=1, epochs=1, env=ENV)
    summary = imitate(params, tmp_path / "m", log=lambda _: None)
    assert list(summary["rounds"][0]["success_by_task"]) == ["v0 n2", "v0 n3", "v0.6 n2", "v0.6 n3"]
    assert summary["params"]["target_speeds"] == [0.0, 0.6]
    one = ImitationParams(team_sizes=(2, 3), episodes=4, rounds=1, epochs=1, env=ENV.replace(target_speed=0.4))
    assert one.target_speeds == (0.4,), "no speeds given: the env's own"
    rows = imitate(one, tmp_path / "one", log=lambda _: None)["rounds"][0]
    assert list(rows["success_by_task"]) == ["n2", "n3"]
    # The two speeds' data: each task's rows are its own episodes, so two speeds give more rows.
    assert summary["rounds"][0]["rows"] > rows["rows"]


def test_params_are_validated_naming_the_field() -> None:
    with pytest.raises(ValueError, match=r"team_sizes\[1\]=9 is out of range \[2, 8\]"):
        ImitationParams(team_sizes=(2, 9))
    with pytest.raises(ValueError, match=r"rounds=0 is out of range"):
        ImitationParams(rounds=0)
    with pytest.raises(ValueError, match=r"target_speeds\[1\]=11.0 is out of range \[0.0, 10.0\]"):
        ImitationParams(target_speeds=(0.2, 11.0))


def test_cli_help_and_bad_sizes() -> None:
    run = [sys.executable, "-m", "rllib_encircle.cli", "imitate"]
    help_ = subprocess.run([*run, "--help"], capture_output=True, text=True, cwd=ROOT)
    assert help_.returncode == 0 and "DAgger" in help_.stdout and "--rounds" in help_.stdout
    bad = subprocess.run([*run, "--out", "x", "--robots", "2-x"], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and "argument --robots: expected team sizes like 2,3,4 or 2-8" in bad.stderr
    assert "Traceback" not in bad.stderr
    speeds = subprocess.run([*run, "--out", "x", "--target-speed", "0.2,x"], capture_output=True, text=True, cwd=ROOT)
    assert speeds.returncode == 2 and "expected speeds like 0.4 or 0.2,0.4,0.6" in speeds.stderr
    missing = subprocess.run([*run, "--out", "x", "--init", "no/such/dir"], capture_output=True, text=True, cwd=ROOT)
    assert missing.returncode == 2 and "--init:" in missing.stderr and "no/such/dir" in missing.stderr
    assert "Traceback" not in missing.stderr


def test_model_config_of_a_fresh_clone_is_validated_and_used(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no_such_size"):
        ImitationParams(model_config={"no_such_size": 3})
    params = ImitationParams(team_sizes=(2,), episodes=4, rounds=1, epochs=1, model_config={"obstacles_relative": True})
    imitate(params, tmp_path / "clone", log=lambda _line: None)
    assert load_policy(tmp_path / "clone").module.model_config["obstacles_relative"] is True


def test_cli_refuses_obstacles_relative_with_init() -> None:
    run = [sys.executable, "-m", "rllib_encircle.cli", "imitate", "--out", "x", "--obstacles-relative"]
    stage = "rllib_encircle/pretrained/table3_paper"
    bad = subprocess.run([*run, "--init", stage], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and "only for a fresh module" in bad.stderr


def test_avoidance_rows_are_where_hiding_the_obstacles_changes_the_label() -> None:
    env = EnvConfig(n_robots=2, n_obstacles=2, frame="target", target_speed=0.4)
    plain, _ = collect(None, env, episodes=30, seed=2, gamma=0.99, reward_scale=0.1)
    marked, _ = collect(None, env, episodes=30, seed=2, gamma=0.99, reward_scale=0.1, find_avoidance=True)
    assert not plain.avoid.any(), "not asked: nothing marked"
    np.testing.assert_array_equal(marked.actions, plain.actions)
    expert = ScriptedPolicy(env)
    np.testing.assert_array_equal(marked.avoid, expert.compute_actions(hide_obstacles(marked.obs)) != marked.actions)
    assert 0.01 < marked.avoid.mean() < 0.2, f"the controller's rare avoidance steps, got {marked.avoid.mean():.3f}"


def test_obstacle_weight_fits_the_avoidance_rows_better() -> None:
    import torch

    env = EnvConfig(n_robots=2, n_obstacles=2, frame="target", target_speed=0.4)
    demos, _ = collect(None, env, episodes=60, seed=0, gamma=0.99, reward_scale=0.1, find_avoidance=True)
    stats = {}
    for weight in (1.0 + 1e-9, 30.0):  # 1 + eps: the same fit, reporting the avoidance agreement
        module = build_module(env, {"obstacles_relative": True, "obstacle_position_scale": 10.0}, seed=0)
        params = ImitationParams(team_sizes=(2,), epochs=15, minibatch_size=256, env=env, obstacle_weight=weight)
        optimizer = torch.optim.Adam(module.parameters(), lr=params.lr)
        stats[weight] = fit(module, demos, params, optimizer, np.random.default_rng(0))
    even, weighted = stats[1.0 + 1e-9], stats[30.0]
    assert even["obstacle_rows"] == weighted["obstacle_rows"] == pytest.approx(demos.avoid.mean())
    assert weighted["obstacle_agreement"] > even["obstacle_agreement"] + 0.1, (even, weighted)
    with pytest.raises(ValueError, match=r"obstacle_weight=0.0 is out of range \(0.0, 1000.0\]"):
        ImitationParams(obstacle_weight=0.0)


def test_cli_model_options_build_the_fresh_module(tmp_path: Path) -> None:
    run = [sys.executable, "-m", "rllib_encircle.cli", "imitate", "--robots", "2", "--episodes", "3", "--rounds", "1"]
    out = tmp_path / "wide"
    options = ["--model", "process_hidden=48", "--model", "head_hidden=64", "--obstacles-relative"]
    ok = subprocess.run([*run, "--epochs", "1", "--out", str(out), *options], capture_output=True, text=True, cwd=ROOT)
    assert ok.returncode == 0, ok.stderr
    built = load_policy(out).module.model_config
    assert (built["process_hidden"], built["head_hidden"], built["obstacles_relative"]) == (48, 64, True)
    bad = subprocess.run(
        [*run, "--out", str(tmp_path / "x"), "--model", "no_such_size=3"], capture_output=True, text=True, cwd=ROOT
    )
    assert bad.returncode == 2 and "--model: " in bad.stderr and "no_such_size" in bad.stderr
    assert "Traceback" not in bad.stderr
    stage = "rllib_encircle/pretrained/table3_paper"
    refused = subprocess.run(
        [*run, "--out", "x", "--model", "process_hidden=48", "--init", stage], capture_output=True, text=True, cwd=ROOT
    )
    assert refused.returncode == 2 and "only for a fresh module" in refused.stderr


def test_teacher_params_label_with_that_controller() -> None:
    from rllib_encircle.policies.scripted import ScriptedParams

    moving = ENV.replace(target_speed=0.4)
    fast = ScriptedParams.from_dict({"approach_rate": 8.0})
    default, _ = collect(None, moving, episodes=10, seed=3, gamma=0.99, reward_scale=0.1)
    labelled, _ = collect(None, moving, episodes=10, seed=3, gamma=0.99, reward_scale=0.1, teacher=fast)
    # its own episodes, labelled by itself: the labels are that controller's actions on those observations
    assert np.array_equal(ScriptedPolicy(moving, fast).compute_actions(labelled.obs), labelled.actions)
    assert not np.array_equal(ScriptedPolicy(moving).compute_actions(labelled.obs), labelled.actions)
    assert len(default) != len(labelled) or not np.array_equal(default.actions, labelled.actions)
    assert ImitationParams(teacher_params={"approach_rate": 8}).teacher_params == {"approach_rate": 8}
    with pytest.raises(ValueError, match=r"teacher_params\.approach_rate"):
        ImitationParams(teacher_params={"approach_rate": -1.0})
    with pytest.raises(ValueError, match=r"unknown teacher_params keys: \['no_such'\]"):
        ImitationParams(teacher_params={"no_such": 1})


def test_cli_scripted_param_reaches_the_summary_and_bad_ones_name_the_option(tmp_path: Path) -> None:
    run = [sys.executable, "-m", "rllib_encircle.cli", "imitate", "--robots", "2", "--episodes", "3", "--rounds", "1"]
    out = tmp_path / "fast"
    ok = subprocess.run(
        [*run, "--epochs", "1", "--out", str(out), "--scripted-param", "approach_rate=8"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert ok.returncode == 0, ok.stderr
    summary = json.loads((out / "imitation.json").read_text())
    assert summary["params"]["teacher_params"] == {"approach_rate": 8}
    bad = subprocess.run(
        [*run, "--out", str(tmp_path / "x"), "--scripted-param", "horizon=9"], capture_output=True, text=True, cwd=ROOT
    )
    assert bad.returncode == 2 and "--scripted-param.horizon" in bad.stderr and "Traceback" not in bad.stderr


def test_soft_targets_follow_the_plan_costs() -> None:
    from rllib_encircle.policies.scripted import soft_targets

    demos, _ = collect(None, ENV, episodes=6, seed=5, gamma=0.99, reward_scale=0.1)
    assert demos.costs.shape == (len(demos), ENV.n_actions)
    np.testing.assert_array_equal(np.argmin(demos.costs, axis=1), demos.actions)  # the label is the cheapest
    cold, warm = soft_targets(demos.costs, 1e-4), soft_targets(demos.costs, 0.3)
    np.testing.assert_allclose(cold.sum(1), 1.0, rtol=1e-6)
    assert (cold[np.arange(len(demos)), demos.actions] > 0.999).mean() > 0.99, "cold: the label, one-hot"
    assert (warm.argmax(1) == demos.actions).all() and (warm.max(1) < cold.max(1) + 1e-6).all()
    with pytest.raises(ValueError, match=r"label_temperature=-1.0 is out of range \[0.0, 100.0\]"):
        ImitationParams(label_temperature=-1.0)


def test_label_temperature_spreads_the_fitted_policy_over_near_ties() -> None:
    import torch

    demos, _ = collect(None, ENV, episodes=30, seed=0, gamma=0.99, reward_scale=0.1)
    entropy = {}
    for temperature in (0.0, 1e-4, 100.0):
        module = build_module(ENV, seed=0)
        params = ImitationParams(team_sizes=(2,), epochs=10, minibatch_size=128, env=ENV, label_temperature=temperature)
        optimizer = torch.optim.Adam(module.parameters(), lr=params.lr)
        fit(module, demos, params, optimizer, np.random.default_rng(0))
        with torch.no_grad():
            logits = module.forward_inference({"obs": {k: torch.from_numpy(v) for k, v in demos.obs.items()}})
        p = torch.softmax(logits["action_dist_inputs"], -1)
        entropy[temperature] = float(-(p * p.clamp_min(1e-12).log()).sum(-1).mean())
    assert entropy[1e-4] == pytest.approx(entropy[0.0], abs=0.02), "a cold target is the hard label"
    # a hot target is nearly uniform over the four actions: the fit moves toward log 4 = 1.386
    assert entropy[100.0] > 1.38 and entropy[0.0] < 1.2, entropy


def test_a_clone_with_short_pushes_keeps_its_nine_actions_through_eval(tmp_path: Path) -> None:
    env = ENV.replace(noop_action=True, fine_actions=True)
    demos, success = collect(None, env, episodes=8, seed=1, gamma=0.99, reward_scale=0.1)
    # The controller plans over all nine actions and uses the short pushes (5-8) to settle on its slot.
    assert demos.actions.max() <= 8 and np.isin(demos.actions, [5, 6, 7, 8]).mean() > 0.05
    assert success >= 0.75
    cli = [sys.executable, "-m", "rllib_encircle.cli"]
    out = str(tmp_path / "m")
    task = ["--robots", "2", "--obstacles", "1", "--episodes", "3"]
    made = subprocess.run(
        [*cli, "imitate", "--out", out, *task, "--rounds", "1", "--epochs", "1", "--actions", "fine"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert made.returncode == 0, made.stderr
    assert load_policy(out).n_actions == 9
    assert EnvConfig.from_kwargs(**json.loads((tmp_path / "m" / "config.json").read_text())["env"]).action_set == "fine"
    # encircle eval reads the action set from the module's config.json: no flag needed; a contrary one is refused.
    done = subprocess.run([*cli, "eval", "--checkpoint", out, *task], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    wrong = subprocess.run(
        [*cli, "eval", "--checkpoint", out, *task, "--actions", "noop"], capture_output=True, text=True, cwd=ROOT
    )
    assert (
        wrong.returncode == 2
        and "argument --actions: the checkpoint was trained with 'fine' actions, not 'noop'" in (wrong.stderr)
    )
    with pytest.raises(ValueError, match=r"has 9 actions; this task has 5"):
        starting_policy(ENV.replace(noop_action=True), out)
