"""The batched simulator: equivalence with single worlds, determinism, partial reset, observations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rllib_encircle.sim import EncircleWorld, EnvConfig
from rllib_encircle.sim.geometry import team_geometry
from rllib_encircle.sim.observe import observe
from rllib_encircle.sim.reward import reward_terms
from tests.layouts import layout, on_circle


def rollout(world: EncircleWorld, steps: int, seed: int) -> list:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        r = world.step(rng.integers(0, world.config.n_actions, (world.num_worlds, world.config.max_robots)))
        out.append(r)
        done = r.terminated | r.truncated
        if done.any():
            world.reset(done)
    return out


def test_batch_of_64_equals_64_single_worlds():
    cfg = EnvConfig(n_robots=5, n_obstacles=3, target_speed=0.4)
    batch = EncircleWorld(cfg, num_worlds=64, seed=1)
    batch.reset()
    start = batch.state.copy()
    singles = []
    for b in range(64):
        w = EncircleWorld(cfg, num_worlds=1)
        w.load_state(start.select(b))
        singles.append(w)
    rng = np.random.default_rng(2)
    for _ in range(30):
        actions = rng.integers(0, 4, (64, cfg.max_robots))
        rb = batch.step(actions)
        for b, w in enumerate(singles):
            rs = w.step(actions[b : b + 1])
            np.testing.assert_allclose(w.state.robot_pos[0], batch.state.robot_pos[b], rtol=0, atol=1e-12)
            np.testing.assert_allclose(w.state.target_pos[0], batch.state.target_pos[b], rtol=0, atol=1e-12)
            np.testing.assert_allclose(rs.reward[0], rb.reward[b], rtol=0, atol=1e-12)
            assert rs.terminated[0] == rb.terminated[b] and rs.truncated[0] == rb.truncated[b]
            for key, value in rs.obs.items():
                np.testing.assert_allclose(value[0], rb.obs[key][b], rtol=0, atol=1e-6, err_msg=key)


def test_same_seed_same_rollout_and_other_seed_differs():
    cfg = EnvConfig(n_robots=4, n_obstacles=2, target_speed=0.6)
    runs = []
    for seed in (3, 3, 4):
        w = EncircleWorld(cfg, num_worlds=8, seed=seed)
        w.reset()
        runs.append(np.stack([r.obs["robots"] for r in rollout(w, 60, seed=0)]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_masked_partial_reset_touches_only_masked_worlds():
    w = EncircleWorld(EnvConfig(), num_worlds=6, seed=0)
    w.reset()
    w.step(np.zeros((6, 8), int))
    before = w.state.copy()
    mask = np.array([True, False, True, False, False, False])
    w.reset(mask)
    assert (w.state.steps[mask] == 0).all() and (w.state.steps[~mask] == 1).all()
    np.testing.assert_array_equal(w.state.robot_pos[~mask], before.robot_pos[~mask])
    assert not np.allclose(w.state.robot_pos[mask], before.robot_pos[mask])


def test_spawn_places_entities_inside_the_arena_without_overlap():
    cfg = EnvConfig(n_robots=8, n_obstacles=4)
    w = EncircleWorld(cfg, num_worlds=256, seed=5)
    w.reset()
    s = w.state
    pos = np.concatenate([s.robot_pos, s.target_pos[:, None], s.obstacle_pos], axis=1)  # (B, 13, 2)
    radii = np.array([0.05] * 8 + [0.05] + [0.1] * 4)
    assert (np.abs(pos) <= 1.0 - radii[None, :, None] + 1e-12).all()
    dist = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1) + np.eye(13) * 9
    assert (dist >= radii[:, None] + radii[None, :]).all()


def _first_obstacle_off_circle(cfg: EnvConfig, worlds: int, seed: int) -> np.ndarray:
    """(W,) distance from the first obstacle's centre to the rho circle at reset, plus the state."""
    w = EncircleWorld(cfg, num_worlds=worlds, seed=seed)
    w.reset()
    s = w.state
    return np.abs(np.linalg.norm(s.obstacle_pos[:, 0] - s.target_pos, axis=1) - cfg.encircle_radius), s


def test_obstacle_on_circle_places_the_first_obstacle_where_it_blocks_a_slot():
    cfg = EnvConfig(n_robots=8, n_obstacles=2, obstacle_on_circle=1.0)
    off, s = _first_obstacle_off_circle(cfg, 2000, 1)
    band = cfg.blocking_band
    assert band == pytest.approx(0.05 + 0.1 + 0.05)
    assert (off <= band + 1e-12).all(), "every first obstacle lies in the band around the rho circle"
    assert off.max() > 0.9 * band, "both sides of the circle are used"
    # Still a valid layout: inside the arena, no overlap (the second obstacle stays uniform).
    pos = np.concatenate([s.robot_pos, s.target_pos[:, None], s.obstacle_pos[:, :2]], axis=1)  # (B, 11, 2)
    radii = np.array([0.05] * 8 + [0.05] + [0.1] * 2)
    assert (np.abs(pos) <= 1.0 - radii[None, :, None] + 1e-12).all()
    dist = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1) + np.eye(11) * 9
    assert (dist >= radii[:, None] + radii[None, :]).all()
    # The bearing of the obstacle seen from the target is uniform: each quadrant holds about a quarter.
    rel = s.obstacle_pos[:, 0] - s.target_pos
    quadrant = (rel[:, 0] > 0).astype(int) * 2 + (rel[:, 1] > 0)
    assert np.bincount(quadrant, minlength=4).min() > 0.2 * 2000


def test_obstacle_on_circle_mixes_hard_layouts_into_uniform_ones_at_its_rate():
    base = EnvConfig(n_robots=4, n_obstacles=1)
    band = base.blocking_band
    uniform, _ = _first_obstacle_off_circle(base, 4000, 2)
    q = float((uniform <= band).mean())  # chance that a uniform layout is hard
    assert 0.05 < q < 0.3
    mixed, _ = _first_obstacle_off_circle(base.replace(obstacle_on_circle=0.4), 4000, 2)
    assert float((mixed <= band).mean()) == pytest.approx(0.4 + 0.6 * q, abs=0.03)
    # p = 0 draws nothing extra: the seeded layouts are the paper rule's, world for world.
    zero, _ = _first_obstacle_off_circle(base.replace(obstacle_on_circle=0.0), 4000, 2)
    assert np.array_equal(zero, uniform)


def test_set_task_changes_the_next_episodes_only_and_is_validated():
    w = EncircleWorld(EnvConfig(n_robots=2, n_obstacles=0), num_worlds=3, seed=0)
    w.reset()
    w.set_task(n_robots=6, n_obstacles=3, target_speed=0.2)
    assert (w.state.n_active == 2).all()
    w.reset(np.array([True, False, False]))
    assert w.state.n_active.tolist() == [6, 2, 2]
    assert w.state.obstacle_active.sum(1).tolist() == [3, 0, 0] and w.state.target_speed[0] == 0.2
    with pytest.raises(ValueError, match=r"n_robots=9 is out of range \[2, 8\]"):
        w.set_task(n_robots=9)
    with pytest.raises(ValueError, match=r"n_obstacles=5"):
        w.set_task(n_obstacles=5)


def test_time_limit_truncates_and_does_not_terminate():
    cfg = EnvConfig(n_robots=2, n_obstacles=0, noop_action=True, max_steps=7)
    w = EncircleWorld(cfg, num_worlds=1)
    w.load_state(layout([[0.8, 0.8], [-0.8, -0.8]], max_robots=8, max_obstacles=4))
    flags = [w.step(np.full((1, 8), 4)) for _ in range(7)]
    assert [bool(r.truncated[0]) for r in flags] == [False] * 6 + [True]
    assert not any(bool(r.terminated[0]) for r in flags)


def test_encirclement_terminates_the_episode():
    cfg = EnvConfig(n_robots=4, n_obstacles=0, noop_action=True)
    w = EncircleWorld(cfg, num_worlds=1)
    w.load_state(layout(on_circle(4, phase=0.2), max_robots=8, max_obstacles=4))
    r = w.step(np.full((1, 8), 4))  # no-op from rest: the team stays on the circle
    assert r.terminated[0] and r.encircled[0] and not r.truncated[0]


def test_unreachable_robot_rows_are_zero():
    # comm range 0.5, K = 3: on a line 0.45 apart, robot 0 hears 1, 2, 3 and not 4.
    cfg = EnvConfig(n_robots=5, n_obstacles=1, comm_range=0.5)
    state = layout([[-0.9 + 0.45 * k, 0.6] for k in range(5)], target=(0.0, 0.0), obstacles=[[0.9, 0.3]], max_robots=8)
    obs = observe(state, team_geometry(state, cfg), cfg)
    mine = {k: v[0, 0] for k, v in obs.items()}
    assert mine["robot_mask"].tolist() == [1, 1, 1, 1, 0, 0, 0, 0]
    assert (mine["robots"][4] == 0).all() and (mine["obstacles"][4] == 0).all()
    assert (mine["obstacle_mask"][4] == 0).all() and (mine["adjacency"][4] == 0).all()
    assert (mine["adjacency"][:, 4] == 0).all()
    assert mine["adjacency"][0].tolist() == [0, 1, 0, 0, 0, 0, 0, 0]
    assert obs["obstacle_mask"][0, 4, 4, 0] == 1  # robot 4 itself sees the obstacle 0.3 away
    assert obs["robot_mask"][0, 4].tolist() == [0, 1, 1, 1, 1, 0, 0, 0]
    assert mine["self_index"].tolist() == [1, 0, 0, 0, 0, 0, 0, 0]


def test_obstacles_are_sorted_nearest_first_and_limited_to_the_view_range():
    cfg = EnvConfig(n_robots=2, n_obstacles=3, obstacle_view_range=0.6)
    state = layout([[0.0, 0.0], [0.9, 0.9]], target=(-0.9, 0.9), obstacles=[[0.5, 0.0], [0.0, 0.3], [-0.9, -0.9]])
    obs = observe(state, team_geometry(state, cfg), cfg)
    own = obs["obstacles"][0, 0, 0]  # robot 0's own row
    np.testing.assert_allclose(own[:, 2:], [[0.0, 0.3], [0.5, 0.0], [0.0, 0.0]], atol=1e-7)
    assert obs["obstacle_mask"][0, 0, 0].tolist() == [1, 1, 0]


def test_world_frame_observation_recomputes_the_reward():
    cfg = EnvConfig(n_robots=4, n_obstacles=2)
    w = EncircleWorld(cfg, num_worlds=1)
    w.load_state(layout(on_circle(4, radius=0.3, phase=0.1) + 0.05, target=(0.02, 0.0), obstacles=[[0.8, 0.8]]))
    obs = w.observe()
    robots = obs["robots"][0, 0]  # robot 0 hears everyone (all within 1 m)
    target = obs["target"][0, 0]
    radial = np.abs(np.linalg.norm(robots[:4, 2:4] - target[2:4], axis=1) - cfg.encircle_radius)
    terms = reward_terms(w.state, w.geometry, cfg)
    assert -min(radial.mean(), 2.0) == pytest.approx(terms.radius[0], abs=1e-6)
    np.testing.assert_allclose(robots[:4, 4], np.linalg.norm(robots[:4, 2:4] - target[2:4], axis=1), atol=1e-6)


def test_target_frame_is_the_world_frame_shifted():
    cfg_w = EnvConfig(n_robots=3, n_obstacles=2)
    cfg_t = cfg_w.replace(frame="target")
    w = EncircleWorld(cfg_w, num_worlds=4, seed=2)
    w.reset()
    ow = observe(w.state, w.geometry, cfg_w)
    ot = observe(w.state, w.geometry, cfg_t)
    tp = w.state.target_pos[:, None, None, :].astype(np.float32)  # (B, 1, 1, 2)
    rmask = ow["robot_mask"][..., None]
    np.testing.assert_allclose(ot["robots"][..., 2:4], (ow["robots"][..., 2:4] - tp) * rmask, atol=1e-6)
    np.testing.assert_array_equal(ot["target"], ow["target"])
    omask = ow["obstacle_mask"][..., None]
    shifted = (ow["obstacles"][..., 2:4] - tp[:, :, :, None]) * omask
    np.testing.assert_allclose(ot["obstacles"][..., 2:4], shifted, atol=1e-6)


def test_escaping_target_moves_at_its_speed():
    cfg = EnvConfig(n_robots=3, n_obstacles=0, target_speed=0.4)
    w = EncircleWorld(cfg, num_worlds=16, seed=9)
    w.reset()
    start = w.state.target_pos.copy()
    w.step(np.zeros((16, 8), int))
    moved = np.linalg.norm(w.state.target_pos - start, axis=1)
    inner = (np.abs(start) < 0.9).all(axis=1)  # away from the walls, nothing blocks a free step
    np.testing.assert_allclose(moved[inner], 0.4 * 0.1, rtol=1e-9)
    assert math.isclose(float(np.linalg.norm(w.state.target_vel[inner][0])), 0.4, rel_tol=1e-9)
