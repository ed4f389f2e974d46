"""The count-free slot rule (``ScriptedParams.slot_rule = "bisector"``): local, evens the gaps, encircles."""

from __future__ import annotations

import numpy as np
import pytest

from rllib_encircle.evaluation import evaluate
from rllib_encircle.policies.scripted import ScriptedParams, ScriptedPolicy, bearing_ring, bisector_angles, wrap_angle
from rllib_encircle.sim import EnvConfig


def ring_at(bearings: np.ndarray, slots: int = 8):
    """The Ring of one row whose first len(bearings) of ``slots`` robots sit at ``bearings`` (rad) on the
    unit circle; the rest are not heard."""
    rel = np.zeros((1, slots, 2))
    rel[0, : len(bearings)] = np.stack([np.cos(bearings), np.sin(bearings)], axis=1)
    known = np.zeros((1, slots), bool)
    known[0, : len(bearings)] = True
    return bearing_ring(rel, known)


def slot_of_each_robot(bearings: np.ndarray) -> np.ndarray:
    """(n,) the bisector slot angle of robot j, for robots at ``bearings`` (n,)."""
    ring = ring_at(bearings)
    by_rank = bisector_angles(ring)[0]  # (N,) by rank
    return by_rank[ring.rank[0, : len(bearings)]]


@pytest.mark.parametrize("n", [2, 3, 5, 8])
def test_an_even_ring_is_where_every_robot_already_is(n: int) -> None:
    bearings = wrap_angle(0.7 + 2 * np.pi * np.arange(n) / n)
    assert np.abs(wrap_angle(slot_of_each_robot(bearings) - bearings)).max() < 1e-9


def test_a_slot_depends_only_on_the_two_bearing_neighbours() -> None:
    bearings = np.array([0.0, 1.0, 2.5, 3.5, 5.0])  # robot 0's neighbours: robots 1 and 4
    moved = bearings.copy()
    moved[2], moved[3] = 2.0, 4.0  # robots 2 and 3 move, staying between 1 and 4
    before, after = slot_of_each_robot(bearings), slot_of_each_robot(moved)
    assert after[0] == pytest.approx(before[0]) == pytest.approx(wrap_angle(np.array(0.5 * (1.0 + 5.0 - 2 * np.pi))))
    assert after[1] != pytest.approx(before[1]), "robot 1's neighbour 2 moved"


def test_two_robots_head_for_opposite_sides() -> None:
    slots = slot_of_each_robot(np.array([0.2, 1.0]))
    assert slots == pytest.approx([1.0 - np.pi, 0.2 + np.pi])


@pytest.mark.parametrize("n", [3, 4, 6, 7])
def test_repeated_half_steps_to_the_bisector_even_the_gaps(n: int) -> None:
    rng = np.random.default_rng(n)
    bearings = np.sort(rng.uniform(-np.pi, np.pi, n))
    for _ in range(200):  # half steps: a full step only swaps an alternating pattern of gaps at even n
        bearings = bearings + 0.5 * wrap_angle(slot_of_each_robot(bearings) - bearings)
    gaps = np.mod(np.diff(np.append(bearings, bearings[0] + 2 * np.pi)), 2 * np.pi)
    assert gaps == pytest.approx(np.full(n, 2 * np.pi / n), abs=1e-6)


@pytest.mark.parametrize("n", [3, 6])
def test_the_bisector_controller_encircles_an_escaping_target(n: int) -> None:
    config = EnvConfig(n_robots=n, n_obstacles=2, target_speed=0.4, noop_action=True, fine_actions=True)
    result = evaluate(ScriptedPolicy(config, ScriptedParams(slot_rule="bisector")), config, episodes=60, seed=11)
    assert result.success_rate >= 0.9, f"n={n}, v_T=0.4: expected S% >= 90 with the bisector rule, got {result}"
