"""Task rehearsal in the training env: episodes that replay earlier stages' tasks (no Ray needed)."""

from __future__ import annotations

import math
from collections import Counter

import pytest

from rllib_encircle.envs.rllib_env import EncircleMultiAgentEnv
from rllib_encircle.training.rehearsal import REHEARSAL_KEY, RehearsingEnv, task_dict

EARLIER = [
    {"n_robots": 2, "n_obstacles": 2, "target_speed": 0.0},
    {"n_robots": 3, "n_obstacles": 1, "target_speed": 0.2},
]


def _env(probability: float, tasks: list[dict] | None = None, **fields) -> RehearsingEnv:
    rehearsal = {"tasks": EARLIER if tasks is None else tasks, "probability": probability}
    return RehearsingEnv({"n_robots": 5, "n_obstacles": 2, "reward_scale": 0.1, REHEARSAL_KEY: rehearsal, **fields})


def _episodes(env: RehearsingEnv, count: int, seed: int) -> list[tuple[int, int, float]]:
    """(robots in the observation, obstacles of the episode's task, v_T) of ``count`` episodes."""
    stage = env.task
    out = []
    for i in range(count):
        obs, infos = env.reset(seed=seed if i == 0 else None)
        task = env.episode_task
        assert len(obs) == task.n_robots == len(infos) == len(env.agents)
        assert env.task == stage, "the stage's task stays the default between episodes"
        out.append((len(obs), task.n_obstacles, task.target_speed))
    return out


def test_episodes_draw_earlier_tasks_at_the_rehearsal_rate() -> None:
    draws = Counter(_episodes(_env(0.4), 3000, seed=0))
    assert set(draws) == {(5, 2, 0.0), (2, 2, 0.0), (3, 1, 0.2)}, "each episode runs a whole task"
    sd = math.sqrt(0.4 * 0.6 / 3000)  # binomial standard deviation of the rehearsed fraction
    assert abs(1 - draws[(5, 2, 0.0)] / 3000 - 0.4) < 4 * sd
    assert abs(draws[(2, 2, 0.0)] / 3000 - 0.2) < 4 * math.sqrt(0.2 * 0.8 / 3000), "uniform over earlier tasks"
    assert Counter(_episodes(_env(0.0), 200, seed=0)) == {(5, 2, 0.0): 200}
    assert Counter(_episodes(_env(0.9, tasks=[]), 50, seed=0)) == {(5, 2, 0.0): 50}, "no earlier stage: no draw"


def test_draws_are_seeded_by_the_reset_seed() -> None:
    a, b, c = _episodes(_env(0.5), 60, seed=3), _episodes(_env(0.5), 60, seed=3), _episodes(_env(0.5), 60, seed=4)
    assert a == b and a != c


def test_a_rehearsed_episode_is_the_plain_envs_episode_of_that_task() -> None:
    """Same seed, same task: the same spawn, observations, scaled rewards and unscaled infos."""
    import numpy as np

    env = _env(0.99, tasks=[EARLIER[1]])
    obs, _ = env.reset(seed=11)
    assert env.episode_task.n_robots == 3  # p = 0.99: this seed draws the earlier task
    plain = EncircleMultiAgentEnv({"n_robots": 3, "n_obstacles": 1, "target_speed": 0.2})
    plain_obs, _ = plain.reset(seed=11)
    for agent in plain_obs:
        for key, value in plain_obs[agent].items():
            np.testing.assert_array_equal(obs[agent][key], value)
    actions = dict.fromkeys(plain.agents, 1)
    _, rewards, _, _, infos = env.step(actions)
    _, plain_rewards, _, _, plain_infos = plain.step(actions)
    for agent in plain.agents:
        assert rewards[agent] == pytest.approx(0.1 * plain_rewards[agent])
        assert infos[agent]["reward_terms"] == plain_infos[agent]["reward_terms"]


def test_the_curriculum_moves_the_stage_and_its_rehearsal() -> None:
    env = _env(0.0)
    env.set_task(n_robots=6)
    env.set_rehearsal([*EARLIER, {"n_robots": 5, "n_obstacles": 2, "target_speed": 0.0}], 0.5)
    draws = Counter(n for n, _, _ in _episodes(env, 400, seed=1))
    assert set(draws) == {2, 3, 5, 6} and 150 < draws[6] < 250
    assert task_dict(env.task) == {"n_robots": 6, "n_obstacles": 2, "target_speed": 0.0}
    tasks, probability = env.rehearsal
    assert [task_dict(t) for t in tasks] == [*EARLIER, {"n_robots": 5, "n_obstacles": 2, "target_speed": 0.0}]
    assert probability == 0.5


@pytest.mark.parametrize(
    ("tasks", "probability", "words"),
    [
        (EARLIER, 1.0, ["probability=1.0", "[0, 1)"]),
        (EARLIER, -0.1, ["probability=-0.1", "[0, 1)"]),
        ([{"n_robots": 12}], 0.3, ["rehearsal task [0]", "n_robots=12"]),
        ([{"robots": 3}], 0.3, ["rehearsal task [0]", "robots"]),
    ],
)
def test_bad_rehearsal_is_named(tasks: list[dict], probability: float, words: list[str]) -> None:
    with pytest.raises(ValueError) as err:
        _env(0.0).set_rehearsal(tasks, probability)
    assert all(w in str(err.value) for w in words), str(err.value)
    with pytest.raises(ValueError, match="'tasks' and 'probability'"):
        RehearsingEnv({REHEARSAL_KEY: {"tasks": EARLIER}})
