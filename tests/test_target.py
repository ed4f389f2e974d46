"""The escape rule (Fig. 5) and the target's motion on hand-built layouts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rllib_encircle.sim import EnvConfig
from rllib_encircle.sim.geometry import team_geometry
from rllib_encircle.sim.target import escape_direction, move_target
from tests.layouts import layout

CFG = EnvConfig()


def polar(angles_deg, radii):
    a = np.radians(angles_deg)
    return np.stack([np.asarray(radii) * np.cos(a), np.asarray(radii) * np.sin(a)], axis=1)


def heading_of(state, seed=0):
    return escape_direction(state, team_geometry(state, CFG), np.random.default_rng(seed))[0]


def test_gap_of_pi_or_more_takes_the_bisector():
    # bearings 0, 90, 180: the largest gap runs from 180 to 360 degrees; its bisector is 270.
    state = layout(polar([0, 90, 180], [0.3, 0.3, 0.3]), max_robots=4)
    np.testing.assert_allclose(heading_of(state), [0.0, -1.0], atol=1e-12)


def test_gap_below_pi_heads_for_the_midpoint_of_its_two_robots():
    # bearings 0, 60, 180, 270: widest gap 120 (60 -> 180). Robots bounding it at radii 0.6 and 0.3:
    # midpoint (0, 0.26) -> heading straight up, not along the 120-degree bisector.
    state = layout(polar([0, 60, 180, 270], [0.3, 0.6, 0.3, 0.3]))
    np.testing.assert_allclose(heading_of(state), [0.0, 1.0], atol=1e-12)


def test_two_robots_flee_through_the_wider_side():
    state = layout(polar([10, 100], [0.5, 0.5]))  # gaps 90 and 270: flee along 100 + 135 = 235 degrees
    expected = [math.cos(math.radians(235)), math.sin(math.radians(235))]
    np.testing.assert_allclose(heading_of(state), expected, atol=1e-12)


def test_ties_are_broken_at_random_among_the_tied_gaps_only():
    state = layout(polar([0, 90, 180, 270], [0.3] * 4))
    seen = {tuple(np.round(heading_of(state, seed), 6)) for seed in range(200)}
    s = round(math.sqrt(0.5), 6)
    assert seen == {(s, s), (-s, s), (-s, -s), (s, -s)}


def test_ties_are_reproducible_with_the_same_seed():
    state = layout(polar([0, 120, 240], [0.4] * 3))
    assert [tuple(heading_of(state, 7))] * 3 == [tuple(heading_of(state, 7)) for _ in range(3)]


def test_target_moves_at_its_speed():
    state = layout(polar([0, 90, 180], [0.3] * 3), target_speed=0.5)
    pos, vel = move_target(state, np.array([[0.0, -1.0]]), CFG)
    np.testing.assert_allclose(pos[0], [0.0, -0.05])
    np.testing.assert_allclose(vel[0], [0.0, -0.5])


def test_stationary_target_does_not_move():
    state = layout(polar([0, 90, 180], [0.3] * 3), target_speed=0.0)
    pos, vel = move_target(state, np.array([[0.0, -1.0]]), CFG)
    assert pos[0].tolist() == [0.0, 0.0] and vel[0].tolist() == [0.0, 0.0]


def test_target_stays_inside_the_arena():
    state = layout([[0.0, 0.5], [0.0, -0.5]], target=(0.94, 0.0), target_speed=1.0)
    pos, vel = move_target(state, np.array([[1.0, 0.0]]), CFG)
    assert pos[0, 0] == pytest.approx(0.95)  # arena half size 1 - target radius 0.05
    assert vel[0, 0] == pytest.approx(0.1)


def test_target_does_not_pass_through_an_obstacle():
    # obstacle 0.16 ahead; clearance 0.05 + 0.1: the 0.05 step is cut to 0.01, onto the obstacle's surface.
    state = layout([[0.0, 0.5], [0.0, -0.5]], obstacles=[[0.16, 0.0]], target_speed=0.5)
    pos, _ = move_target(state, np.array([[1.0, 0.0]]), CFG)
    np.testing.assert_allclose(pos[0], [0.01, 0.0], atol=1e-12)


def test_target_never_enters_an_obstacle_next_to_a_wall():
    # Fleeing down the right wall into an obstacle 0.07 from it: the gap is too narrow to pass.
    cfg = EnvConfig()
    state = layout([[0.0, 0.9], [-0.5, 0.9]], target=(0.95, 0.3), obstacles=[[0.88, 0.0]], target_speed=1.0)
    for _ in range(10):
        pos, _ = move_target(state, np.array([[0.0, -1.0]]), cfg)
        state.target_pos = pos
        assert np.linalg.norm(pos[0] - [0.88, 0.0]) >= 0.15 - 1e-9
        assert (np.abs(pos[0]) <= 0.95 + 1e-12).all()
    assert pos[0, 1] > 0.0  # it stopped above the obstacle instead of passing through


def test_target_slides_around_a_free_obstacle():
    cfg = EnvConfig()
    state = layout([[0.0, 0.9], [-0.5, 0.9]], target=(0.0, 0.3), obstacles=[[0.01, 0.0]], target_speed=1.0)
    for _ in range(12):
        pos, _ = move_target(state, np.array([[0.0, -1.0]]), cfg)
        state.target_pos = pos
        assert np.linalg.norm(pos[0] - [0.01, 0.0]) >= 0.15 - 1e-9
    assert pos[0, 1] < 0.0  # it got past the obstacle
