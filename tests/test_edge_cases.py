"""The simulator and the module stay finite on degenerate layouts: no obstacles, every robot on one spot,
the target in a corner, robots too far apart to hear each other, at n = 2 and at the most robots."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import torch

from rllib_encircle.cli.common import MAX_TEAM
from rllib_encircle.envs.common import action_space, observation_space
from rllib_encircle.models.encircle_module import EncircleRLModule
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.state import WorldState
from rllib_encircle.sim.world import EncircleWorld


def _same_spot(state: WorldState, n: int) -> None:
    state.robot_pos[:] = state.target_pos[:, None, :] + 0.3  # every robot on one point


def _corner(state: WorldState, n: int) -> None:
    state.target_pos[:] = 0.99  # the target in one corner, every robot in the opposite one
    state.robot_pos[:] = -0.99


def _isolated(state: WorldState, n: int) -> None:
    state.robot_pos[:, :n] = np.linspace(-0.95, 0.95, n)[None, :, None]  # spread beyond hearing on a diagonal
    state.robot_vel[:] = 0.0


LAYOUTS: dict[str, Callable[[WorldState, int], None]] = {
    "spawned": lambda state, n: None,
    "same_spot": _same_spot,
    "corner": _corner,
    "isolated": _isolated,
}


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
@pytest.mark.parametrize(("n", "m"), [(2, 0), (2, 4), (8, 0), (8, 4), (MAX_TEAM, 4)])
def test_simulator_and_module_stay_finite_on_edge_cases(layout: str, n: int, m: int) -> None:
    config = EnvConfig(n_robots=n, n_obstacles=m, max_robots=max(8, n), max_obstacles=4)
    world = EncircleWorld(config, num_worlds=3, seed=n * 10 + m)
    world.reset()
    state = world.state.copy()
    LAYOUTS[layout](state, n)
    world.load_state(state)
    module = EncircleRLModule(observation_space=observation_space(config), action_space=action_space(config))
    rng = np.random.default_rng(0)
    obs = world.observe()
    for step in range(5):
        live = world.state.robot_active.reshape(-1)
        rows = {k: torch.as_tensor(v.reshape(-1, *v.shape[2:])[live]) for k, v in obs.items()}
        for key, value in rows.items():
            assert torch.isfinite(value).all(), f"{layout} n={n} m={m} step {step}: observation {key}"
        with torch.no_grad():
            logits = module.forward_inference({"obs": rows})["action_dist_inputs"]
            values = module.compute_values({"obs": rows})
        assert torch.isfinite(logits).all() and torch.isfinite(values).all(), f"{layout} n={n} m={m} step {step}"
        result = world.step(rng.integers(config.n_actions, size=(3, config.max_robots)))
        assert np.isfinite(result.reward).all(), f"{layout} n={n} m={m} step {step}: reward"
        assert np.isfinite(world.state.robot_pos).all() and np.isfinite(world.state.robot_vel).all()
        obs = result.obs


def test_the_largest_team_allowed_spawns_overlap_free_inside_the_arena() -> None:
    """Whole-world redraws almost never succeed beyond about 40 robots; spawn then places one at a time."""
    config = EnvConfig(n_robots=MAX_TEAM, n_obstacles=4, max_robots=MAX_TEAM, max_obstacles=4)
    world = EncircleWorld(config, num_worlds=4, seed=5)
    world.reset()
    s = world.state
    points = np.concatenate([s.robot_pos, s.target_pos[:, None], s.obstacle_pos], axis=1)
    radii = np.array([config.robot_radius] * MAX_TEAM + [config.target_radius] + [config.obstacle_radius] * 4)
    gaps = np.linalg.norm(points[:, :, None] - points[:, None], axis=-1) - radii[:, None] - radii[None]
    gaps[:, np.arange(len(radii)), np.arange(len(radii))] = np.inf
    assert (gaps >= 0).all(), f"overlap of {-gaps.min():.4f} m"
    assert (np.abs(points) <= config.arena_half_size - radii[None, :, None] + 1e-12).all(), "outside the arena"
    assert s.robot_active.sum() == 4 * MAX_TEAM
    again = EncircleWorld(config, num_worlds=4, seed=5)
    again.reset()
    assert np.array_equal(again.state.robot_pos, s.robot_pos), "the same seed spawns the same layouts"
