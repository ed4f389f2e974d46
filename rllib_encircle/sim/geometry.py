"""Geometry of the team, computed once per step and shared by reward, success, escape and observation.

Shapes: B worlds, N robot slots, M obstacle slots. Inactive slots get ``inf`` distances and are
left out of every order, pair and graph.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.state import WorldState

TWO_PI = 2.0 * np.pi


def pairwise_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Centre-to-centre distances.

    Args:
        a: (B, P, 2) points.
        b: (B, Q, 2) points.

    Returns:
        (B, P, Q) distances ``|a[:, p] - b[:, q]|``.
    """
    # Split x and y: several times faster than a reduction over a trailing axis of length 2.
    dx = a[:, :, None, 0] - b[:, None, :, 0]  # (B, P, Q)
    dy = a[:, :, None, 1] - b[:, None, :, 1]
    return np.sqrt(dx * dx + dy * dy)


def bearings(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Angles of ``points`` (B, N, 2) seen from ``centre`` (B, 2), in (-pi, pi]; shape (B, N)."""
    rel = points - centre[:, None, :]
    return np.arctan2(rel[..., 1], rel[..., 0])


def bearing_cycle(bearing: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Robots in counter-clockwise bearing order, their successors, and the angular gaps between.

    Args:
        bearing: (B, N) bearings around the target.
        active: (B, N) bool mask of robots in the team.

    Returns:
        first: (B, N) robot index at rank k (active robots first, by increasing bearing).
        second: (B, N) robot index at rank k + 1, wrapping to rank 0 after the last active robot.
        gap: (B, N) counter-clockwise angle from ``first`` to ``second`` in (0, 2 pi]
            (0 only for equal bearings); ``-inf`` for ranks past the team size.
        valid: (B, N) bool, rank k < n.
    """
    _, n_slots = bearing.shape
    n_active = active.sum(axis=1)  # (B,)
    order = np.argsort(np.where(active, bearing, np.inf), axis=1, kind="stable")  # (B, N)
    rank = np.arange(n_slots)[None, :]  # (1, N)
    valid = rank < n_active[:, None]
    last = rank == (n_active[:, None] - 1)
    nxt = np.where(rank + 1 < n_active[:, None], rank + 1, 0)  # (B, N)
    second = np.take_along_axis(order, nxt, axis=1)
    sorted_bearing = np.take_along_axis(bearing, order, axis=1)
    gap = np.take_along_axis(sorted_bearing, nxt, axis=1) - sorted_bearing
    gap = np.where(last, gap + TWO_PI, gap)
    gap = np.where(valid, gap, -np.inf)
    return order, second, gap, valid


def k_hop_reach(adjacency: np.ndarray, active: np.ndarray, hops: int) -> np.ndarray:
    """Which robots each robot hears from within ``hops`` graph hops (itself included).

    Args:
        adjacency: (B, N, N) bool communication graph, no self edges.
        active: (B, N) bool mask of robots in the team.
        hops: K >= 1.

    Returns:
        (B, N, N) bool; [b, i, j] is True when j is at most K hops from i (i == j for active i).
    """
    _, n_slots = active.shape
    eye = np.eye(n_slots, dtype=bool)[None] & active[:, :, None]  # (B, N, N)
    step = (adjacency | eye).astype(np.float32)
    reach = eye.astype(np.float32)
    for _ in range(hops):
        reach = np.minimum(reach @ step, 1.0)
    return reach > 0


@dataclass
class TeamGeometry:
    """Distances, graph and bearing order of B worlds (see :func:`team_geometry`).

    Attributes:
        target_dist: (B, N) robot-to-target centre distances (inf for inactive).
        robot_dist: (B, N, N) robot-to-robot centre distances (inf on the diagonal and for inactive).
        obstacle_dist: (B, N, M) robot-to-obstacle centre distances (inf for inactive).
        comm: (B, N, N) bool communication edges (distance < comm_range, no self edges).
        reach: (B, N, N) bool K-hop reachability (self included).
        bearing: (B, N) bearing of each robot around the target.
        order: (B, N) robot at each bearing rank.
        successor: (B, N) robot at the next bearing rank (cyclic).
        gap: (B, N) angular gap from ``order`` to ``successor`` (-inf past the team).
        pair_valid: (B, N) bool, ranks that form a bearing-adjacent pair.
        pair_dist: (B, N) distance between ``order`` and ``successor`` (nan past the team).
    """

    target_dist: np.ndarray
    robot_dist: np.ndarray
    obstacle_dist: np.ndarray
    comm: np.ndarray
    reach: np.ndarray
    bearing: np.ndarray
    order: np.ndarray
    successor: np.ndarray
    gap: np.ndarray
    pair_valid: np.ndarray
    pair_dist: np.ndarray


def obstacle_on_circle(state: WorldState, config: EnvConfig) -> np.ndarray:
    """(B,) bool: some active obstacle's centre lies within ``config.blocking_band`` of the rho circle
    around the target, so it blocks a slot of the encirclement (the task's hard layouts).

    Example:
        >>> state = WorldState.zeros(2, 2, 1)
        >>> state.obstacle_active[:] = True
        >>> state.obstacle_pos[:] = [[[0.3, 0.0]], [[0.8, 0.0]]]  # 0.06 and 0.56 m off the 0.24 m circle
        >>> obstacle_on_circle(state, EnvConfig()).tolist()
        [True, False]
    """
    distance = np.linalg.norm(state.obstacle_pos - state.target_pos[:, None, :], axis=2)  # (B, M)
    off = np.abs(distance - config.encircle_radius)  # (B, M) centre to circle
    return (state.obstacle_active & (off < config.blocking_band)).any(axis=1)


def drop_links(geom: TeamGeometry, active: np.ndarray, config: EnvConfig, rng: np.random.Generator) -> TeamGeometry:
    """``geom`` with each directed link of ``comm`` down with probability ``config.message_loss`` (i may hear j
    while j misses i) and the K-hop reach recomputed over the links still up; ``geom`` itself when lossless.

    Args:
        geom: the true geometry; active: (B, N) robots in the team; rng: the draws of the links.
    """
    if config.message_loss <= 0.0:
        return geom
    comm = geom.comm & (rng.random(geom.comm.shape) >= config.message_loss)  # (B, N, N)
    return dataclasses.replace(geom, comm=comm, reach=k_hop_reach(comm, active, config.comm_hops))


def team_geometry(state: WorldState, config: EnvConfig) -> TeamGeometry:
    """Compute every geometric quantity the simulator needs, once, for B worlds."""
    active = state.robot_active  # (B, N)
    both = active[:, :, None] & active[:, None, :]  # (B, N, N)
    n_slots = active.shape[1]
    both &= ~np.eye(n_slots, dtype=bool)[None]

    rel_target = state.robot_pos - state.target_pos[:, None, :]  # (B, N, 2)
    target_dist = np.where(active, np.sqrt(np.einsum("bnc,bnc->bn", rel_target, rel_target)), np.inf)
    robot_dist = pairwise_distances(state.robot_pos, state.robot_pos)
    robot_dist = np.where(both, robot_dist, np.inf)
    obstacle_dist = pairwise_distances(state.robot_pos, state.obstacle_pos)  # (B, N, M)
    obstacle_dist = np.where(active[:, :, None] & state.obstacle_active[:, None, :], obstacle_dist, np.inf)

    comm = robot_dist < config.comm_range
    reach = k_hop_reach(comm, active, config.comm_hops)

    bearing = np.arctan2(rel_target[..., 1], rel_target[..., 0])
    order, successor, gap, pair_valid = bearing_cycle(bearing, active)
    b_idx = np.arange(state.num_worlds)[:, None]
    pair_dist = np.where(pair_valid, robot_dist[b_idx, order, successor], np.nan)
    # n = 2: the pair (a, b) and its wrap (b, a) are the same pair at the same distance, so means over
    # the n cyclic pairs equal the mean over the one real pair.
    return TeamGeometry(
        target_dist=target_dist,
        robot_dist=robot_dist,
        obstacle_dist=obstacle_dist,
        comm=comm,
        reach=reach,
        bearing=bearing,
        order=order,
        successor=successor,
        gap=gap,
        pair_valid=pair_valid,
        pair_dist=pair_dist,
    )
