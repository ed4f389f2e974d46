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

``encircle eval ... --report obstacles`` prints it, for the policy and task of the evaluation
(``encircle eval --hide-obstacles`` evaluates the blind policy alone).

Usage:
    encircle eval --checkpoint rllib_encircle/pretrained/table3_paper --robots 2 --target-speed 0.4 --report obstacles
    encircle eval --policy scripted --robots 2 --target-speed 0.4 --report obstacles
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rllib_encircle.evaluation import flatten_robots
from rllib_encircle.policies.base import BlindPolicy, Policy
from rllib_encircle.policies.scripted import ScriptedPolicy, avoidance_rows
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.geometry import team_geometry
from rllib_encircle.sim.world import EncircleWorld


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


def format_split(name: str, split: CollisionSplit) -> str:
    """One line of the report: the success and collisions of one run (``name``: "as it is" or "blind")."""
    return (
        f"  {name:9s} S%={_pct(split.success)}  robot-robot collision %={_pct(split.robot_robot)}"
        f"  robot-obstacle collision %={_pct(split.robot_obstacle)}"
        f"  first collision: step {split.first_step:.0f}, {split.first_target_distance:.2f} m from the target"
    )


def obstacle_report(
    policy: Policy, config: EnvConfig, episodes: int, seed: int, agreement_episodes: int | None = 100
) -> str:
    """The report's lines: :func:`collision_split` of ``policy`` as it is and blind (:class:`BlindPolicy`) over
    the same ``episodes`` episodes, then (unless ``agreement_episodes`` is None) :func:`avoidance_agreement`
    over the first ``min(episodes, agreement_episodes)`` of the controller's own episodes."""
    runs = (("as it is", policy), ("blind", BlindPolicy(policy)))
    lines = [format_split(name, collision_split(acting, config, episodes, seed)) for name, acting in runs]
    if agreement_episodes is not None:
        avoid, rest, share = avoidance_agreement(policy, config, min(episodes, agreement_episodes), seed)
        lines.append(
            f"  agreement with the scripted controller: {_pct(avoid)} % where the obstacles change its action"
            f" ({_pct(share)} % of robot steps), {_pct(rest)} % elsewhere"
        )
    return "\n".join(lines)
