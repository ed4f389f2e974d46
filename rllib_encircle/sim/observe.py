"""Observations: each robot's view of its team, restricted to what it can hear within K hops.

The layout (per robot; the batched arrays add leading (B, N) axes) is the contract documented on
the environment class:

| key             | shape          | content                                                  |
| --------------- | -------------- | -------------------------------------------------------- |
| target          | (4,)           | [v_x, v_y, p_x, p_y] of the target (absolute position)    |
| robots          | (N_max, 5)     | [v_x, v_y, p_x, p_y, distance to target] of every robot j |
| obstacles       | (N_max, M_max, 4) | [v_x, v_y, p_x, p_y] of obstacles robot j sees, nearest first |
| obstacle_mask   | (N_max, M_max) | 1 where that obstacle slot is real                        |
| robot_mask      | (N_max,)       | 1 for robots heard within K hops (itself included)        |
| adjacency       | (N_max, N_max) | communication graph among those robots, no self edges     |
| self_index      | (N_max,)       | one-hot of i                                             |
"""

from __future__ import annotations

import numpy as np

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.geometry import TeamGeometry
from rllib_encircle.sim.state import WorldState

OBS_KEYS: tuple[str, ...] = (
    "target",
    "robots",
    "obstacles",
    "obstacle_mask",
    "robot_mask",
    "adjacency",
    "self_index",
)
ROBOT_FEATURES = 5
TARGET_FEATURES = 4
OBSTACLE_FEATURES = 4


def observation_shapes(config: EnvConfig) -> dict[str, tuple[int, ...]]:
    """Per-robot shape of each observation key."""
    n, m = config.max_robots, config.max_obstacles
    return {
        "target": (TARGET_FEATURES,),
        "robots": (n, ROBOT_FEATURES),
        "obstacles": (n, m, OBSTACLE_FEATURES),
        "obstacle_mask": (n, m),
        "robot_mask": (n,),
        "adjacency": (n, n),
        "self_index": (n,),
    }


def own_sensing(state: WorldState, geom: TeamGeometry, config: EnvConfig) -> dict[str, np.ndarray]:
    """What each robot senses by itself, before any message: its own row of every team view.

    This is the input of one robot's onboard policy (:mod:`rllib_encircle.onboard`); :func:`observe` builds
    the team views from these rows and the communication graph.

    Returns:
        dict of float32 arrays with leading axes (B, N), zero for inactive robots: target (B, N, 4), robot
        (B, N, 5) [v_x, v_y, p_x, p_y, distance to target], obstacles (B, N, M, 4) nearest first,
        obstacle_mask (B, N, M).
    """
    f32 = np.float32
    active = state.robot_active  # (B, N)
    b, n = active.shape
    m = state.obstacle_pos.shape[1]
    origin = state.target_pos if config.frame == "target" else np.zeros_like(state.target_pos)  # (B, 2)

    target = np.concatenate([state.target_vel, state.target_pos], axis=1).astype(f32)  # (B, 4)
    local = np.empty((b, n, ROBOT_FEATURES), f32)  # (B, N, 5)
    local[..., 0:2] = state.robot_vel
    local[..., 2:4] = state.robot_pos - origin[:, None, :]
    local[..., 4] = np.where(active, geom.target_dist, 0.0)
    local *= active[..., None]

    # Obstacles each robot sees, nearest first: (B, N, M). Obstacles are static: velocity 0.
    seen = geom.obstacle_dist <= config.obstacle_view_range
    order = np.argsort(np.where(seen, geom.obstacle_dist, np.inf), axis=2, kind="stable")
    seen_sorted = np.take_along_axis(seen, order, axis=2)
    obstacle_xy = (state.obstacle_pos - origin[:, None, :]).astype(f32)  # (B, M, 2)
    obstacles = np.zeros((b, n, m, OBSTACLE_FEATURES), f32)
    obstacles[..., 2:4] = obstacle_xy[np.arange(b)[:, None, None], order]  # (B, N, M, 2)
    obstacles *= seen_sorted[..., None]
    return {
        "target": target[:, None, :] * active[..., None].astype(f32),  # (B, N, 4)
        "robot": local,
        "obstacles": obstacles,
        "obstacle_mask": seen_sorted.astype(f32),
    }


def observe(state: WorldState, geom: TeamGeometry, config: EnvConfig) -> dict[str, np.ndarray]:
    """Every robot's observation, float32, with leading axes (B, N); rows of inactive robots are zero.

    Robot i's team view holds the :func:`own_sensing` rows of the robots it hears within K hops
    (``geom.reach``) and the communication edges ``geom.comm`` among them.

    Returns:
        dict with target (B, N, 4), robots (B, N, N, 5), obstacles (B, N, N, M, 4),
        obstacle_mask (B, N, N, M), robot_mask (B, N, N), adjacency (B, N, N, N), self_index (B, N, N).
    """
    f32 = np.float32
    active = state.robot_active
    n = active.shape[1]
    own = own_sensing(state, geom, config)
    hidden_mask = ~geom.reach  # (B, N_i, N_j): robot j is beyond robot i's K hops
    hidden = np.flatnonzero(hidden_mask)
    adjacency = team_view(geom.comm.astype(f32), hidden)  # (B, N_i, N_j, N_k)
    adjacency.transpose(0, 1, 3, 2)[hidden_mask] = 0.0  # no edge into a hidden robot k either (a view)
    return {
        "target": own["target"],  # (B, N, 4)
        "robots": team_view(own["robot"], hidden),  # (B, N_i, N_j, 5)
        "obstacles": team_view(own["obstacles"], hidden),  # (B, N_i, N_j, M, 4)
        "obstacle_mask": team_view(own["obstacle_mask"], hidden),  # (B, N_i, N_j, M)
        "robot_mask": geom.reach.astype(f32),  # (B, N_i, N_j)
        "adjacency": adjacency,
        "self_index": np.eye(n, dtype=f32)[None] * active[..., None].astype(f32),  # (B, N_i, N_j)
    }


def team_view(per_robot: np.ndarray, hidden: np.ndarray) -> np.ndarray:
    """Every robot i's copy of the per-robot rows, zeroed where i cannot hear robot j.

    Args:
        per_robot: (B, N_j, ...) one row per robot j.
        hidden: flat indices into (B, N_i, N_j) where j is beyond i's K hops.

    Returns:
        (B, N_i, N_j, ...) float32.
    """
    b, n = per_robot.shape[:2]
    # A broadcast copy then zeroing the (few) hidden rows is several times faster than multiplying
    # by a mask: numpy's broadcast multiply runs slow inner loops over the short trailing axes.
    view = np.broadcast_to(per_robot[:, None], (b, n, *per_robot.shape[1:])).copy()
    view.reshape(b * n * n, -1)[hidden] = 0.0
    return view
