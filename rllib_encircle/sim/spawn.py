"""Random initial layouts: robots, target and obstacles uniformly in the arena, without overlap.

Optionally (``EnvConfig.obstacle_on_circle``) a share of the layouts puts the first obstacle in the band
around the target's rho circle where it blocks a slot: the hard case of the task, for training on it.
"""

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
    the non-overlapping ones. With ``config.obstacle_on_circle`` p > 0, each world with an obstacle is
    chosen with probability p (once, before the redraws) to have its first obstacle's centre at a
    uniform bearing and a uniform distance within ``config.blocking_band`` of the rho circle around the
    target (never overlapping the target). With p = 0 no extra random numbers are drawn, so seeded
    layouts are those of the paper's uniform rule.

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
    first_obstacle = n_max + 1  # entity index
    on_circle = np.zeros(w, bool)  # (W,) worlds whose first obstacle goes on the rho circle
    if config.obstacle_on_circle > 0.0 and m_max > 0:
        on_circle = state.obstacle_active[:, 0] & (rng.uniform(size=w) < config.obstacle_on_circle)
    band = config.blocking_band
    near = max(config.encircle_radius - band, config.target_radius + config.obstacle_radius)
    far = config.encircle_radius + band
    pending = np.arange(w)
    points = np.zeros((w, len(radii), 2))
    for _ in range(config.max_spawn_tries):
        draw = rng.uniform(-1.0, 1.0, size=(len(pending), len(radii), 2)) * limit[None, :, None]
        ok = np.ones(len(pending), bool)
        placed = on_circle[pending]  # (W',)
        if placed.any():
            count = int(placed.sum())
            bearing = rng.uniform(0.0, 2.0 * np.pi, size=count)
            distance = rng.uniform(near, far, size=count)
            centre = draw[placed, n_max] + distance[:, None] * np.stack([np.cos(bearing), np.sin(bearing)], 1)
            draw[placed, first_obstacle] = centre
            ok[placed] = (np.abs(centre) <= limit[first_obstacle]).all(axis=1)  # fully inside the arena
        dist = pairwise_distances(draw, draw)  # (W', E, E)
        both = present[pending][:, :, None] & present[pending][:, None, :]
        overlap = both & (dist < min_dist[None]) & ~np.eye(len(radii), dtype=bool)[None]
        ok &= ~overlap.any(axis=(1, 2))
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
