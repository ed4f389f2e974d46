"""MPE double-integrator dynamics: damping, action force, speed clip, soft contacts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rllib_encircle.sim import EnvConfig
from rllib_encircle.sim.geometry import team_geometry
from rllib_encircle.sim.physics import action_forces, action_table, contact_forces, step_robots
from tests.layouts import layout

CFG = EnvConfig()
FAR = [[0.8, 0.8]]  # a second robot well away from the first


def step_one(robot_vel, action, cfg=CFG):
    state = layout([[0.0, -0.5], *FAR], robot_vel=[robot_vel, [0.0, 0.0]])
    pos, vel = step_robots(state, team_geometry(state, cfg), np.array([[action, 0]]), cfg)
    return pos[0, 0], vel[0, 0]


def test_damping_and_action_force():
    # v' = 0.75 * (0.4, 0) + 5 / 1 * 0.1 * (0, 1) = (0.3, 0.5); p' = p + 0.1 v'
    pos, vel = step_one([0.4, 0.0], 2)
    np.testing.assert_allclose(vel, [0.3, 0.5])
    np.testing.assert_allclose(pos, [0.03, -0.45])


@pytest.mark.parametrize(("action", "direction"), [(0, [1, 0]), (1, [-1, 0]), (2, [0, 1]), (3, [0, -1])])
def test_each_action_pushes_along_its_axis(action, direction):
    _, vel = step_one([0.0, 0.0], action)
    np.testing.assert_allclose(vel, 0.5 * np.array(direction))


def test_noop_action_only_damps():
    _, vel = step_one([0.4, -0.2], 4, EnvConfig(noop_action=True))
    np.testing.assert_allclose(vel, [0.3, -0.15])


def test_noop_is_rejected_without_the_option():
    with pytest.raises(ValueError, match=r"actions must be in \[0, 3\]"):
        step_one([0.0, 0.0], 4)


def test_speed_is_clipped_along_the_velocity():
    _, vel = step_one([1.0, 0.0], 0)  # 0.75 + 0.5 = 1.25 -> 1.0
    np.testing.assert_allclose(vel, [1.0, 0.0])
    _, vel = step_one([0.8, 0.8], 0)  # (1.1, 0.6) -> unit length, same direction
    assert math.hypot(*vel) == pytest.approx(1.0)
    assert vel[1] / vel[0] == pytest.approx(0.6 / 1.1)


def test_soft_contact_pushes_overlapping_robots_apart_symmetrically():
    # centres 0.09 apart, radii 0.05: penetration ~0.01 -> force ~100 * 0.01 = 1 N each, opposite.
    state = layout([[0.0, 0.0], [0.09, 0.0]], target=(-0.8, -0.8))
    f = contact_forces(state, team_geometry(state, CFG), CFG)[0]
    expected = 100 * 0.001 * np.logaddexp(0, 0.01 / 0.001)
    np.testing.assert_allclose(f, [[-expected, 0.0], [expected, 0.0]], rtol=1e-9)


def test_obstacles_and_the_target_push_robots_and_far_entities_do_not():
    state = layout([[0.0, 0.14], [0.5, 0.0]], target=(0.0, 0.05), obstacles=[[0.64, 0.0]])
    f = contact_forces(state, team_geometry(state, CFG), CFG)[0]
    assert f[0, 1] > 0.9 and abs(f[0, 0]) < 1e-12  # target below robot 0, 0.01 overlap
    assert f[1, 0] < -0.9 and abs(f[1, 1]) < 1e-12  # obstacle right of robot 1, 0.01 overlap
    far = layout([[0.0, 0.5], [0.5, 0.0]], obstacles=[[-0.5, -0.5]])
    assert np.abs(contact_forces(far, team_geometry(far, CFG), CFG)).max() == 0.0


def _rest_displacement(pushes: list[int], steps: int = 120) -> float:
    """x displacement of a robot that starts at rest, takes ``pushes`` (+1: +x, -1: -x, 0: none), then
    coasts until it stops; the other robot is far away."""
    action = {1: 0, -1: 1, 0: 4}
    return _rest_x([action[push] for push in pushes], EnvConfig(noop_action=True), steps)


@pytest.mark.parametrize(
    ("pushes", "metres"),
    [([1], 0.2), ([1, -1], 0.0), ([1, 0, 0, -1], 0.0), ([1, 1], 0.4), ([1, -1, 1], 0.2), ([1, 1, 1], 0.5375)],
)
def test_below_the_speed_limit_robots_come_to_rest_on_a_0_2_m_lattice(pushes, metres):
    # Each push adds F dt / m = 0.5 m/s, which damping turns into F dt^2 / (m * damping) = 0.2 m of travel
    # whatever the timing, as long as the speed stays under 1 m/s. Three pushes in a row hit the clip
    # (0.5, 0.875, 1.156 -> 1.0), and only then does the rest position leave the lattice: 0.05 + 0.0875
    # + 0.1 + 0.3 (coasting at 1.0 m/s) = 0.5375. A team that must hold every robot within 0.05 m of
    # its slot therefore passes through the slots rather than parking on them (docs/results.md).
    assert _rest_displacement(pushes) == pytest.approx(metres, abs=1e-6)


FINE_CFG = EnvConfig(noop_action=True, fine_actions=True)  # 0-3 full pushes, 4 no-op, 5-8 quarter pushes


def _rest_x(actions: list[int], cfg: EnvConfig, steps: int = 120) -> float:
    """x of a robot that starts at rest at x = 0, takes ``actions`` (indices of ``cfg``), then coasts (the
    no-op) until it stops."""
    pos, vel = np.array([0.0, -0.5]), np.zeros(2)
    for t in range(steps):
        action = actions[t] if t < len(actions) else 4
        state = layout([pos.tolist(), *FAR], robot_vel=[vel.tolist(), [0.0, 0.0]])
        new_pos, new_vel = step_robots(state, team_geometry(state, cfg), np.array([[action, 4]]), cfg)
        pos, vel = new_pos[0, 0], new_vel[0, 0]
    assert abs(vel[0]) < 1e-8, "the robot has come to rest"
    return float(pos[0])


def test_the_action_table_lists_full_pushes_then_the_noop_then_short_pushes():
    np.testing.assert_allclose(action_table(CFG), [[5, 0], [-5, 0], [0, 5], [0, -5]])
    np.testing.assert_allclose(
        action_table(FINE_CFG),
        [[5, 0], [-5, 0], [0, 5], [0, -5], [0, 0], [1.25, 0], [-1.25, 0], [0, 1.25], [0, -1.25]],
    )
    no_noop = EnvConfig(fine_actions=True, fine_action_scale=0.5)
    assert no_noop.n_actions == 8 and FINE_CFG.n_actions == 9
    np.testing.assert_allclose(action_table(no_noop)[4:], [[2.5, 0], [-2.5, 0], [0, 2.5], [0, -2.5]])


def test_inactive_robots_get_no_force_whatever_the_action_set():
    # Without the no-op, index 4 is a short push; an inactive robot must still get zero force.
    cfg = EnvConfig(fine_actions=True)
    active = np.array([[True, False]])
    forces = action_forces(np.array([[5, 99]]), active, cfg)
    np.testing.assert_allclose(forces, [[[-1.25, 0.0], [0.0, 0.0]]])
    with pytest.raises(ValueError, match=r"actions must be in \[0, 8\]"):
        step_one([0.0, 0.0], 9, FINE_CFG)


@pytest.mark.parametrize(
    ("actions", "metres"),
    [([5], 0.05), ([6], -0.05), ([0, 6], 0.15), ([5, 5, 5], 0.15), ([0, 5, 5], 0.3), ([0], 0.2)],
)
def test_a_short_push_moves_a_robot_at_rest_a_quarter_of_the_lattice(actions, metres):
    # A quarter push adds 0.25 * 5 N * 0.1 s / 1 kg = 0.125 m/s, which damping turns into
    # 0.125 * 0.1 / 0.25 = 0.05 m of travel: rest positions on a 0.05 m lattice, the tolerances' size.
    assert _rest_x(actions, FINE_CFG) == pytest.approx(metres, abs=1e-6)
