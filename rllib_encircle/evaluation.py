"""Unbiased evaluation of a policy on the batched simulator (no Ray): S%, MPR, MEL and collisions.

Episodes are counted when they *start*. Worlds that finish are reset (masked partial reset) only
while fewer than ``episodes`` have started, and the run ends when every started episode has
finished. Taking the first ``episodes`` episodes to *finish* instead would over-count short,
successful episodes.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm import tqdm

from rllib_encircle.policies.base import Policy
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.disturbance import Disturbance, observe_disturbed
from rllib_encircle.sim.geometry import obstacle_on_circle
from rllib_encircle.sim.state import WorldState
from rllib_encircle.sim.world import EncircleWorld

DEFAULT_NUM_WORLDS = 100
JSON_KEYS: tuple[str, ...] = (
    "success_rate",
    "collision_free_success_rate",
    "mean_per_step_reward",
    "mean_episode_length",
    "collision_rate",
    "obstacle_on_circle_rate",
    "obstacle_on_circle_success_rate",
    "episodes",
    "collisions",
    "config",
    "faults",
)


@dataclass
class EvalResult:
    """Metrics of an evaluation run, plus per-episode arrays (E = episodes, in start order).

    Attributes:
        success_rate: fraction of episodes in which the target was encircled (S%).
        collision_free_success_rate: fraction encircled with no robot colliding at any step.
        mean_per_step_reward: per episode the mean of R_i over steps and robots, then the mean over
            episodes (MPR).
        mean_episode_length: mean length in steps of the successful episodes (MEL); NaN if none.
        collision_rate: fraction of episodes with a collision at any step.
        episodes: E, the number of episodes run.
        config: the environment config.
        success: (E,) bool per episode.
        collided: (E,) bool per episode.
        length: (E,) int steps per episode.
        per_step_reward: (E,) per-episode MPR.
        obstacle_on_circle: (E,) bool, the episode started with an obstacle blocking a slot of the rho
            circle (``sim.geometry.obstacle_on_circle``): the hard layouts.
        robot_collided: (E,) bool, two robots overlapped at some step.
        obstacle_collided: (E,) bool, a robot overlapped an obstacle at some step.
        first_contact_step: (E,) int, the step (1-based) of the episode's first contact; 0 without one.
        first_contact_distance: (E,) float, the mean distance to the target (m) of the robots in contact at
            that step; NaN without a contact.
        trajectory: the states of every step of the first episode (B = 1 each, the reset state first)
            when ``record_first``, else None.
        disturbance: the faults of the run (``sim.disturbance``; all zero for a clean one).
    """

    success_rate: float
    collision_free_success_rate: float
    mean_per_step_reward: float
    mean_episode_length: float
    collision_rate: float
    episodes: int
    config: EnvConfig
    success: np.ndarray = field(repr=False)
    collided: np.ndarray = field(repr=False)
    length: np.ndarray = field(repr=False)
    per_step_reward: np.ndarray = field(repr=False)
    obstacle_on_circle: np.ndarray = field(repr=False)
    robot_collided: np.ndarray = field(repr=False)
    obstacle_collided: np.ndarray = field(repr=False)
    first_contact_step: np.ndarray = field(repr=False)
    first_contact_distance: np.ndarray = field(repr=False)
    trajectory: list[WorldState] | None = field(default=None, repr=False)
    disturbance: Disturbance = field(default_factory=Disturbance)

    @property
    def obstacle_on_circle_rate(self) -> float:
        """Fraction of episodes that started with an obstacle blocking a slot of the rho circle."""
        return float(self.obstacle_on_circle.mean())

    @property
    def obstacle_on_circle_success_rate(self) -> float:
        """Success rate of the episodes that started with an obstacle on the rho circle; NaN if none."""
        hard = self.obstacle_on_circle
        return float(self.success[hard].mean()) if hard.any() else math.nan

    def collision_breakdown(self) -> dict[str, Any]:
        """Where collisions happen: the share of episodes with a robot-robot and with a robot-obstacle contact,
        the step and distance to the target of each episode's first contact (median and quartiles over the
        episodes that had one; None without any), and the share of those first contacts at the rho circle
        (within ``blocking_band`` of it) rather than on the way there."""
        touched = self.first_contact_step > 0

        def quartiles(values: np.ndarray, digits: int) -> dict[str, float] | None:
            if not values.size:
                return None
            q1, q2, q3 = np.percentile(values, [25, 50, 75])
            return {"q1": round(float(q1), digits), "median": round(float(q2), digits), "q3": round(float(q3), digits)}

        return {
            "robot_robot_rate": float(self.robot_collided.mean()),
            "robot_obstacle_rate": float(self.obstacle_collided.mean()),
            "first_contact_step": quartiles(self.first_contact_step[touched].astype(float), 1),
            "first_contact_target_distance": quartiles(self.first_contact_distance[touched], 3),
            "first_contact_within_rho_band": None
            if not touched.any()
            else float(
                (
                    np.abs(self.first_contact_distance[touched] - self.config.encircle_radius)
                    <= self.config.blocking_band
                ).mean()
            ),
        }

    def to_json_dict(self) -> dict[str, Any]:
        """The metrics as a JSON-safe dict with exactly the keys of :data:`JSON_KEYS` (MEL None if NaN)."""
        mel = _or_none(self.mean_episode_length)
        return {
            "success_rate": float(self.success_rate),
            "collision_free_success_rate": float(self.collision_free_success_rate),
            "mean_per_step_reward": float(self.mean_per_step_reward),
            "mean_episode_length": mel,
            "collision_rate": float(self.collision_rate),
            "obstacle_on_circle_rate": self.obstacle_on_circle_rate,
            "obstacle_on_circle_success_rate": _or_none(self.obstacle_on_circle_success_rate),
            "episodes": int(self.episodes),
            "collisions": self.collision_breakdown(),
            "config": self.config.to_dict(),
            "faults": dataclasses.asdict(self.disturbance),
        }

    def format_table(self) -> str:
        """The metrics as a small text table, the headline first: collision-free S% (encircled with no
        collision at any step), then the paper's S%, MPR and MEL, and the collision rate."""
        mel = "n/a" if math.isnan(self.mean_episode_length) else f"{self.mean_episode_length:.2f}"
        hard = self.obstacle_on_circle_success_rate
        collisions = self.collision_breakdown()
        step, where = collisions["first_contact_step"], collisions["first_contact_target_distance"]
        rows = [
            ("collision-free S%", f"{100 * self.collision_free_success_rate:.1f}"),
            ("S%", f"{100 * self.success_rate:.1f}"),
            ("MPR", f"{self.mean_per_step_reward:.3f}"),
            ("MEL", mel),
            ("collision %", f"{100 * self.collision_rate:.1f}"),
            ("obstacle on circle %", f"{100 * self.obstacle_on_circle_rate:.1f}"),
            ("S% of those", "n/a" if math.isnan(hard) else f"{100 * hard:.1f}"),
            ("robot-robot contact %", f"{100 * collisions['robot_robot_rate']:.1f}"),
            ("robot-obstacle contact %", f"{100 * collisions['robot_obstacle_rate']:.1f}"),
            ("1st contact, step", "n/a" if step is None else f"{step['median']:g}"),
            ("1st contact, to target m", "n/a" if where is None else f"{where['median']:.3f}"),
            ("episodes", str(self.episodes)),
        ]
        width = max(len(name) for name, _ in rows)
        value_width = max(len(value) for _, value in rows)
        rule = "-" * (width + value_width + 3)
        lines = [rule, *(f"{name:<{width}} | {value:>{value_width}}" for name, value in rows), rule]
        return "\n".join(lines)


def _or_none(value: float) -> float | None:
    """``value`` as a float, or None for NaN (JSON has no NaN)."""
    return None if math.isnan(value) else float(value)


def flatten_robots(obs: dict[str, np.ndarray], rows: np.ndarray) -> dict[str, np.ndarray]:
    """Per-robot observations of the selected robots, one leading axis R.

    Args:
        obs: batched observations with leading (B, N) axes.
        rows: (B, N) bool, the robots to keep (R = rows.sum()).

    Returns:
        dict of arrays with leading axis R, in (world, robot) order.
    """
    return {key: value[rows] for key, value in obs.items()}  # (B, N, ...) -> (R, ...)


def evaluate(
    policy: Policy,
    config: EnvConfig,
    episodes: int = 500,
    seed: int = 0,
    num_worlds: int | None = None,
    progress: bool = False,
    record_first: bool = False,
    disturbance: Disturbance | None = None,
) -> EvalResult:
    """Run ``episodes`` episodes of ``policy`` on ``config``'s task and measure them.

    Args:
        policy: maps R robot observations to R actions.
        config: the task (n_robots, n_obstacles, target_speed) and every constant.
        episodes: episodes to run (>= 1).
        seed: seed of the simulator's generator (layouts and target tie-breaks).
        num_worlds: worlds stepped together (default ``min(episodes, 100)``); results depend on it.
        progress: show a tqdm bar of finished episodes on stderr.
        record_first: keep the state of every step of the first episode, for rendering.
        disturbance: lost messages, sensing noise or a robot that drops out (``sim.disturbance``), drawn from
            a generator of its own seeded by ``seed``; None: a clean run.

    Returns:
        The metrics and per-episode arrays.

    Raises:
        ValueError: ``episodes`` or ``num_worlds`` below 1.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes={episodes!r} is out of range [1, inf)")
    if num_worlds is None:
        num_worlds = min(episodes, DEFAULT_NUM_WORLDS)
    if isinstance(num_worlds, bool) or not isinstance(num_worlds, int) or num_worlds < 1:
        raise ValueError(f"num_worlds={num_worlds!r} is out of range [1, inf)")
    b = min(num_worlds, episodes)  # more worlds than episodes would only idle
    world = EncircleWorld(config, num_worlds=b, seed=seed)
    disturbance = disturbance or Disturbance()
    if disturbance.dropout_step is not None and config.n_robots < 3:
        raise ValueError(f"a robot can drop out only of teams of 3 or more, not n_robots={config.n_robots}")
    fault_rng = np.random.default_rng([seed, 1])  # the disturbance's own draws: the layouts stay those of seed

    def sensed() -> dict[str, np.ndarray]:
        if not disturbance.changes_observation:
            return world.observe()
        return observe_disturbed(world.state, world.geometry, config, disturbance, fault_rng)

    world.reset()
    obs = sensed()

    success = np.zeros(episodes, bool)
    collided = np.zeros(episodes, bool)
    length = np.zeros(episodes, np.int64)
    per_step_reward = np.zeros(episodes)
    on_circle = np.zeros(episodes, bool)
    on_circle[:b] = obstacle_on_circle(world.state, config)
    episode_of = np.arange(b)  # (B,) index of the episode each world is running
    running = np.ones(b, bool)  # (B,) False once a world idles
    started = b
    reward_sum = np.zeros(b)  # (B,) sum over steps of the team-mean reward
    any_collision = np.zeros(b, bool)
    robot_contact, obstacle_contact = np.zeros(b, bool), np.zeros(b, bool)  # (B,) so far this episode
    first_step, first_distance = np.zeros(b, np.int64), np.full(b, np.nan)  # (B,) of the first contact
    robot_collided, obstacle_collided = np.zeros(episodes, bool), np.zeros(episodes, bool)
    first_contact_step, first_contact_distance = np.zeros(episodes, np.int64), np.full(episodes, np.nan)
    trajectory = [world.state.select(0)] if record_first else None
    recording = record_first

    bar = tqdm(total=episodes, desc="eval", unit="ep", file=sys.stderr, disable=not progress)
    while running.any():
        rows = world.state.robot_active & running[:, None]  # (B, N) robots that act
        actions = np.zeros(rows.shape, np.int64)
        actions[rows] = policy.compute_actions(flatten_robots(obs, rows))  # (R,) -> (B, N)
        result = world.step(actions)
        obs = result.obs if not disturbance.changes_observation else sensed()
        if recording and trajectory is not None:
            trajectory.append(world.state.select(0))

        active = world.state.robot_active
        reward_sum += (result.terms.total * active).sum(1) / np.maximum(active.sum(1), 1)  # (B, N) -> (B,)
        any_collision |= result.collided.any(axis=1)
        robot_contact |= result.terms.robot_contact.any(axis=1)
        obstacle_contact |= result.terms.obstacle_contact.any(axis=1)
        first = running & (first_step == 0) & result.collided.any(axis=1)  # (B,) a first contact now
        if first.any():
            to_target = np.linalg.norm(world.state.robot_pos - world.state.target_pos[:, None], axis=-1)  # (B, N)
            touching = result.collided  # (B, N)
            mean_distance = (to_target * touching).sum(1) / np.maximum(touching.sum(1), 1)  # (B,)
            first_step[first] = world.state.steps[first]
            first_distance[first] = mean_distance[first]
        done = running & (result.terminated | result.truncated)  # (B,)
        if disturbance.dropout_step is not None:  # the first robot leaves the worlds that go on
            leaving = np.zeros(rows.shape, bool)
            leaving[:, 0] = running & ~done & (world.state.steps == disturbance.dropout_step)
            if leaving.any():
                world.remove_robots(leaving)
                obs = sensed()
        if not done.any():
            continue
        finished = episode_of[done]
        success[finished] = result.encircled[done]
        collided[finished] = any_collision[done]
        robot_collided[finished] = robot_contact[done]
        obstacle_collided[finished] = obstacle_contact[done]
        first_contact_step[finished] = first_step[done]
        first_contact_distance[finished] = first_distance[done]
        length[finished] = world.state.steps[done]
        per_step_reward[finished] = reward_sum[done] / world.state.steps[done]
        bar.update(len(finished))
        if recording and done[0]:
            recording = False

        # Restart as many finished worlds as there are episodes left to start; the rest idle.
        restart = done & (np.cumsum(done) <= episodes - started)
        running &= ~(done & ~restart)
        if restart.any():
            count = int(restart.sum())
            episode_of[restart] = np.arange(started, started + count)
            started += count
            reward_sum[restart] = 0.0
            any_collision[restart] = False
            robot_contact[restart] = obstacle_contact[restart] = False
            first_step[restart], first_distance[restart] = 0, np.nan
            world.reset(restart)
            obs = sensed()
            on_circle[episode_of[restart]] = obstacle_on_circle(world.state, config)[restart]
    bar.close()

    mel = float(length[success].mean()) if success.any() else math.nan
    return EvalResult(
        success_rate=float(success.mean()),
        collision_free_success_rate=float((success & ~collided).mean()),
        mean_per_step_reward=float(per_step_reward.mean()),
        mean_episode_length=mel,
        collision_rate=float(collided.mean()),
        episodes=episodes,
        config=config,
        success=success,
        collided=collided,
        length=length,
        per_step_reward=per_step_reward,
        obstacle_on_circle=on_circle,
        robot_collided=robot_collided,
        obstacle_collided=obstacle_collided,
        first_contact_step=first_contact_step,
        first_contact_distance=first_contact_distance,
        trajectory=trajectory,
        disturbance=disturbance,
    )
