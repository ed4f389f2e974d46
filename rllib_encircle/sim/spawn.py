"""Random initial layouts: robots, target and obstacles uniformly in the arena, without overlap."""

from __future__ import annotations

import numpy as np

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.geometry import pairwise_distances
from rllib_encircle.sim.state import WorldState


def spawn(
    rng: np.random.Generator,
    n_robots: np.ndarray,
    n_obstacles: np.ndarray,
    target_speed: np.ndarray,
    config: EnvConfig,
) -> WorldState:
    """Fresh worlds with entities placed uniformly at random, fully inside the arena, none overlapping.

    Worlds with an overlap are redrawn whole (rejection sampling), so each layout is uniform among
    the non-overlapping ones.

    Args:
        rng: the env's generator.
        n_robots: (W,) team size of each new world.
        n_obstacles: (W,) obstacle count of each new world.
        target_speed: (W,) escape speed of each new world.

    Returns:
        A state of W worlds, padded to ``max_robots`` / ``max_obstacles``.

    Raises:
        RuntimeError: no layout found in ``max_spawn_tries`` rounds (the arena is too crowded).
    """
    w = len(n_robots)
    n_max, m_max = config.max_robots, config.max_obstacles
    state = WorldState.zeros(w, n_max, m_max)
    state.robot_active[:] = np.arange(n_max)[None, :] < np.asarray(n_robots)[:, None]
    state.obstacle_active[:] = np.arange(m_max)[None, :] < np.asarray(n_obstacles)[:, None]
    state.target_speed[:] = target_speed
    # Entity order: robots, target, obstacles. (E,) radii and (W, E) masks.
    radii = np.concatenate(
        [np.full(n_max, config.robot_radius), [config.target_radius], np.full(m_max, config.obstacle_radius)]
    )
    present = np.concatenate([state.robot_active, np.ones((w, 1), bool), state.obstacle_active], axis=1)
    min_dist = radii[:, None] + radii[None, :]  # (E, E)
    limit = config.arena_half_size - radii  # (E,)
    pending = np.arange(w)
    points = np.zeros((w, len(radii), 2))
    for _ in range(config.max_spawn_tries):
        draw = rng.uniform(-1.0, 1.0, size=(len(pending), len(radii), 2)) * limit[None, :, None]
        dist = pairwise_distances(draw, draw)  # (W', E, E)
        both = present[pending][:, :, None] & present[pending][:, None, :]
        overlap = both & (dist < min_dist[None]) & ~np.eye(len(radii), dtype=bool)[None]
        ok = ~overlap.any(axis=(1, 2))
        points[pending[ok]] = draw[ok]
        pending = pending[~ok]
        if len(pending) == 0:
            break
    else:
        raise RuntimeError(
            f"no overlap-free layout in {config.max_spawn_tries} tries: too many robots or obstacles "
            f"for an arena of half size {config.arena_half_size}"
        )
    state.robot_pos[:] = np.where(state.robot_active[..., None], points[:, :n_max], 0.0)
    state.target_pos[:] = points[:, n_max]
    state.obstacle_pos[:] = np.where(state.obstacle_active[..., None], points[:, n_max + 1 :], 0.0)
    return state
