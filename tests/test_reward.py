"""Reward terms (eqs. (5)-(7)) and the encirclement test on states checked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rllib_encircle.sim import EnvConfig
from rllib_encircle.sim.geometry import team_geometry
from rllib_encircle.sim.reward import encircled, reward_terms
from tests.layouts import layout, on_circle


def terms_of(state, cfg=None):
    cfg = cfg or EnvConfig()  # the terms read the team size from the state
    g = team_geometry(state, cfg)
    return reward_terms(state, g, cfg), bool(encircled(state, g, cfg)[0])


@pytest.mark.parametrize(
    ("separation", "expected"),
    [
        (0.08, -2.0),  # gap -0.02 < 0: collision
        (0.1001, 15 * (0.0001 - 0.04)),  # gap just above 0: uncomfortable, not collision
        (0.12, 15 * (0.02 - 0.04)),  # gap 0.02 < D
        (0.14, 0.0),  # gap 0.04 == D: comfortable
        (0.30, 0.0),
    ],
)
def test_collision_term_between_robots(separation, expected):
    terms, _ = terms_of(layout([[0.5, 0.5], [0.5 + separation, 0.5]]))
    np.testing.assert_allclose(terms.collision[0], [expected, expected], atol=1e-12)
    assert terms.collided[0].tolist() == [separation < 0.1] * 2


def test_collision_term_with_an_obstacle_uses_surface_gap():
    # robot radius 0.05 + obstacle radius 0.1: centres 0.17 apart -> gap 0.02 -> 15 * (0.02 - 0.04) = -0.3
    terms, _ = terms_of(layout([[0.0, 0.6], [0.6, -0.6]], obstacles=[[0.17, 0.6]]))
    assert terms.collision[0, 0] == pytest.approx(-0.3)
    assert terms.collision[0, 1] == 0.0
    assert terms.min_gap[0, 0] == pytest.approx(0.02)


def test_radius_and_spacing_terms_for_two_robots():
    # n = 2: d = 2 * 0.24 * sin(pi/2) = 0.48. Errors: radius (0 + 0.1) / 2, spacing |0.58 - 0.48|.
    terms, done = terms_of(layout([[0.24, 0.0], [-0.34, 0.0]]))
    assert terms.radius[0] == pytest.approx(-0.05)
    assert terms.spacing[0] == pytest.approx(-0.1)
    np.testing.assert_allclose(terms.total[0], [-0.15, -0.15])
    assert not done  # robot 1 is 0.1 off the circle


def test_terms_are_clipped_at_two():
    terms, _ = terms_of(layout([[3.0, 0.0], [-3.0, 0.0]]))
    assert terms.radius[0] == -2.0 and terms.spacing[0] == -2.0


def test_absolute_errors_punish_a_team_inside_the_circle():
    # signed errors (eqs. (6), (7) as printed) would be negative here and clip to 0: no signal at all
    paper, _ = terms_of(layout([[0.1, 0.0], [-0.1, 0.0]]))  # inside the rho circle, 0.2 apart (d = 0.48)
    assert paper.radius[0] == pytest.approx(-0.14) and paper.spacing[0] == pytest.approx(-0.28)


@pytest.mark.parametrize("n", [2, 3, 4, 8])
def test_equally_spaced_team_on_the_circle_is_encircled_with_zero_shape_terms(n):
    terms, done = terms_of(layout(on_circle(n, phase=0.3), max_robots=8))
    assert done
    assert terms.radius[0] == pytest.approx(0.0, abs=1e-12) and terms.spacing[0] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(("offset", "expected"), [(0.05, True), (0.0501, False), (-0.05, True), (-0.0501, False)])
def test_radius_tolerance_edge_is_inclusive(offset, expected):
    # n = 2 on a diameter: both robots `offset` off the circle, still 0.48 apart (spacing exact).
    r = 0.24 + offset
    state = layout([[r, 0.0], [-(0.48 - r), 0.0]])
    _, done = terms_of(state)
    assert done is expected


@pytest.mark.parametrize(("chord", "expected"), [(0.43, True), (0.4299, False)])
def test_spacing_tolerance_edge_is_inclusive(chord, expected):
    # n = 2 on the circle, `chord` apart: spacing error 0.48 - chord.
    half = math.asin(chord / 0.48)
    state = layout([[0.24 * math.cos(half), 0.24 * math.sin(half)], [0.24 * math.cos(half), -0.24 * math.sin(half)]])
    _, done = terms_of(state)
    assert done is expected


def test_padding_slots_change_nothing():
    robots = on_circle(3, radius=0.3)
    small, _ = terms_of(layout(robots, obstacles=[[0.7, 0.7]]))
    padded, _ = terms_of(layout(robots, obstacles=[[0.7, 0.7]], max_robots=8, max_obstacles=4))
    np.testing.assert_allclose(padded.total[0, :3], small.total[0])
    assert (padded.total[0, 3:] == 0).all()


def test_contacts_are_split_into_robot_robot_and_robot_obstacle():
    # robots 0 and 1 overlap (0.08 apart, radii 0.05); robot 2 overlaps the obstacle (0.12 apart, 0.05 + 0.1)
    state = layout([[0.5, 0.0], [0.58, 0.0], [-0.5, 0.0]], obstacles=[[-0.5, 0.12]], max_robots=8, max_obstacles=4)
    terms, _ = terms_of(state)
    assert terms.robot_contact[0, :3].tolist() == [True, True, False]
    assert terms.obstacle_contact[0, :3].tolist() == [False, False, True]
    assert terms.robot_gap[0, 0] == pytest.approx(-0.02) and terms.obstacle_gap[0, 2] == pytest.approx(-0.03)
    np.testing.assert_array_equal(terms.collided, terms.robot_contact | terms.obstacle_contact)
    assert not terms.robot_contact[0, 3:].any() and not terms.obstacle_contact[0, 3:].any(), "padding never touches"
    alone, _ = terms_of(layout([[0.5, 0.0], [-0.5, 0.0]]))
    assert np.isinf(alone.obstacle_gap[0]).all() and not alone.obstacle_contact.any(), "no obstacles: no contact"
