"""The escaping target (paper Sec. IV-A, Fig. 5)."""

from __future__ import annotations

import numpy as np

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.geometry import TeamGeometry
from rllib_encircle.sim.state import WorldState

# Gaps within this angle (rad) of the largest count as tied.
TIE_TOLERANCE = 1e-9


def largest_gap(geom: TeamGeometry, rng: np.random.Generator) -> np.ndarray:
    """(B,) bearing rank whose gap to its successor is the largest; ties broken at random.

    The generator is drawn from only in worlds that have a tie, so a batch of worlds and the same
    worlds stepped one by one give the same result.
    """
    gap = geom.gap  # (B, N)
    widest = gap.max(axis=1, keepdims=True)
    tied = geom.pair_valid & (gap >= widest - TIE_TOLERANCE)  # (B, N)
    pick = np.argmax(tied, axis=1)
    multi = np.flatnonzero(tied.sum(axis=1) > 1)
    for b in multi:  # only worlds with exact ties; rare outside hand-built layouts
        pick[b] = rng.choice(np.flatnonzero(tied[b]))
    return pick


def gap_heading(first_rel: np.ndarray, second_rel: np.ndarray, start: np.ndarray, gap: np.ndarray) -> np.ndarray:
    """(B, 2) unit heading through a bearing gap (paper Fig. 5).

    Below pi the heading points at the midpoint of the two robots that bound the gap. At pi or more
    that midpoint lies behind the target, on the robots' side, so the heading follows the gap's
    bisector instead.

    Args:
        first_rel: (B, 2) position of the robot that opens the gap, relative to the target.
        second_rel: (B, 2) position of the robot that closes it, relative to the target.
        start: (B,) bearing of ``first_rel``.
        gap: (B,) counter-clockwise angle of the gap (finite).
    """
    midpoint = 0.5 * (first_rel + second_rel)
    mid_norm = np.linalg.norm(midpoint, axis=1)
    bisector = start + 0.5 * gap
    along = np.stack([np.cos(bisector), np.sin(bisector)], axis=1)
    use_mid = (gap < np.pi - TIE_TOLERANCE) & (mid_norm > 1e-9)
    return np.where(use_mid[:, None], midpoint / np.maximum(mid_norm, 1e-12)[:, None], along)


def escape_direction(state: WorldState, geom: TeamGeometry, rng: np.random.Generator) -> np.ndarray:
    """(B, 2) unit escape heading of each target: through the largest angular gap between
    bearing-adjacent robots (see :func:`gap_heading`), ties broken at random."""
    b_idx = np.arange(state.num_worlds)
    rank = largest_gap(geom, rng)
    first = geom.order[b_idx, rank]
    second = geom.successor[b_idx, rank]
    rel = state.robot_pos - state.target_pos[:, None, :]  # (B, N, 2)
    return gap_heading(rel[b_idx, first], rel[b_idx, second], geom.bearing[b_idx, first], geom.gap[b_idx, rank])


def move_target(state: WorldState, heading: np.ndarray, config: EnvConfig) -> tuple[np.ndarray, np.ndarray]:
    """New target (pos, vel), each (B, 2), after moving at ``target_speed`` along ``heading`` (B, 2).

    The target slides around obstacles (pushed back onto their surface) and stays inside the arena.
    Where the push and the walls disagree (an obstacle close to a wall, or two obstacles close
    together), the target keeps its place for this step: its previous position was clear.
    """
    limit = config.arena_half_size - config.target_radius
    clearance = config.target_radius + config.obstacle_radius
    pos = np.clip(state.target_pos + heading * (state.target_speed * config.dt)[:, None], -limit, limit)
    for k in range(state.obstacle_pos.shape[1]):  # M is small; each obstacle pushes the target out
        offset = pos - state.obstacle_pos[:, k]  # (B, 2)
        dist = np.linalg.norm(offset, axis=1)
        inside = state.obstacle_active[:, k] & (dist < clearance)
        direction = np.where(dist[:, None] > 1e-12, offset / np.maximum(dist, 1e-12)[:, None], heading)
        pos = np.where(inside[:, None], state.obstacle_pos[:, k] + direction * clearance, pos)
    outside = (np.abs(pos) > limit + 1e-12).any(axis=1)
    gap = np.linalg.norm(pos[:, None, :] - state.obstacle_pos, axis=2)  # (B, M)
    overlap = (state.obstacle_active & (gap < clearance - 1e-9)).any(axis=1)
    pos = np.where((outside | overlap)[:, None], state.target_pos, pos)
    return pos, (pos - state.target_pos) / config.dt
