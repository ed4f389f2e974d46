"""The scripted baseline on the real simulator: good, decentralised, frame-independent, well-formed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rllib_encircle.cli import main
from rllib_encircle.evaluation import evaluate, flatten_robots
from rllib_encircle.policies import Policy, RandomPolicy, ScriptedPolicy, make_policy
from rllib_encircle.policies.scripted import ScriptedParams, bearing_ring, prefix_rollout
from rllib_encircle.sim import EncircleWorld, EnvConfig
from rllib_encircle.sim.physics import action_table, integrate


def rollout_states(config: EnvConfig, steps: int, num_worlds: int = 16, seed: int = 0):
    """Yield (world, observations) for ``steps`` steps of the scripted policy on ``config``."""
    world = EncircleWorld(config, num_worlds=num_worlds, seed=seed)
    obs = world.reset()
    policy = ScriptedPolicy(config)
    for _ in range(steps):
        yield world, obs
        rows = world.state.robot_active
        actions = np.zeros(rows.shape, np.int64)
        actions[rows] = policy.compute_actions(flatten_robots(obs, rows))
        obs = world.step(actions).obs


def test_scripted_encircles_four_robots_two_obstacles() -> None:
    config = EnvConfig(n_robots=4, n_obstacles=2)
    result = evaluate(ScriptedPolicy(config), config, episodes=200, seed=123)
    assert result.success_rate > 0.8, f"expected S% > 80 on n=4, m=2, stationary; got {100 * result.success_rate}"


def test_scripted_far_better_than_random() -> None:
    config = EnvConfig(n_robots=4, n_obstacles=2)
    scripted = evaluate(make_policy("scripted", config), config, episodes=100, seed=7)
    random = evaluate(make_policy("random", config, seed=7), config, episodes=100, seed=7)
    assert random.success_rate < 0.1, f"random should almost never encircle, got S% {100 * random.success_rate}"
    assert scripted.success_rate - random.success_rate > 0.7, (
        f"expected scripted far above random, got {scripted.success_rate} vs {random.success_rate}"
    )
    assert scripted.mean_per_step_reward > random.mean_per_step_reward


@pytest.mark.parametrize(
    "task",
    [
        {"n_robots": 4, "n_obstacles": 2, "target_speed": 0.0},
        {"n_robots": 6, "n_obstacles": 3, "target_speed": 0.4},
    ],
)
def test_target_frame_gives_same_actions_as_world_frame(task: dict) -> None:
    world_config = EnvConfig(**task, frame="world")
    target_config = world_config.replace(frame="target")
    mirror = EncircleWorld(target_config, num_worlds=16)
    world_policy, target_policy = ScriptedPolicy(world_config), ScriptedPolicy(target_config)
    checked = 0
    for world, obs in rollout_states(world_config, steps=25, seed=3):
        mirror.load_state(world.state)
        target_obs = mirror.observe()
        rows = world.state.robot_active
        assert not np.allclose(obs["robots"][rows], target_obs["robots"][rows]), "frames should differ"
        expected = world_policy.compute_actions(flatten_robots(obs, rows))
        got = target_policy.compute_actions(flatten_robots(target_obs, rows))
        np.testing.assert_array_equal(got, expected, err_msg="target frame changed the scripted actions")
        checked += len(expected)
    assert checked > 1000


def test_only_a_fast_target_or_one_held_by_a_wall_is_herded() -> None:
    config = EnvConfig(n_robots=4)
    policy = ScriptedPolicy(config)
    # Four robots on the rho circle around targets: [vx, vy, x, y] per row.
    angles = np.arange(4) * np.pi / 2 + 0.3
    rel = np.zeros((4, config.max_robots, 2))
    rel[:, :4] = config.encircle_radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    known = np.zeros((4, config.max_robots), bool)
    known[:, :4] = True
    wall = config.arena_half_size - config.target_radius
    target = np.array(
        [
            [0.2, 0.0, 0.1, 0.1],  # slow, in the open: encircled where it runs
            [0.0, 0.29, 0.1, 0.1],  # just below herd_min_speed = 0.3
            [0.6, 0.0, 0.1, 0.1],  # fast: herded
            [0.0, 0.2, wall, 0.1],  # slow but held by the +x wall: herded
        ]
    )
    ring = bearing_ring(rel, known)
    direction, _ = policy._herd(target, ring)
    assert np.isnan(direction[:2]).all() and np.isfinite(direction[2:]).all(), direction
    always = ScriptedPolicy(config, ScriptedParams(herd_min_speed=0.0))
    assert np.isfinite(always._herd(target, ring)[0]).all(), "herd_min_speed=0 herds every moving target"


def test_herd_gap_fixes_the_facing_gap_whatever_the_team_size() -> None:
    """Far from its corner a herded target's facing gap is 2 pi / n plus the widening ``_herd`` returns."""
    target = np.array([[0.6, 0.0, 0.1, 0.1]])  # fast, in the open, 0.85 m from its corner
    widths = {}
    for n in (5, 8):
        config = EnvConfig(n_robots=n)
        angles = np.arange(n) * 2 * np.pi / n
        rel = np.zeros((1, config.max_robots, 2))
        rel[0, :n] = config.encircle_radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        known = np.zeros((1, config.max_robots), bool)
        known[0, :n] = True
        ring = bearing_ring(rel, known)
        for gap in (0.0, 0.3):
            _, extra = ScriptedPolicy(config, ScriptedParams(herd_gap=gap))._herd(target, ring)
            widths[n, gap] = (2 * np.pi / n + extra[0]) / (2 * np.pi)
    # chase_spacing 0.9: the facing gap is 1 - 0.9 (n - 1) / n of the turn
    assert widths[5, 0.0] == pytest.approx(1 - 0.9 * 4 / 5) and widths[8, 0.0] == pytest.approx(1 - 0.9 * 7 / 8)
    assert widths[5, 0.3] == pytest.approx(0.3) and widths[8, 0.3] == pytest.approx(0.3)
    with pytest.raises(ValueError, match=r"scripted.herd_gap=1.0.*\[0.0, 1.0\)"):
        ScriptedParams(herd_gap=1.0)


@pytest.mark.parametrize("name", ["robot_clearance", "obstacle_clearance", "approach_rate", "max_desired_speed"])
def test_settings_the_planner_divides_by_must_be_positive(name: str) -> None:
    with pytest.raises(ValueError, match=rf"scripted.{name}=0.0 is out of range \(0.0, inf"):
        ScriptedParams(**{name: 0.0})
    with pytest.raises(ValueError, match=rf"--scripted-param.{name}=0.0 is out of range \(0.0, inf"):
        ScriptedParams.from_dict({name: 0.0}, "--scripted-param")
    assert getattr(ScriptedParams(**{name: 0.01}), name) == 0.01


def test_a_slow_target_is_encircled_better_unherded() -> None:
    config = EnvConfig(n_robots=5, n_obstacles=2, target_speed=0.2)
    unherded = evaluate(ScriptedPolicy(config), config, episodes=200, seed=4).success_rate
    always = ScriptedPolicy(config, ScriptedParams(herd_min_speed=0.0))
    herded = evaluate(always, config, episodes=200, seed=4).success_rate
    assert unherded >= 0.93, f"n=5, v_T=0.2: expected S% >= 93 without herding, got {100 * unherded}"
    assert unherded - herded >= 0.04, f"herding a slow target should cost success: {unherded} vs {herded}"


def test_actions_depend_only_on_each_robots_own_observation() -> None:
    config = EnvConfig(n_robots=5, n_obstacles=2, target_speed=0.2)
    policy = ScriptedPolicy(config)
    for world, obs in rollout_states(config, steps=10, seed=11):
        flat = flatten_robots(obs, world.state.robot_active)
        full = policy.compute_actions(flat)
        picked = np.arange(0, len(full), 3)
        alone = policy.compute_actions({key: value[picked] for key, value in flat.items()})
        np.testing.assert_array_equal(alone, full[picked], err_msg="a row's action changed with the batch")


def test_permuting_robots_permutes_actions() -> None:
    config = EnvConfig(n_robots=5, n_obstacles=2)
    policy = ScriptedPolicy(config)
    permuted_world = EncircleWorld(config, num_worlds=16)
    perm = np.array([3, 0, 4, 1, 2, 5, 6, 7])  # active slots 0..4 shuffled, padding kept
    for world, obs in rollout_states(config, steps=15, seed=5):
        state = world.state.copy()
        state.robot_pos = state.robot_pos[:, perm]
        state.robot_vel = state.robot_vel[:, perm]
        permuted_world.load_state(state)
        rows = world.state.robot_active
        actions = np.zeros(rows.shape, np.int64)
        actions[rows] = policy.compute_actions(flatten_robots(obs, rows))
        permuted = np.zeros(rows.shape, np.int64)
        permuted[rows] = policy.compute_actions(flatten_robots(permuted_world.observe(), rows))
        np.testing.assert_array_equal(permuted, actions[:, perm], err_msg="robot slot order changed actions")


@pytest.mark.parametrize("noop", [False, True])
@pytest.mark.parametrize("name", ["scripted", "random"])
def test_actions_have_shape_r_and_are_in_range(name: str, noop: bool) -> None:
    config = EnvConfig(n_robots=3, n_obstacles=1, noop_action=noop)
    policy = make_policy(name, config, seed=0)
    assert isinstance(policy, Policy)
    obs = EncircleWorld(config, num_worlds=4, seed=1).reset()
    rows = np.zeros((4, config.max_robots), bool)
    rows[:, :3] = True
    for count in (1, 5, 12):
        subset = np.argwhere(rows)[:count]
        flat = {key: value[subset[:, 0], subset[:, 1]] for key, value in obs.items()}
        actions = policy.compute_actions(flat)
        assert actions.shape == (count,), f"expected shape ({count},), got {actions.shape}"
        assert np.issubdtype(actions.dtype, np.integer)
        assert ((actions >= 0) & (actions < config.n_actions)).all(), f"actions out of range: {actions}"


def test_policies_reject_a_batch_without_the_robot_axis() -> None:
    config = EnvConfig(n_robots=3)
    obs = EncircleWorld(config, num_worlds=2, seed=0).reset()  # (B, N, ...): one axis too many
    for policy in (ScriptedPolicy(config), RandomPolicy(config)):
        with pytest.raises(ValueError, match="shape"):
            policy.compute_actions(obs)


def test_random_policy_is_seeded() -> None:
    config = EnvConfig(n_robots=3)
    flat = {key: value[0] for key, value in EncircleWorld(config, seed=0).reset().items()}
    first = RandomPolicy(config, seed=4).compute_actions(flat)
    np.testing.assert_array_equal(RandomPolicy(config, seed=4).compute_actions(flat), first)


def test_make_policy_rejects_unknown_names() -> None:
    with pytest.raises(ValueError, match="scripted"):
        make_policy("learned", EnvConfig())


def test_first_action_costs_rank_the_actions_the_controller_takes() -> None:
    config = EnvConfig(n_robots=4, n_obstacles=2, target_speed=0.4)
    world = EncircleWorld(config, num_worlds=6, seed=2)
    obs = flatten_robots(world.reset(), world.state.robot_active)  # (R, ...), R = 6 worlds x 4 robots
    policy = ScriptedPolicy(config)
    costs = policy.first_action_costs(obs)
    assert costs.shape == (24, config.n_actions) and np.isfinite(costs).all()
    np.testing.assert_array_equal(np.argmin(costs, axis=1), policy.compute_actions(obs))
    # each entry is the best of the n_actions ** (H - 1) plans that start with that action
    full = policy._plan_costs(obs)  # (R, S)
    first = policy._sequences[:, 0]
    for a in range(config.n_actions):
        np.testing.assert_allclose(costs[:, a], full[:, first == a].min(axis=1))


@pytest.mark.parametrize("fine", [False, True], ids=["four", "nine"])
def test_the_prefix_tree_rollout_is_each_sequence_rolled_out_on_its_own(fine: bool) -> None:
    """Step t's row p is prefix p of the planner's sequences (first action slowest), stepped t + 1 times
    through the simulator's own integration, here sequence by sequence; from fast robots, so the speed clip acts."""
    config = EnvConfig(n_robots=2, fine_actions=fine)
    policy = ScriptedPolicy(config)  # horizon 3: its sequences, (A ** 3, 3)
    rng = np.random.default_rng(5)
    own_rel, own_vel = rng.uniform(-0.8, 0.8, (7, 2)), rng.uniform(-1.0, 1.0, (7, 2))  # up to 1.4 m/s: clipped
    steps = list(prefix_rollout(own_rel, own_vel, 3, config))
    assert [pos.shape for pos, _ in steps] == [(7, config.n_actions ** (t + 1), 2) for t in range(3)]
    sequences = policy._sequences
    forces = action_table(config)
    pos, vel = np.repeat(own_rel[:, None], len(sequences), 1), np.repeat(own_vel[:, None], len(sequences), 1)
    for t in range(3):
        pos, vel = integrate(pos, vel, forces[sequences[:, t]][None].repeat(7, 0), config)  # (7, S, 2)
        prefix = np.unique(sequences[:, : t + 1], axis=0, return_inverse=True)[1].ravel()  # row of each sequence
        np.testing.assert_allclose(steps[t][0][:, prefix], pos, atol=1e-12)
        np.testing.assert_allclose(steps[t][1][:, prefix], vel, atol=1e-12)
    assert np.abs(steps[0][1]).max() > 0.0 and (np.linalg.norm(vel, axis=-1) <= config.max_speed + 1e-12).all()


FINE_ESCAPING = EnvConfig(n_robots=8, n_obstacles=2, target_speed=0.6, noop_action=True, fine_actions=True)
CONTACT_SETTINGS = {
    "unpriced": {"slot_rule": "bisector"},
    "priced": {"slot_rule": "bisector", "obstacle_contact_weight": 100.0},
    "physical": {"slot_rule": "bisector", "obstacle_contact_weight": 100.0, "team_physics": True},
}


@pytest.fixture(scope="module")
def contact_rates() -> dict[str, tuple[float, float]]:
    """(robot-robot, robot-obstacle) share of 80 episodes (n = 8, v_T = 0.6, seed 123) that touch, per setting."""
    rates = {}
    for name, settings in CONTACT_SETTINGS.items():
        result = evaluate(ScriptedPolicy(FINE_ESCAPING, ScriptedParams(**settings)), FINE_ESCAPING, 80, seed=123)
        breakdown = result.collision_breakdown()
        rates[name] = (breakdown["robot_robot_rate"], breakdown["robot_obstacle_rate"])
    return rates


def test_pricing_planned_obstacle_contacts_cuts_obstacle_contacts(contact_rates: dict) -> None:
    # Seed 123, 200 episodes: 21.5 % of episodes touched an obstacle without the price, 7.0 % with it.
    unpriced, priced = contact_rates["unpriced"][1], contact_rates["priced"][1]
    assert unpriced >= 0.1, f"the test needs obstacle contacts to remove, got {unpriced}"
    assert priced <= 0.6 * unpriced, f"pricing contacts should cut obstacle contacts: {unpriced} -> {priced}"


def test_predicting_the_team_under_the_dynamics_cuts_robot_contacts(contact_rates: dict) -> None:
    # Seed 123, 200 episodes: 16.5 % of episodes had a robot-robot contact predicting the planned way, 2.5 %
    # predicting it under one push per step.
    planned, physical = contact_rates["priced"][0], contact_rates["physical"][0]
    assert planned >= 0.08, f"the test needs robot contacts to remove, got {planned}"
    assert physical <= planned / 3, f"the dynamics should cut robot contacts: {planned} -> {physical}"


def _closest_obstacle_pass(params: ScriptedParams, config: EnvConfig, worlds: int, seed: int) -> np.ndarray:
    """(worlds,) each episode's smallest surface gap from any robot to any obstacle, over its steps (m)."""
    policy = ScriptedPolicy(config, params)
    world = EncircleWorld(config, num_worlds=worlds, seed=seed)
    obs, live, closest = world.reset(), np.ones(worlds, bool), np.full(worlds, np.inf)
    for _ in range(config.max_steps):
        rows = world.state.robot_active
        actions = np.zeros(rows.shape, np.int64)
        actions[rows] = policy.compute_actions(flatten_robots(obs, rows))
        result = world.step(actions)
        obs = result.obs
        gap = np.where(result.terms.active, result.terms.obstacle_gap, np.inf).min(axis=1)  # (B,)
        closest[live] = np.minimum(closest[live], gap[live])
        live &= ~(result.terminated | result.truncated)
    return closest


def test_a_passing_margin_keeps_robots_that_much_wider_of_obstacles() -> None:
    # Seed 6, 40 episodes at n = 6: 25 % pass an obstacle closer than 1 cm at margin 0, none at 1 or 2 cm.
    config = EnvConfig(n_robots=6, n_obstacles=2, noop_action=True, fine_actions=True)
    base = {"slot_rule": "bisector", "obstacle_contact_weight": 100.0, "team_physics": True}
    near = {m: _closest_obstacle_pass(ScriptedParams(**base, passing_margin=m), config, 40, 6) for m in (0.0, 0.02)}
    assert (near[0.0] < 0.01).mean() >= 0.1, f"the test needs close passes to widen, got {near[0.0]}"
    assert (near[0.02] < 0.01).mean() <= 0.02, f"a 2 cm margin should keep 1 cm clear: {np.sort(near[0.02])[:5]}"
    assert np.median(np.minimum(near[0.02], 0.1)) > np.median(np.minimum(near[0.0], 0.1))


def test_bench_controller_times_each_shipped_setting(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "controller.json"
    argv = ["bench", "controller", "--robots", "4", "--worlds", "4", "--record", "3", "--repeats", "1"]
    assert main([*argv, "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert set(data["figures"]) == {"scripted", "scripted_clear", "bisector_clear"}
    assert [f["actions"] for f in data["figures"].values()] == [4, 9, 9]
    for figures in data["figures"].values():
        assert figures["rows"] == 3 * 4 * 4 and figures["rows_per_s"] > 0 and figures["ms_per_batch"] > 0
    assert "bisector_clear" in capsys.readouterr().out
    with pytest.raises(SystemExit) as refused:
        main([*argv, "--json", str(tmp_path)])
    assert refused.value.code == 2 and "--json" in capsys.readouterr().err
