"""The simulator and the module stay finite on degenerate layouts: no obstacles, every robot on one spot,
the target in a corner, robots too far apart to hear each other, at n = 2 and at the most robots."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import torch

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
@pytest.mark.parametrize(("n", "m"), [(2, 0), (2, 4), (8, 0), (8, 4)])
def test_simulator_and_module_stay_finite_on_edge_cases(layout: str, n: int, m: int) -> None:
    config = EnvConfig(n_robots=n, n_obstacles=m, max_robots=8, max_obstacles=4)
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
