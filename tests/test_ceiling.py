"""The contact-free ceiling: every ring it finds passes the simulator's own success and contact tests, and it
finds none where geometry forbids one."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rllib_encircle.reports.ceiling import RingGrid, contact_free_ring, layout_ceiling
from rllib_encircle.sim import EncircleWorld, EnvConfig
from rllib_encircle.sim.geometry import team_geometry
from rllib_encircle.sim.reward import encircled, reward_terms
from tests.layouts import layout


def judge(ring: np.ndarray, target: np.ndarray, obstacles: np.ndarray, config: EnvConfig) -> tuple[bool, bool]:
    """(encircled, any contact) of robots standing at ``ring``, by the simulator's own tests."""
    state = layout(ring, target, obstacles if len(obstacles) else None)
    geom = team_geometry(state, config)
    terms = reward_terms(state, geom, config)
    return bool(encircled(state, geom, config)[0]), bool(terms.collided.any())


@pytest.mark.parametrize(("n", "m", "seed"), [(3, 2, 1), (5, 3, 2), (8, 2, 3), (8, 4, 4)])
def test_every_ring_found_is_encircled_and_touches_nothing(n: int, m: int, seed: int) -> None:
    config = EnvConfig(n_robots=n, n_obstacles=m)
    world = EncircleWorld(config, num_worlds=40, seed=seed)
    world.reset()
    state, grid = world.state, RingGrid.build(n, config)
    found = 0
    for b in range(state.num_worlds):
        obstacles = state.obstacle_pos[b][state.obstacle_active[b]]
        ring = contact_free_ring(state.target_pos[b], obstacles, grid, config)
        if ring is None:
            continue
        found += 1
        assert ring.shape == (n, 2)
        assert judge(ring, state.target_pos[b], obstacles, config) == (True, False), f"world {b}"
    assert found >= 30, f"only {found} of 40 layouts had a ring"


def test_an_obstacle_just_inside_the_circle_leaves_eight_robots_no_ring_but_three_one() -> None:
    target, obstacle = np.zeros(2), np.array([[0.2, 0.0]])  # centre 0.04 m inside the 0.24 m circle
    eight, three = EnvConfig(n_robots=8), EnvConfig(n_robots=3)
    assert contact_free_ring(target, obstacle, RingGrid.build(8, eight), eight) is None
    ring = contact_free_ring(target, obstacle, RingGrid.build(3, three), three)
    assert ring is not None and judge(ring, target, obstacle, three) == (True, False)


def test_without_obstacles_every_layout_has_a_ring() -> None:
    found = layout_ceiling(EnvConfig(n_robots=8, n_obstacles=0), layouts=10, seed=0)
    assert (found.possible, found.on_circle) == (10, 0)


def test_encircle_results_ceiling_prints_and_writes_the_shares(tmp_path: Path) -> None:
    out = tmp_path / "ceiling.json"
    args = ["results", "ceiling", "--robots", "8", "--obstacles", "2", "--layouts", "30", "--seed", "5"]
    done = subprocess.run(
        [sys.executable, "-m", "rllib_encircle.cli", *args, "--json", str(out)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    data = json.loads(out.read_text())
    direct = layout_ceiling(EnvConfig(n_robots=8, n_obstacles=2), layouts=30, seed=5).as_dict()
    assert data == {"n_robots": 8, "n_obstacles": 2, "seed": 5, **direct}
    assert f"exists in {100 * direct['contact_free_possible_rate']:.1f} %" in done.stdout
    assert 0.0 < direct["contact_free_possible_rate"] <= 1.0
