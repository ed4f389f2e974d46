"""evaluate() on the real simulator: metric ranges, determinism, unbiased episode counting, JSON."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rllib_encircle import evaluation
from rllib_encircle.evaluation import JSON_KEYS, evaluate
from rllib_encircle.policies import RandomPolicy, ScriptedPolicy
from rllib_encircle.sim import EncircleWorld, EnvConfig
from rllib_encircle.sim.geometry import obstacle_on_circle, team_geometry
from rllib_encircle.sim.reward import encircled, reward_terms

CONFIG = EnvConfig(n_robots=3, n_obstacles=1)


@pytest.fixture(scope="module")
def scripted_result() -> evaluation.EvalResult:
    return evaluate(ScriptedPolicy(CONFIG), CONFIG, episodes=37, seed=2, num_worlds=8)


def test_metrics_are_in_range(scripted_result: evaluation.EvalResult) -> None:
    r = scripted_result
    for name in ("success_rate", "collision_free_success_rate", "collision_rate"):
        value = getattr(r, name)
        assert 0.0 <= value <= 1.0, f"{name} should be a fraction, got {value}"
    assert r.collision_free_success_rate <= r.success_rate
    assert 1.0 <= r.mean_episode_length <= CONFIG.max_steps, f"MEL {r.mean_episode_length} outside [1, 50]"
    assert -2.0 - 2 * CONFIG.reward_clip <= r.mean_per_step_reward <= 0.0
    assert r.success_rate > 0.5, "the scripted policy should encircle most n=3 targets"
    assert (r.length[r.success] <= CONFIG.max_steps).all() and (r.length[~r.success] == CONFIG.max_steps).all()


def test_metrics_agree_with_per_episode_arrays(scripted_result: evaluation.EvalResult) -> None:
    r = scripted_result
    assert r.success_rate == pytest.approx(r.success.mean())
    assert r.collision_rate == pytest.approx(r.collided.mean())
    assert r.collision_free_success_rate == pytest.approx((r.success & ~r.collided).mean())
    assert r.mean_episode_length == pytest.approx(r.length[r.success].mean())
    assert r.mean_per_step_reward == pytest.approx(r.per_step_reward.mean())


def test_same_seed_gives_identical_results(scripted_result: evaluation.EvalResult) -> None:
    again = evaluate(ScriptedPolicy(CONFIG), CONFIG, episodes=37, seed=2, num_worlds=8)
    assert again.to_json_dict() == scripted_result.to_json_dict()
    np.testing.assert_array_equal(again.length, scripted_result.length)
    np.testing.assert_array_equal(again.per_step_reward, scripted_result.per_step_reward)
    other = evaluate(ScriptedPolicy(CONFIG), CONFIG, episodes=37, seed=3, num_worlds=8)
    assert not np.array_equal(other.per_step_reward, scripted_result.per_step_reward)


class CountingWorld(EncircleWorld):
    """EncircleWorld that counts the episodes it starts."""

    started = 0

    def reset(self, mask=None, seed=None):
        CountingWorld.started += self.num_worlds if mask is None else int(np.sum(mask))
        return super().reset(mask, seed)


@pytest.mark.parametrize(("episodes", "num_worlds"), [(37, 8), (5, 8), (13, 1)])
def test_counts_started_episodes_exactly(monkeypatch: pytest.MonkeyPatch, episodes: int, num_worlds: int) -> None:
    CountingWorld.started = 0
    monkeypatch.setattr(evaluation, "EncircleWorld", CountingWorld)
    result = evaluate(ScriptedPolicy(CONFIG), CONFIG, episodes=episodes, seed=0, num_worlds=num_worlds)
    assert CountingWorld.started == episodes, f"started {CountingWorld.started} episodes, asked for {episodes}"
    assert result.episodes == episodes and len(result.length) == episodes
    assert (result.length >= 1).all(), "every started episode must run to its end and be recorded"


def test_mpr_and_success_match_a_recomputation_from_the_recorded_episode() -> None:
    config = EnvConfig(n_robots=4, n_obstacles=2)
    result = evaluate(ScriptedPolicy(config), config, episodes=3, seed=4, num_worlds=3, record_first=True)
    states = result.trajectory
    assert len(states) == result.length[0] + 1, "expected the reset state plus one state per step"
    assert all(s.num_worlds == 1 for s in states)
    rewards = []
    for state in states[1:]:
        terms = reward_terms(state, team_geometry(state, config), config)
        rewards.append(terms.total[0, state.robot_active[0]].mean())
    assert result.per_step_reward[0] == pytest.approx(np.mean(rewards))
    final = states[-1]
    assert bool(encircled(final, team_geometry(final, config), config)[0]) == bool(result.success[0])


def test_json_dict_has_exactly_the_documented_keys(scripted_result: evaluation.EvalResult) -> None:
    data = scripted_result.to_json_dict()
    assert (
        set(data)
        == set(JSON_KEYS)
        == {
            "success_rate",
            "collision_free_success_rate",
            "mean_per_step_reward",
            "mean_episode_length",
            "collision_rate",
            "obstacle_on_circle_rate",
            "obstacle_on_circle_success_rate",
            "episodes",
            "collisions",
            "config",
            "faults",
        }
    )
    assert data["config"] == CONFIG.to_dict() and data["episodes"] == 37
    json.dumps(data, allow_nan=False)


def test_no_success_reports_mel_as_none() -> None:
    config = EnvConfig(n_robots=8, n_obstacles=2)
    result = evaluate(RandomPolicy(config, seed=0), config, episodes=4, seed=0)
    assert result.success_rate == 0.0 and math.isnan(result.mean_episode_length)
    assert result.to_json_dict()["mean_episode_length"] is None
    assert "n/a" in result.format_table()


def test_format_table_shows_the_paper_metrics(scripted_result: evaluation.EvalResult) -> None:
    table = scripted_result.format_table()
    for label in ("S%", "MPR", "MEL", "collision %"):
        assert label in table, f"{label!r} missing from\n{table}"
    assert f"{100 * scripted_result.success_rate:.1f}" in table
    names = [line.split("|")[0].strip() for line in table.splitlines() if "|" in line]
    assert names[:5] == ["collision-free S%", "S%", "MPR", "MEL", "collision %"], "the headline figure first"


@pytest.mark.parametrize("bad", [0, -3, 2.5])
def test_rejects_bad_episode_counts(bad) -> None:
    with pytest.raises(ValueError, match="episodes"):
        evaluate(ScriptedPolicy(CONFIG), CONFIG, episodes=bad)


def test_hard_layout_flags_are_those_of_each_episodes_start() -> None:
    config = CONFIG.replace(obstacle_on_circle=0.5)
    # One world per episode: every episode starts at the one reset, whose states a twin world rebuilds.
    result = evaluate(ScriptedPolicy(config), config, episodes=40, seed=3, num_worlds=40)
    twin = EncircleWorld(config, num_worlds=40, seed=3)
    twin.reset()
    assert result.obstacle_on_circle.tolist() == obstacle_on_circle(twin.state, config).tolist()
    assert 0.4 <= result.obstacle_on_circle_rate < 1.0
    hard = result.obstacle_on_circle
    assert result.obstacle_on_circle_success_rate == pytest.approx(result.success[hard].mean())
    # Restarted worlds flag their new episodes: with p = 1 every episode of a 1-obstacle task is hard.
    always = evaluate(ScriptedPolicy(CONFIG), CONFIG.replace(obstacle_on_circle=1.0), episodes=30, seed=0, num_worlds=4)
    assert always.obstacle_on_circle.all() and always.to_json_dict()["obstacle_on_circle_rate"] == 1.0
    never = evaluate(ScriptedPolicy(CONFIG), CONFIG.replace(n_obstacles=0), episodes=6, seed=0, num_worlds=3)
    assert not never.obstacle_on_circle.any() and never.to_json_dict()["obstacle_on_circle_success_rate"] is None


def test_the_collision_breakdown_accounts_for_every_colliding_episode() -> None:
    config = EnvConfig(n_robots=6, n_obstacles=3)
    result = evaluate(RandomPolicy(config, seed=1), config, episodes=60, seed=4, num_worlds=16)
    touched = result.first_contact_step > 0
    assert touched.sum() > 10, "random robots collide: the breakdown has something to count"
    np.testing.assert_array_equal(result.robot_collided | result.obstacle_collided, result.collided)
    np.testing.assert_array_equal(touched, result.collided)
    assert (result.first_contact_step[touched] <= result.length[touched]).all()
    assert (
        np.isnan(result.first_contact_distance[~touched]).all() and (result.first_contact_distance[touched] >= 0).all()
    )
    breakdown = result.to_json_dict()["collisions"]
    assert breakdown["robot_robot_rate"] == pytest.approx(result.robot_collided.mean())
    assert breakdown["first_contact_step"]["median"] == float(np.median(result.first_contact_step[touched]))
    assert 0.0 <= breakdown["first_contact_within_rho_band"] <= 1.0
    free = EnvConfig(n_robots=6, n_obstacles=0)
    alone = evaluate(RandomPolicy(free, seed=1), free, episodes=30, seed=4, num_worlds=10)
    assert alone.to_json_dict()["collisions"]["robot_obstacle_rate"] == 0.0
    assert alone.to_json_dict()["collisions"]["robot_robot_rate"] == pytest.approx(alone.collision_rate)
    assert "robot-obstacle contact %" in result.format_table()
