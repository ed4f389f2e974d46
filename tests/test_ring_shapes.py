"""Rings that straddle an obstacle stay within the success test's tolerances, and the keep-clear controller touches
obstacles on the circle less than the default one."""

from __future__ import annotations

import numpy as np

from rllib_encircle.evaluation import flatten_robots
from rllib_encircle.policies import make_policy
from rllib_encircle.policies.ring_shapes import blocking_obstacle, chord_excess, straddling_rings
from rllib_encircle.policies.scripted import KEEP_CLEAR, ScriptedParams, ScriptedPolicy
from rllib_encircle.reports.ceiling import RingGrid, contact_free_ring
from rllib_encircle.sim import EncircleWorld, EnvConfig, WorldState

RHO = 0.24


def points(angles: np.ndarray, radii: np.ndarray) -> np.ndarray:
    return radii[..., None] * np.stack([np.cos(angles), np.sin(angles)], axis=-1)


def test_chord_excess_is_zero_for_an_even_ring_and_counts_a_stretched_gap() -> None:
    n = 8
    angles = (2 * np.pi * np.arange(n) / n)[None, None]  # (1, C=1, N)
    valid, count = np.ones((1, n), bool), np.array([n])
    d = 2 * RHO * np.sin(np.pi / n)
    low, high = np.array([d - 0.035]), np.array([d + 0.035])
    assert chord_excess(points(angles, np.full((1, 1, n), RHO)), valid, count, low, high)[0, 0] < 1e-12
    stretched = angles.copy()
    stretched[0, 0, 1] += 0.3  # gap 0-1 wider, gap 1-2 narrower
    chords = [
        np.linalg.norm(
            points(stretched, np.full((1, 1, n), RHO))[0, 0, k]
            - points(stretched, np.full((1, 1, n), RHO))[0, 0, k + 1]
        )
        for k in (0, 1)
    ]
    expected = max(chords[0] - high[0], 0) + max(low[0] - chords[1], 0)
    assert (
        abs(chord_excess(points(stretched, np.full((1, 1, n), RHO)), valid, count, low, high)[0, 0] - expected) < 1e-12
    )
    assert expected > 0


def test_the_blocking_obstacle_is_the_one_nearest_the_circle_within_reach() -> None:
    obstacles = np.array([[[0.6, 0.0], [0.0, 0.3]], [[0.6, 0.0], [0.0, 0.9]]])  # rows: one near, none near
    bearing, has = blocking_obstacle(obstacles, np.ones((2, 2), bool), RHO, 0.2)
    assert has.tolist() == [True, False] and abs(bearing[0] - np.pi / 2) < 1e-12


def test_straddling_rings_centre_their_widest_gap_on_the_aim() -> None:
    aim, count = np.array([0.7]), np.array([6])
    angles, radii, real = straddling_rings(aim, count, 8, np.array([0.4]), np.array([0.2]))
    assert angles.shape == radii.shape == (1, 8, 8) and real[0].tolist() == [True] * 6 + [False] * 2
    for c in range(6):
        ring = np.sort(np.mod(angles[0, c, :6], 2 * np.pi))
        gaps = np.diff(np.append(ring, ring[0] + 2 * np.pi))
        widest = int(np.argmax(gaps))
        centre = np.mod(ring[widest] + gaps[widest] / 2, 2 * np.pi)
        assert abs(centre - 0.7) < 1e-9 and abs(gaps[widest] - (2 * np.pi / 6 + 0.4)) < 1e-9
        assert np.count_nonzero(radii[0, c] == 0.2) == 2  # the two slots bounding it


def run_controller(policy: ScriptedPolicy, world: EncircleWorld, state: WorldState) -> tuple[np.ndarray, np.ndarray]:
    """(B,) encircled and (B,) touched an obstacle, over one 50-step episode from ``state``."""
    world.load_state(state)
    obs = world.observe()
    b = state.num_worlds
    done, touched = np.zeros(b, bool), np.zeros(b, bool)
    for _ in range(world.config.max_steps):
        rows = world.state.robot_active & ~done[:, None]
        actions = np.zeros(rows.shape, np.int64)
        actions[rows] = policy.compute_actions(flatten_robots(obs, rows))
        result = world.step(actions)
        obs = result.obs
        touched |= result.terms.obstacle_contact.any(axis=1) & ~done
        done |= result.terminated
    return done, touched


def test_the_keep_clear_controller_encircles_without_touching_an_obstacle_beside_the_circle() -> None:
    # One obstacle 0.33 m from the target: it blocks 49 degrees of the circle, more than eight robots' 45,
    # so every even ring touches it, while a straddling ring does not (the ceiling's search finds one).
    config = EnvConfig(n_robots=8, n_obstacles=1, noop_action=True, fine_actions=True)
    world = EncircleWorld(config, num_worlds=24, seed=5)
    world.reset()
    state = world.state.copy()
    bearing = np.random.default_rng(0).uniform(-np.pi, np.pi, state.num_worlds)
    state.obstacle_pos[:, 0] = state.target_pos + 0.33 * np.stack([np.cos(bearing), np.sin(bearing)], axis=1)
    state.obstacle_pos[:, 0] = np.clip(state.obstacle_pos[:, 0], -0.9, 0.9)
    state.target_pos = state.obstacle_pos[:, 0] - 0.33 * np.stack([np.cos(bearing), np.sin(bearing)], axis=1)
    apart = np.linalg.norm(state.robot_pos - state.obstacle_pos[:, :1], axis=2).min(axis=1) > 0.2  # (B,)
    assert apart.sum() >= 12
    for b in range(3):
        grid = RingGrid.build(8, config)
        assert contact_free_ring(state.target_pos[b], state.obstacle_pos[b, :1], grid, config) is not None
    default_done, default_touched = run_controller(ScriptedPolicy(config), world, state)
    clear_done, clear_touched = run_controller(make_policy("scripted_clear", config), world, state)
    default_cf = (default_done & ~default_touched)[apart].mean()
    clear_cf = (clear_done & ~clear_touched)[apart].mean()
    assert default_touched[apart].mean() > 0.5, default_touched[apart].mean()
    assert clear_touched[apart].mean() < default_touched[apart].mean() - 0.3, (clear_touched, default_touched)
    assert clear_cf > default_cf + 0.3, (clear_cf, default_cf)
    assert ScriptedPolicy(config, ScriptedParams(**KEEP_CLEAR)).params.straddle
