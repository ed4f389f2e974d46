"""The compound reward (paper Sec. III-C, eqs. (5)-(7)) and the encirclement test (Definition 1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.geometry import TeamGeometry
from rllib_encircle.sim.state import WorldState

# Float slack on the inclusive tolerance edges: a robot placed exactly on the edge by hand computes
# |0.29 - 0.24| = 0.05000000000000002, which must count as inside.
EDGE_SLACK = 1e-9


@dataclass
class RewardTerms:
    """The three reward terms of B worlds.

    Attributes:
        collision: (B, N) R_i^c of eq. (5) (0 for inactive robots).
        radius: (B,) R^o of eq. (6), shared by the team.
        spacing: (B,) R^d of eq. (7), shared by the team.
        min_gap: (B, N) d_min: smallest surface gap from robot i to another robot or an obstacle.
        active: (B, N) bool mask of robots in the team.
        robot_gap: (B, N) smallest surface gap from robot i to another robot.
        obstacle_gap: (B, N) smallest surface gap from robot i to an obstacle (inf without obstacles).
    """

    collision: np.ndarray
    radius: np.ndarray
    spacing: np.ndarray
    min_gap: np.ndarray
    active: np.ndarray
    robot_gap: np.ndarray
    obstacle_gap: np.ndarray

    @property
    def total(self) -> np.ndarray:
        """(B, N) R_i = R_i^c + R^o + R^d, zero for inactive robots."""
        return np.where(self.active, self.collision + (self.radius + self.spacing)[:, None], 0.0)

    @property
    def collided(self) -> np.ndarray:
        """(B, N) bool: robot i overlaps another robot or an obstacle (d_min < 0)."""
        return self.active & (self.min_gap < 0.0)

    @property
    def robot_contact(self) -> np.ndarray:
        """(B, N) bool: robot i overlaps another robot."""
        return self.active & (self.robot_gap < 0.0)

    @property
    def obstacle_contact(self) -> np.ndarray:
        """(B, N) bool: robot i overlaps an obstacle."""
        return self.active & (self.obstacle_gap < 0.0)


def surface_gaps(geom: TeamGeometry, config: EnvConfig) -> tuple[np.ndarray, np.ndarray]:
    """(B, N) smallest gap between robot i's disc and another robot's, and (B, N) and an obstacle's (inf
    without obstacles): negative where they overlap."""
    to_robots = geom.robot_dist.min(axis=2) - 2.0 * config.robot_radius
    if geom.obstacle_dist.shape[2] == 0:
        return to_robots, np.full_like(to_robots, np.inf)
    to_obstacles = geom.obstacle_dist.min(axis=2) - (config.robot_radius + config.obstacle_radius)
    return to_robots, to_obstacles


def min_surface_gap(geom: TeamGeometry, config: EnvConfig) -> np.ndarray:
    """(B, N) d_min of eq. (5): smallest gap between robot i's disc and another robot's or obstacle's."""
    return np.minimum(*surface_gaps(geom, config))


def _team_mean(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(B,) mean of ``values`` (B, N) over ``mask`` (B, N)."""
    return np.where(mask, values, 0.0).sum(axis=1) / np.maximum(mask.sum(axis=1), 1)


def reward_terms(state: WorldState, geom: TeamGeometry, config: EnvConfig) -> RewardTerms:
    """All reward terms together, for B worlds.

    Eqs. (6) and (7) as printed sum signed errors over all pairs, which cancel (a team spread too wide on
    one side and too tight on the other scores 0); we use absolute errors over bearing-adjacent pairs.
    """
    active = state.robot_active
    n = state.n_active  # (B,)
    robot_gap, obstacle_gap = surface_gaps(geom, config)
    d_min = np.minimum(robot_gap, obstacle_gap)
    # eq. (5)
    collision = np.where(
        d_min < 0.0,
        -config.collision_penalty,
        np.where(d_min < config.comfort_distance, config.collision_gain * (d_min - config.comfort_distance), 0.0),
    )
    collision = np.where(active, collision, 0.0)
    spacing_target = 2.0 * config.encircle_radius * np.sin(np.pi / np.maximum(n, 2))  # (B,) d
    radial = geom.target_dist - config.encircle_radius  # (B, N)
    radius_err = _team_mean(np.abs(radial), active)  # eq. (6) with |.|
    pair_err = np.abs(geom.pair_dist - spacing_target[:, None])
    spacing_err = _team_mean(np.nan_to_num(pair_err), geom.pair_valid)  # eq. (7), adjacent pairs
    clip = config.reward_clip
    return RewardTerms(
        collision=collision,
        radius=-np.clip(radius_err, 0.0, clip),
        spacing=-np.clip(spacing_err, 0.0, clip),
        min_gap=d_min,
        active=active,
        robot_gap=robot_gap,
        obstacle_gap=obstacle_gap,
    )


def encircle_spacing(n: np.ndarray, config: EnvConfig) -> np.ndarray:
    """(B,) d = 2 rho sin(pi / n), the distance of bearing-adjacent robots evenly spaced on the rho circle, for
    (B,) team sizes n (n < 2 counts as 2)."""
    return 2.0 * config.encircle_radius * np.sin(np.pi / np.maximum(n, 2))


def encircled(state: WorldState, geom: TeamGeometry, config: EnvConfig) -> np.ndarray:
    """(B,) bool, Definition 1 with tolerances: every robot within ``radius_tolerance`` of the rho
    circle and every bearing-adjacent pair within ``spacing_tolerance`` of d = 2 rho sin(pi/n)
    (both inclusive)."""
    n = state.n_active
    spacing_target = encircle_spacing(n, config)
    on_circle = np.abs(geom.target_dist - config.encircle_radius) <= config.radius_tolerance + EDGE_SLACK
    radius_ok = np.all(on_circle | ~state.robot_active, axis=1)
    spaced = np.abs(geom.pair_dist - spacing_target[:, None]) <= config.spacing_tolerance + EDGE_SLACK
    spacing_ok = np.all(spaced | ~geom.pair_valid, axis=1)
    return radius_ok & spacing_ok & (n >= 2)
