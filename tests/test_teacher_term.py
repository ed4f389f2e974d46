"""The teacher term of the PPO learner: the scripted controller's labels and the loss they add.

``ppo.teacher_coeff`` adds ``coeff x cross-entropy(logits, scripted action)`` to PPO's loss, the labels
computed by the learner on every train batch. Checked here on a learner built without Ray (exact loss
values on hand-made PPO columns), then end to end in a real tiny RLlib run, where a large coefficient
must raise the policy's agreement with the controller.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F  # noqa: N812
from ray.rllib.core.columns import Columns
from ray.rllib.evaluation.postprocessing import Postprocessing

from rllib_encircle.envs.common import action_space, observation_space
from rllib_encircle.policies.scripted import ScriptedParams, ScriptedPolicy, soft_targets
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.world import EncircleWorld
from rllib_encircle.training.config import MODULE_ID, TrainConfig
from rllib_encircle.training.learner import (
    TEACHER_ACTIONS,
    TEACHER_LABELLED,
    TEACHER_TARGETS,
    TEACHER_WEIGHTS,
    EncirclePPOLearner,
    obstacle_rows,
    teacher_actions,
    teacher_costs,
)
from rllib_encircle.training.ppo_config import build_ppo_config


def _robot_obs(n_robots: int, worlds: int = 20, seed: int = 5) -> dict[str, np.ndarray]:
    """Per-robot observations (R = worlds x n_robots) of fresh layouts."""
    world = EncircleWorld(EnvConfig(n_robots=n_robots, n_obstacles=2, frame="target"), num_worlds=worlds, seed=seed)
    obs = world.reset()
    rows = world.state.robot_active
    return {key: value[rows] for key, value in obs.items()}


def _learner(
    teacher_coeff: float, env: dict | None = None, model: dict | None = None, **ppo: object
) -> EncirclePPOLearner:
    cfg = TrainConfig.from_dict(
        {
            "env": {"frame": "target", **(env or {})},
            "model": model or {},
            "ppo": {"teacher_coeff": teacher_coeff, "entropy_coeff": 0.0, **ppo},
            "seed": 3,
        }
    )
    env = cfg.stage_envs()[0]
    learner = build_ppo_config(cfg).build_learner(spaces={MODULE_ID: (observation_space(env), action_space(env))})
    assert isinstance(learner, EncirclePPOLearner)
    return learner


def _ppo_batch(learner: EncirclePPOLearner, obs: dict[str, np.ndarray]) -> tuple[dict, dict]:
    """A batch whose PPO terms are all zero: ratio 1, zero advantages, value targets = the values."""
    module = learner.module[MODULE_ID]
    batch: dict = {Columns.OBS: {k: torch.as_tensor(v) for k, v in obs.items()}}
    fwd_out = module.forward_train(batch)
    logits = fwd_out[Columns.ACTION_DIST_INPUTS].detach()  # (R, n_actions)
    actions = torch.as_tensor(np.random.default_rng(0).integers(0, logits.shape[1], logits.shape[0]))
    batch.update(
        {
            Columns.ACTIONS: actions,
            Columns.ACTION_LOGP: torch.log_softmax(logits, -1).gather(1, actions[:, None])[:, 0],
            Columns.ACTION_DIST_INPUTS: logits,
            Postprocessing.ADVANTAGES: torch.zeros(len(actions)),
            Postprocessing.VALUE_TARGETS: module.compute_values(batch, embeddings=fwd_out[Columns.EMBEDDINGS]).detach(),
            TEACHER_ACTIONS: torch.as_tensor(ScriptedPolicy(learner.teacher.config).compute_actions(obs)),
        }
    )
    return batch, fwd_out


def test_teacher_labels_are_the_controllers_actions_in_any_chunking() -> None:
    obs = _robot_obs(5)
    teacher = ScriptedPolicy(EnvConfig(n_robots=5, frame="target"))
    whole = teacher.compute_actions(obs)
    torch_obs = {k: torch.as_tensor(v) for k, v in obs.items()}
    for chunk in (7, 64, 10_000):
        np.testing.assert_array_equal(teacher_actions(teacher, torch_obs, chunk=chunk), whole)
    assert whole.shape == (100,) and len(np.unique(whole)) > 1, "a real labelling, not one action everywhere"


def test_teacher_term_adds_coeff_times_cross_entropy() -> None:
    obs = _robot_obs(3)
    for coeff in (0.5, 2.0):
        learner = _learner(coeff)
        batch, fwd_out = _ppo_batch(learner, obs)
        config = learner.config.get_config_for_module(MODULE_ID)
        loss = learner.compute_loss_for_module(module_id=MODULE_ID, config=config, batch=batch, fwd_out=fwd_out)
        expected = F.cross_entropy(fwd_out[Columns.ACTION_DIST_INPUTS], batch[TEACHER_ACTIONS])
        assert loss.item() == pytest.approx(coeff * expected.item(), rel=1e-5, abs=1e-7)
        assert expected.item() > 0.1, "an untrained module disagrees with the controller"
        # Only the rows the loss mask keeps (RLlib masks its artificial bootstrap steps).
        mask = torch.arange(len(batch[Columns.ACTIONS])) % 3 == 0
        masked = {**batch, Columns.LOSS_MASK: mask}
        loss = learner.compute_loss_for_module(module_id=MODULE_ID, config=config, batch=masked, fwd_out=fwd_out)
        ce_rows = F.cross_entropy(fwd_out[Columns.ACTION_DIST_INPUTS], batch[TEACHER_ACTIONS], reduction="none")
        assert loss.item() == pytest.approx(coeff * ce_rows[mask].mean().item(), rel=1e-5, abs=1e-7)


def test_without_teacher_the_loss_is_ppos() -> None:
    learner = _learner(0.0)
    assert learner.teacher is None
    batch, fwd_out = _ppo_batch(_learner(1.0), _robot_obs(3))  # same seed: same initial weights
    config = learner.config.get_config_for_module(MODULE_ID)
    loss = learner.compute_loss_for_module(module_id=MODULE_ID, config=config, batch=batch, fwd_out=fwd_out)
    assert abs(loss.item()) < 1e-6, "ratio 1, zero advantages, exact values, no entropy bonus: PPO's loss is 0"


def test_bad_teacher_coeff_names_the_field() -> None:
    with pytest.raises(ValueError, match=r"ppo\.teacher_coeff"):
        TrainConfig.from_dict({"ppo": {"teacher_coeff": -0.1}})


def test_teacher_params_set_the_labelling_controller() -> None:
    learner = _learner(0.5, teacher_params={"approach_rate": 8.0, "herd": False})
    assert learner.teacher is not None
    assert learner.teacher.params == ScriptedParams(approach_rate=8.0, herd=False)
    # Ten steps into moving-target episodes, where the robots are near their slots and the gains matter.
    world = EncircleWorld(EnvConfig(n_robots=4, n_obstacles=2, frame="target", target_speed=0.4), num_worlds=20, seed=1)
    team_obs = world.reset()
    for _ in range(10):
        flat = {k: v.reshape(-1, *v.shape[2:]) for k, v in team_obs.items()}  # (B * N, ...)
        team_obs = world.step(ScriptedPolicy(world.config).compute_actions(flat).reshape(20, -1)).obs
    obs = {k: v[world.state.robot_active] for k, v in team_obs.items()}
    torch_obs = {k: torch.as_tensor(v) for k, v in obs.items()}
    labels = teacher_actions(learner.teacher, torch_obs)
    config = learner.teacher.config
    np.testing.assert_array_equal(
        labels, ScriptedPolicy(config, ScriptedParams(approach_rate=8.0, herd=False)).compute_actions(obs)
    )
    default = ScriptedPolicy(config).compute_actions(obs)
    assert 0 < (labels != default).sum() < len(labels), "the settings change some labels, not all"
    assert _learner(0.5).teacher.params == ScriptedParams(), "no teacher_params: the baseline's controller"


@pytest.mark.parametrize(
    ("params", "words"),
    [
        ({"approach_rat": 8.0}, ["unknown ppo.teacher_params keys", "approach_rat", "approach_rate"]),
        ({"approach_rate": -1.0}, ["ppo.teacher_params.approach_rate=-1.0", "(0.0, inf)"]),
        ({"horizon": 0}, ["ppo.teacher_params.horizon=0", "[1, 5]"]),
        ({"predict_team": "yes"}, ["ppo.teacher_params.predict_team", "bool"]),
    ],
)
def test_bad_teacher_params_name_the_field(params: dict, words: list[str]) -> None:
    with pytest.raises(ValueError) as info:
        TrainConfig.from_dict({"ppo": {"teacher_coeff": 0.5, "teacher_params": params}})
    for word in words:
        assert word in str(info.value)


def _agreement(module: object, obs: dict[str, np.ndarray], labels: np.ndarray) -> float:
    """Share of robot observations where the module's greedy action is the controller's."""
    with torch.no_grad():
        out = module.forward_inference({Columns.OBS: {k: torch.as_tensor(v) for k, v in obs.items()}})  # type: ignore[attr-defined]
    return float((out[Columns.ACTION_DIST_INPUTS].argmax(-1).numpy() == labels).mean())


TEMPERATURES = {"hard": 0.0, "soft": 0.1}


@pytest.fixture(scope="module")
def teacher_runs() -> dict[str, dict]:
    """Three tiny PPO updates with a dominant teacher term, hard and soft (temperature 0.1), one after the
    other in one Ray session (2 CPUs, sampling in the algorithm's process); Ray is shut down after.

    Returns per mode the learner results of each update and the module's greedy agreement with the
    controller on 300 fixed robot observations before and after.
    """
    ray = pytest.importorskip("ray")

    obs = _robot_obs(3, worlds=100, seed=11)
    runs = {}
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        for mode, temperature in TEMPERATURES.items():
            cfg = TrainConfig.from_dict(
                {
                    "env": {"n_robots": 3, "frame": "target"},
                    "ppo": {
                        "teacher_coeff": 20.0,
                        "teacher_temperature": temperature,
                        "lr": 3e-3,
                        "train_batch_size_per_learner": 300,
                        "minibatch_size": 128,
                        "num_epochs": 4,
                    },
                    "env_runners": {"num_env_runners": 0, "num_envs_per_env_runner": 4},
                    "evaluation": {"interval": 0},
                    "record": {"enabled": False},
                    "seed": 1,
                }
            )
            labels = ScriptedPolicy(cfg.stage_envs()[0]).compute_actions(obs)
            algo = build_ppo_config(cfg).build_algo()
            try:
                before = _agreement(algo.get_module(MODULE_ID), obs, labels)
                results = [algo.train()["learners"][MODULE_ID] for _ in range(3)]
                after = _agreement(algo.get_module(MODULE_ID), obs, labels)
            finally:
                algo.stop()
            runs[mode] = {"results": results, "before": before, "after": after}
    finally:
        ray.shutdown()
    return runs


@pytest.mark.parametrize("mode", list(TEMPERATURES))
def test_teacher_term_reaches_the_learner_metrics_and_pulls_toward_the_controller(
    teacher_runs: dict[str, dict], mode: str
) -> None:
    teacher_run = teacher_runs[mode]
    for result in teacher_run["results"]:
        assert 0.0 <= float(result["teacher_agreement"]) <= 1.0, result
        assert float(result["teacher_loss"]) > 0.0, result
    before, after = teacher_run["before"], teacher_run["after"]
    assert after > before + 0.2 and after > 0.6, f"greedy agreement with the controller: {before:.2f} -> {after:.2f}"


def test_obstacle_rows_are_where_hiding_the_obstacles_changes_the_controllers_action() -> None:
    obs = _robot_obs(4, worlds=50)
    teacher = ScriptedPolicy(EnvConfig(n_robots=4, frame="target"))
    labels = teacher_actions(teacher, obs)
    rows = obstacle_rows(teacher, obs, labels)
    blind = {**obs, "obstacle_mask": np.zeros_like(obs["obstacle_mask"])}
    np.testing.assert_array_equal(rows, teacher.compute_actions(blind) != labels)
    assert 0 < rows.sum() < len(rows), "some rows, not all, depend on the obstacles"
    unseen = obs["obstacle_mask"].reshape(len(labels), -1).sum(1) == 0  # no robot in the view sees one
    assert not rows[unseen].any(), "a row whose team sees no obstacle cannot depend on the obstacles"


def test_obstacle_weights_weigh_the_cross_entropy() -> None:
    learner = _learner(1.5)
    batch, fwd_out = _ppo_batch(learner, _robot_obs(3))
    config = learner.config.get_config_for_module(MODULE_ID)
    # Make the cross-entropy differ between rows (a fresh module is near uniform): every other row leans
    # toward its label. PPO's part stays 0 (zero advantages, exact values, no entropy bonus).
    labels = batch[TEACHER_ACTIONS]
    lean = torch.nn.functional.one_hot(labels, fwd_out[Columns.ACTION_DIST_INPUTS].shape[1]).float() * 3.0
    lean[1::2] = 0.0
    leaning = fwd_out[Columns.ACTION_DIST_INPUTS] + lean
    fwd_out = {**fwd_out, Columns.ACTION_DIST_INPUTS: leaning}
    weights = torch.ones(len(labels))
    weights[::4] = 10.0
    loss = learner.compute_loss_for_module(
        module_id=MODULE_ID, config=config, batch={**batch, TEACHER_WEIGHTS: weights}, fwd_out=fwd_out
    )
    ce = F.cross_entropy(fwd_out[Columns.ACTION_DIST_INPUTS], batch[TEACHER_ACTIONS], reduction="none")
    assert loss.item() == pytest.approx(1.5 * (weights * ce).sum().item() / weights.sum().item(), rel=1e-5)
    assert loss.item() != pytest.approx(1.5 * ce.mean().item(), rel=1e-3), "the weights matter"


def test_bad_obstacle_weight_names_the_field() -> None:
    with pytest.raises(ValueError, match=r"ppo\.teacher_obstacle_weight"):
        TrainConfig.from_dict({"ppo": {"teacher_obstacle_weight": 0.0}})


def test_teacher_costs_rank_the_teachers_actions_in_any_chunking() -> None:
    obs = _robot_obs(4)
    teacher = ScriptedPolicy(EnvConfig(n_robots=4, frame="target"))
    whole = teacher_costs(teacher, obs)
    assert whole.shape == (80, teacher.config.n_actions)
    np.testing.assert_array_equal(np.argmin(whole, axis=1), teacher_actions(teacher, obs))
    np.testing.assert_allclose(teacher_costs(teacher, {k: torch.as_tensor(v) for k, v in obs.items()}, chunk=9), whole)


def test_soft_teacher_term_is_the_cross_entropy_toward_the_plan_cost_targets() -> None:
    obs = _robot_obs(3)
    learner = _learner(0.7, teacher_temperature=0.2)
    assert learner.teacher_temperature == 0.2
    batch, fwd_out = _ppo_batch(learner, obs)
    targets = torch.as_tensor(soft_targets(teacher_costs(learner.teacher, obs), 0.2))  # (R, A)
    assert (targets.max(-1).values < 0.99).any(), "some rows are near-ties: a soft target, not one-hot"
    # A fresh module is near uniform, where every target costs log 4: lean each row toward its label.
    lean = F.one_hot(batch[TEACHER_ACTIONS], targets.shape[1]).float() * 3.0
    leaning = fwd_out[Columns.ACTION_DIST_INPUTS] + lean
    fwd_out = {**fwd_out, Columns.ACTION_DIST_INPUTS: leaning}
    config = learner.config.get_config_for_module(MODULE_ID)
    soft = {**batch, TEACHER_TARGETS: targets}
    loss = learner.compute_loss_for_module(module_id=MODULE_ID, config=config, batch=soft, fwd_out=fwd_out)
    log_p = torch.log_softmax(fwd_out[Columns.ACTION_DIST_INPUTS], -1)
    expected = -(targets * log_p).sum(-1).mean()
    assert loss.item() == pytest.approx(0.7 * expected.item(), rel=1e-5, abs=1e-7)
    hard = F.cross_entropy(fwd_out[Columns.ACTION_DIST_INPUTS], batch[TEACHER_ACTIONS])
    assert expected.item() != pytest.approx(hard.item(), rel=1e-3), "the soft target is not the label"
    with pytest.raises(ValueError, match=r"ppo\.teacher_temperature=-0.5 is out of range \[0.0, 100.0\]"):
        TrainConfig.from_dict({"ppo": {"teacher_temperature": -0.5}})


def test_the_teacher_of_a_short_push_run_plans_over_all_nine_actions() -> None:
    learner = _learner(0.5, env={"noop_action": True, "fine_actions": True}, teacher_temperature=0.3)
    assert learner.teacher is not None and learner.teacher.config.n_actions == 9
    obs = _robot_obs(4)
    costs = teacher_costs(learner.teacher, obs)
    assert costs.shape == (80, 9)
    targets = soft_targets(costs, 0.3)  # (R, 9)
    np.testing.assert_allclose(targets.sum(-1), 1.0, rtol=1e-6)
    assert targets[:, 5:].sum(-1).max() > 0.2, "the short pushes carry weight in some rows' targets"
    fwd = learner.module[MODULE_ID].forward_train({Columns.OBS: {k: torch.as_tensor(v) for k, v in obs.items()}})
    assert fwd[Columns.ACTION_DIST_INPUTS].shape == (80, 9), "the module's head has the nine actions too"


def test_teacher_rows_label_a_random_subset_and_the_term_averages_over_it() -> None:
    obs = _robot_obs(4)  # 80 rows
    learner = _learner(0.5, teacher_rows=30, teacher_temperature=0.3)
    assert learner.teacher is not None and learner.teacher_rows == 30
    batch, fwd_out = _ppo_batch(learner, obs)
    learner._label(batch, {k: torch.as_tensor(v) for k, v in obs.items()})
    labelled = batch[TEACHER_LABELLED].numpy()  # (80,) bool
    assert labelled.sum() == 30
    rows = {k: v[labelled] for k, v in obs.items()}
    np.testing.assert_array_equal(batch[TEACHER_ACTIONS].numpy()[labelled], teacher_actions(learner.teacher, rows))
    targets = batch[TEACHER_TARGETS].numpy()  # (80, 4)
    np.testing.assert_allclose(targets[labelled], soft_targets(teacher_costs(learner.teacher, rows), 0.3), rtol=1e-6)
    config = learner.config.get_config_for_module(MODULE_ID)
    loss = learner.compute_loss_for_module(module_id=MODULE_ID, config=config, batch=batch, fwd_out=fwd_out)
    log_p = torch.log_softmax(fwd_out[Columns.ACTION_DIST_INPUTS], -1)[torch.as_tensor(labelled)]  # (30, 4)
    expected = -(torch.as_tensor(targets[labelled]) * log_p).sum(-1).mean()
    assert loss.item() == pytest.approx(0.5 * expected.item(), rel=1e-5, abs=1e-7), "the mean over the 30 rows only"
    # Another batch draws other rows; a batch no larger than teacher_rows is labelled whole.
    again, _ = _ppo_batch(learner, obs)
    learner._label(again, obs)
    assert (again[TEACHER_LABELLED].numpy() != labelled).any()
    whole, _ = _ppo_batch(learner, {k: v[:30] for k, v in obs.items()})
    learner._label(whole, {k: v[:30] for k, v in obs.items()})
    assert TEACHER_LABELLED not in whole
    with pytest.raises(ValueError, match=r"ppo\.teacher_rows=-1 is out of range"):
        TrainConfig.from_dict({"ppo": {"teacher_rows": -1}})
