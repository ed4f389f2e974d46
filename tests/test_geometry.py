from __future__ import annotations

import math

import numpy as np

from rllib_encircle.sim import EnvConfig
from rllib_encircle.sim.geometry import bearing_cycle, k_hop_reach, pairwise_distances, team_geometry
from tests.layouts import layout


def test_pairwise_distances_shapes_and_values():
    a = np.array([[[0.0, 0.0], [3.0, 4.0]]])
    b = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, -2.0]]])
    dist = pairwise_distances(a, b)
    assert dist.shape == (1, 2, 3)
    np.testing.assert_allclose(dist[0], [[0, 1, 2], [5, math.hypot(2, 4), math.hypot(3, 6)]])


def test_bearing_cycle_orders_active_robots_and_wraps():
    bearing = np.array([[2.0, -1.0, 0.5, 9.0]])
    active = np.array([[True, True, True, False]])
    order, second, gap, valid = bearing_cycle(bearing, active)
    assert order[0, :3].tolist() == [1, 2, 0]
    assert second[0, :3].tolist() == [2, 0, 1]
    np.testing.assert_allclose(gap[0, :3], [1.5, 1.5, 2 * math.pi - 3.0])
    assert valid[0].tolist() == [True, True, True, False] and gap[0, 3] == -np.inf
    assert math.isclose(gap[0, :3].sum(), 2 * math.pi)


def test_k_hop_reach_on_a_chain():
    n = 5
    adj = np.zeros((1, n, n), bool)
    for i in range(n - 1):
        adj[0, i, i + 1] = adj[0, i + 1, i] = True
    active = np.ones((1, n), bool)
    reach = k_hop_reach(adj, active, hops=3)
    assert reach[0, 0].tolist() == [True, True, True, True, False]
    assert reach[0, 2].all()
    assert k_hop_reach(adj, active, hops=1)[0, 0].tolist() == [True, True, False, False, False]


def test_team_geometry_pairs_and_distances():
    cfg = EnvConfig(n_robots=3, n_obstacles=1)
    state = layout([[0.3, 0.0], [0.0, 0.3], [-0.3, 0.0]], obstacles=[[0.0, -0.5]], max_robots=4, max_obstacles=2)
    g = team_geometry(state, cfg)
    np.testing.assert_allclose(g.target_dist[0, :3], 0.3)
    assert g.target_dist[0, 3] == np.inf and np.isinf(g.robot_dist[0, 0, 0])
    assert g.pair_valid[0].tolist() == [True, True, True, False]
    np.testing.assert_allclose(np.sort(g.pair_dist[0, :3]), [0.3 * 2**0.5, 0.3 * 2**0.5, 0.6])
    np.testing.assert_allclose(g.obstacle_dist[0, 0, 0], math.hypot(0.3, 0.5))
    assert np.isinf(g.obstacle_dist[0, :, 1]).all()
