"""One step's numbers as an ``encircle.EpisodeMetrics`` message (fields in ``schema.py``).

Per robot: action, R_i and its three terms (eqs. (5)-(7)), signed distance error to the rho circle,
the nearest surface gap d_min, the bearing gap to the next robot, collision, position and velocity.
Per team: encircled (Definition 1), the largest bearing gap, the team-mean reward, the number of
robots colliding, the target's position and velocity.

At reset there is no action and no reward yet: ``action`` is -1 and every reward field is NaN
(Foxglove's Plot panel leaves NaN out).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rllib_encircle.episode_log.schema import EpisodeMetrics, RobotMetrics, timestamp
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.geometry import TeamGeometry
from rllib_encircle.sim.reward import encircled, min_surface_gap, reward_terms
from rllib_encircle.sim.state import WorldState
from rllib_encircle.sim.world import StepResult

NO_ACTION = -1
"""``action`` at reset."""


@dataclass
class StepNumbers:
    """One world's share of a :class:`~rllib_encircle.sim.world.StepResult` (n = robots in the team).

    Attributes:
        actions: (N,) int actions of the step (entries of inactive slots ignored).
        reward: (N,) R_i.
        collision: (N,) R_i^c of eq. (5).
        radius: R^o of eq. (6).
        spacing: R^d of eq. (7).
        min_gap: (N,) d_min.
        collided: (N,) bool.
        encircled: Definition 1 after the step.
        terminated: the target is encircled (the episode ends).
        truncated: the time limit was reached without encirclement.
    """

    actions: np.ndarray
    reward: np.ndarray
    collision: np.ndarray
    radius: float
    spacing: float
    min_gap: np.ndarray
    collided: np.ndarray
    encircled: bool
    terminated: bool
    truncated: bool

    @staticmethod
    def from_result(result: StepResult, actions: np.ndarray, world_index: int = 0) -> StepNumbers:
        """World ``world_index``'s numbers from a step of B worlds.

        Args:
            result: what ``EncircleWorld.step`` returned.
            actions: (B, N) actions passed to that step, or (N,) for world ``world_index`` alone.
            world_index: b.
        """
        b = world_index
        n_slots = result.reward.shape[1]
        acts = np.asarray(actions)
        acts = acts[b] if acts.ndim == 2 else acts
        if acts.shape != (n_slots,):
            raise ValueError(f"actions must have shape (B, {n_slots}) or ({n_slots},), got {np.shape(actions)}")
        return StepNumbers(
            actions=acts.astype(np.int64),
            reward=result.reward[b],
            collision=result.terms.collision[b],
            radius=float(result.terms.radius[b]),
            spacing=float(result.terms.spacing[b]),
            min_gap=result.terms.min_gap[b],
            collided=result.collided[b],
            encircled=bool(result.encircled[b]),
            terminated=bool(result.terminated[b]),
            truncated=bool(result.truncated[b]),
        )

    @staticmethod
    def from_state(world: WorldState, geometry: TeamGeometry, config: EnvConfig, actions: np.ndarray) -> StepNumbers:
        """The same numbers recomputed from the state after the step (B = 1), as the simulator computes them.

        Rewards and Definition 1 depend only on the state after the step, so a caller that kept no
        ``StepResult`` (e.g. an RLlib callback that sees only the env's ``world.state``) can still record.

        Args:
            world: the world after the step, B = 1.
            geometry: ``team_geometry(world, config)``.
            config: the episode's config.
            actions: (N,) or (1, N) actions of the step.
        """
        terms = reward_terms(world, geometry, config)
        done = bool(encircled(world, geometry, config)[0])
        acts = np.asarray(actions).reshape(-1)
        return StepNumbers(
            actions=acts.astype(np.int64),
            reward=terms.total[0],
            collision=terms.collision[0],
            radius=float(terms.radius[0]),
            spacing=float(terms.spacing[0]),
            min_gap=terms.min_gap[0],
            collided=terms.collided[0],
            encircled=done,
            terminated=done,
            truncated=bool(world.steps[0] >= config.max_steps) and not done,
        )


def robot_bearing_gaps(geom: TeamGeometry) -> np.ndarray:
    """(B, N) angle from each robot to the next one counter-clockwise around the target (NaN for inactive).

    ``geom.gap`` is by bearing rank; this puts rank k's gap on robot ``geom.order[:, k]``.
    """
    gaps = np.full(geom.gap.shape, np.nan)
    b_idx = np.broadcast_to(np.arange(geom.gap.shape[0])[:, None], geom.gap.shape)  # (B, N)
    valid = geom.pair_valid
    gaps[b_idx[valid], geom.order[valid]] = geom.gap[valid]
    return gaps


def episode_metrics(
    world: WorldState,
    geometry: TeamGeometry,
    config: EnvConfig,
    step: StepNumbers | None,
    time_ns: int,
) -> Any:
    """The ``encircle.EpisodeMetrics`` message of one world (B = 1).

    Args:
        world: the world after the step (or after reset), B = 1.
        geometry: ``team_geometry(world, config)``.
        config: rho and the radii.
        step: the step's numbers, or None at reset.
        time_ns: simulation time of the state (ns).
    """
    if world.num_worlds != 1:
        raise ValueError(f"world must hold one world (B = 1), got B = {world.num_worlds}; use state.select(b)")
    active = world.robot_active[0]  # (N,)
    distance_error = geometry.target_dist[0] - config.encircle_radius  # (N,)
    bearing_gap = robot_bearing_gaps(geometry)[0]
    if step is None:
        min_gap = min_surface_gap(geometry, config)[0]
        collided = active & (min_gap < 0.0)
        is_encircled = bool(encircled(world, geometry, config)[0])
    else:
        min_gap, collided, is_encircled = step.min_gap, step.collided, step.encircled
    nan = float("nan")

    message = EpisodeMetrics(
        step=int(world.steps[0]),
        encircled=is_encircled,
        largest_bearing_gap=float(np.max(geometry.gap[0])),
        team_reward=nan if step is None else float(step.reward[active].mean()),
        collisions=int(collided[active].sum()),
        target_x=float(world.target_pos[0, 0]),
        target_y=float(world.target_pos[0, 1]),
        target_vx=float(world.target_vel[0, 0]),
        target_vy=float(world.target_vel[0, 1]),
    )
    message.timestamp.CopyFrom(timestamp(time_ns))
    pos, vel = world.robot_pos[0], world.robot_vel[0]
    for i in np.flatnonzero(active):
        message.robots.append(
            RobotMetrics(
                index=int(i),
                action=NO_ACTION if step is None else int(step.actions[i]),
                reward=nan if step is None else float(step.reward[i]),
                reward_collision=nan if step is None else float(step.collision[i]),
                reward_radius=nan if step is None else step.radius,
                reward_spacing=nan if step is None else step.spacing,
                distance_error=float(distance_error[i]),
                nearest_gap=float(min_gap[i]),
                bearing_gap=float(bearing_gap[i]),
                collided=bool(collided[i]),
                x=float(pos[i, 0]),
                y=float(pos[i, 1]),
                vx=float(vel[i, 0]),
                vy=float(vel[i, 1]),
            )
        )
    return message
