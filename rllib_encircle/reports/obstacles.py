"""Does a policy avoid obstacles? Its collisions with obstacles seen and hidden, beside the controller's.

For one policy (a trained one, or ``scripted``) on one task, two runs over the same episodes:

1. **as it is**, and **blind**: every robot observation with its obstacles masked out
   (``obstacle_mask`` 0). A policy that steers around obstacles collides far more when blind; one that
   collides about as often has not learned to use what it sees of them. For each run: success, the share
   of episodes with a robot-robot and with a robot-obstacle overlap, and the median step and
   robot-to-target distance of an episode's first collision (far from ρ: on the way, not on the circle).
2. **agreement with the scripted controller** along the controller's own episodes, split into the robot
   observations where the obstacles change the controller's action (hide them and it would act
   otherwise: the avoidance decisions) and the rest.

Usage:
    python tools/obstacle_avoidance.py rllib_encircle/pretrained/moving_teacher/stage07_n2_m2_v0.4 \\
        --robots 2 --target-speed 0.4
    python tools/obstacle_avoidance.py scripted --robots 2 --target-speed 0.4
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

import numpy as np

from rllib_encircle.argtypes import bounded
from rllib_encircle.evaluation import flatten_robots
from rllib_encircle.policies.base import Policy, hide_obstacles
from rllib_encircle.policies.scripted import ScriptedPolicy, avoidance_rows
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.geometry import team_geometry
from rllib_encircle.sim.world import EncircleWorld


class BlindPolicy:
    """A policy whose robots see no obstacle: ``obstacle_mask`` and the obstacle states are zeroed."""

    def __init__(self, policy: Policy) -> None:
        self.policy = policy

    def compute_actions(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """(R,) actions of the wrapped policy on ``obs`` with every obstacle hidden."""
        return self.policy.compute_actions(hide_obstacles(obs))


@dataclass(frozen=True)
class CollisionSplit:
    """Collisions of E episodes of one policy, by kind."""

    success: float
    """Share of episodes encircled."""
    robot_robot: float
    """Share of episodes with two robots overlapping at some step."""
    robot_obstacle: float
    """Share of episodes with a robot overlapping an obstacle at some step."""
    first_step: float
    """Median step of an episode's first collision (NaN without collisions)."""
    first_target_distance: float
    """Median distance to the target of the robots in that first collision (m; NaN without collisions)."""


def collision_split(policy: Policy, config: EnvConfig, episodes: int, seed: int) -> CollisionSplit:
    """Run ``episodes`` episodes of ``policy`` at once and split their collisions by kind."""
    world = EncircleWorld(config, num_worlds=episodes, seed=seed)
    obs = world.reset()
    running = np.ones(episodes, bool)
    success = np.zeros(episodes, bool)
    robot_robot = np.zeros(episodes, bool)
    robot_obstacle = np.zeros(episodes, bool)
    first_step = np.full(episodes, np.nan)
    first_distance = np.full(episodes, np.nan)
    step = 0
    while running.any():
        rows = world.state.robot_active & running[:, None]  # (B, N)
        actions = np.zeros(rows.shape, np.int64)
        actions[rows] = policy.compute_actions(flatten_robots(obs, rows))
        result = world.step(actions)
        step += 1
        geometry = team_geometry(world.state, config)
        hit_robot = (geometry.robot_dist < 2 * config.robot_radius).any(-1) & rows  # (B, N)
        hit_obstacle = (geometry.obstacle_dist < config.robot_radius + config.obstacle_radius).any(-1) & rows
        robot_robot |= hit_robot.any(1)
        robot_obstacle |= hit_obstacle.any(1)
        hit = hit_robot | hit_obstacle
        new = hit.any(1) & np.isnan(first_step)  # (B,)
        first_step[new] = step
        first_distance[new] = np.where(hit, geometry.target_dist, np.inf).min(1)[new]
        done = running & (result.terminated | result.truncated)
        success[done] = result.encircled[done]
        running &= ~done
        obs = result.obs
    collided = ~np.isnan(first_step)
    return CollisionSplit(
        success=float(success.mean()),
        robot_robot=float(robot_robot.mean()),
        robot_obstacle=float(robot_obstacle.mean()),
        first_step=float(np.median(first_step[collided])) if collided.any() else float("nan"),
        first_target_distance=float(np.median(first_distance[collided])) if collided.any() else float("nan"),
    )


def avoidance_agreement(policy: Policy, config: EnvConfig, episodes: int, seed: int) -> tuple[float, float, float]:
    """Agreement of ``policy`` with the scripted controller along the controller's own episodes.

    Returns:
        (agreement on the avoidance rows, agreement on the other rows, share of avoidance rows); an
        avoidance row is a robot observation where hiding the obstacles changes the controller's action.
    """
    teacher = ScriptedPolicy(config)
    world = EncircleWorld(config, num_worlds=episodes, seed=seed)
    obs = world.reset()
    running = np.ones(episodes, bool)
    agree_avoid = agree_rest = n_avoid = n_rest = 0
    while running.any():
        rows = world.state.robot_active & running[:, None]
        robot_obs = flatten_robots(obs, rows)
        labels = teacher.compute_actions(robot_obs)
        avoid = avoidance_rows(teacher, robot_obs, labels)  # (R,)
        agree = policy.compute_actions(robot_obs) == labels
        agree_avoid += int(agree[avoid].sum())
        agree_rest += int(agree[~avoid].sum())
        n_avoid += int(avoid.sum())
        n_rest += int((~avoid).sum())
        actions = np.zeros(rows.shape, np.int64)
        actions[rows] = labels
        result = world.step(actions)
        running &= ~(result.terminated | result.truncated)
        obs = result.obs
    return (
        agree_avoid / max(n_avoid, 1),
        agree_rest / max(n_rest, 1),
        n_avoid / max(n_avoid + n_rest, 1),
    )


def _pct(value: float) -> str:
    return "  n/a" if np.isnan(value) else f"{100 * value:5.1f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("policy", help="an algorithm checkpoint or a module dir, or 'scripted'")
    parser.add_argument("--robots", type=bounded(int, 2, 64), default=2, help="team size n (default %(default)s)")
    parser.add_argument("--obstacles", type=bounded(int, 1, 64), default=2, help="obstacles m (default %(default)s)")
    parser.add_argument(
        "--target-speed", type=bounded(float, 0.0, 10.0), default=0.0, help="v_T in m/s (default %(default)s)"
    )
    parser.add_argument(
        "--episodes", type=bounded(int, 1, 10**5), default=300, help="episodes per run (default %(default)s)"
    )
    parser.add_argument("--seed", type=bounded(int, 0, 2**31 - 1), default=3, help="episode seed (default %(default)s)")
    args = parser.parse_args(argv)

    from rllib_encircle.cli import trained_actions, trained_frame

    scripted = args.policy == "scripted"
    env = EnvConfig(
        n_robots=args.robots,
        n_obstacles=args.obstacles,
        target_speed=args.target_speed,
        frame="target" if scripted else (trained_frame(args.policy) or "world"),
        **({} if scripted else trained_actions(args.policy)),
        max_robots=max(8, args.robots),
        max_obstacles=max(4, args.obstacles),
    )
    if scripted:
        policy: Policy = ScriptedPolicy(env)
    else:
        from rllib_encircle.policies.learned import load_policy

        try:
            policy = load_policy(args.policy)
        except (FileNotFoundError, ValueError) as err:
            parser.error(f"argument policy: {err}")
    print(f"{args.policy}: n={args.robots} m={args.obstacles} v_T={args.target_speed} ({args.episodes} episodes)")
    for name, acting in (("as it is", policy), ("blind", BlindPolicy(policy))):
        s = collision_split(acting, env, args.episodes, args.seed)
        print(
            f"  {name:9s} S%={_pct(s.success)}  robot-robot collision %={_pct(s.robot_robot)}"
            f"  robot-obstacle collision %={_pct(s.robot_obstacle)}"
            f"  first collision: step {s.first_step:.0f}, {s.first_target_distance:.2f} m from the target"
        )
    if not scripted:
        avoid, rest, share = avoidance_agreement(policy, env, min(args.episodes, 100), args.seed)
        print(
            f"  agreement with the scripted controller: {_pct(avoid)} % where the obstacles change its action"
            f" ({_pct(share)} % of robot steps), {_pct(rest)} % elsewhere"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
