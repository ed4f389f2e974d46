from __future__ import annotations

import pytest

from rllib_encircle.sim import EnvConfig


def test_defaults_are_the_papers():
    c = EnvConfig()
    assert (c.encircle_radius, c.comfort_distance, c.collision_gain, c.max_steps) == (0.24, 0.04, 15.0, 50)
    assert (c.comm_range, c.comm_hops, c.dt, c.damping, c.action_force, c.max_speed) == (1.0, 3, 0.1, 0.25, 5.0, 1.0)
    assert c.n_actions == 4 and EnvConfig(noop_action=True).n_actions == 5
    assert EnvConfig(noop_action=True, fine_actions=True).n_actions == 9 and c.fine_action_scale == 0.25
    assert c.spacing(4) == pytest.approx(0.24 * 2**0.5)


@pytest.mark.parametrize(
    ("field", "value", "expected"),
    [
        ("n_robots", 1, r"n_robots=1 is out of range \[2, 8\]"),
        ("n_robots", 9, r"n_robots=9 is out of range \[2, 8\]"),
        ("n_obstacles", 5, r"n_obstacles=5 is out of range \[0, 4\]"),
        ("n_obstacles", -1, r"n_obstacles=-1"),
        ("target_speed", -0.1, r"target_speed=-0.1 is out of range"),
        ("comm_range", 0.0, r"comm_range=0.0 is out of range \(0.0, inf\)"),
        ("comm_hops", 0, r"comm_hops=0"),
        ("max_steps", 0, r"max_steps=0"),
        ("damping", 1.5, r"damping=1.5 is out of range \[0.0, 1.0\]"),
        ("frame", "robot", r"frame='robot' is not one of \('world', 'target'\)"),
        ("obstacle_on_circle", 1.2, r"obstacle_on_circle=1.2 is out of range \[0.0, 1.0\]"),
        ("n_robots", 2.5, r"n_robots must be an integer"),
        ("fine_actions", 1, r"fine_actions must be a bool, got 1"),
        ("fine_action_scale", 1.0, r"fine_action_scale=1.0 is out of range \(0.0, 1.0\)"),
        ("fine_action_scale", 0.0, r"fine_action_scale=0.0 is out of range \(0.0, 1.0\)"),
        ("encircle_radius", float("nan"), r"encircle_radius must be finite"),
    ],
)
def test_bad_values_raise_naming_field_and_range(field, value, expected):
    with pytest.raises(ValueError, match=expected):
        EnvConfig(**{field: value})


def test_unknown_keyword_is_an_error():
    with pytest.raises(ValueError, match=r"unknown EnvConfig fields: \['robots'\]"):
        EnvConfig.from_kwargs(robots=3)


def test_replace_validates_again_and_round_trips():
    c = EnvConfig(n_robots=3)
    assert EnvConfig.from_kwargs(**c.to_dict()) == c
    with pytest.raises(ValueError, match="n_robots=12"):
        c.replace(n_robots=12)
    assert c.replace(max_robots=16, n_robots=12).n_robots == 12
