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
    the non-overlapping ones. A world still overlapping after ``config.max_spawn_tries`` redraws (whole
    redraws almost never succeed beyond about 40 robots) is placed one entity at a time instead
    (:func:`_one_at_a_time`): each layout is still overlap-free and inside the arena, but no longer exactly
    uniform among such layouts. With ``config.obstacle_on_circle`` p > 0, each world with an obstacle is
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
        RuntimeError: not even one entity at a time fits (the arena is too crowded).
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
    for world in pending:  # crowded worlds (n of about 40 and more): one entity at a time
        points[world] = _one_at_a_time(
            rng, radii, present[world], limit, config, world_on_circle=bool(on_circle[world]), near=near, far=far
        )
    state.robot_pos[:] = np.where(state.robot_active[..., None], points[:, :n_max], 0.0)
    state.target_pos[:] = points[:, n_max]
    state.obstacle_pos[:] = np.where(state.obstacle_active[..., None], points[:, n_max + 1 :], 0.0)
    return state


def _one_at_a_time(
    rng: np.random.Generator,
    radii: np.ndarray,
    present: np.ndarray,
    limit: np.ndarray,
    config: EnvConfig,
    *,
    world_on_circle: bool,
    near: float,
    far: float,
) -> np.ndarray:
    """(E, 2) points of one world, placed in turn: target, obstacles, robots (random sequential placement).

    Each entity is drawn uniformly inside the arena until it overlaps none placed before it, up to
    ``config.max_spawn_tries`` draws; the first obstacle of an ``on_circle`` world is drawn in the rho band
    around the target, as :func:`spawn` does.

    Args:
        radii: (E,) entity radii, in the order robots, target, obstacles.
        present: (E,) which entities the world has.
        limit: (E,) largest |coordinate| of each entity's centre.

    Raises:
        RuntimeError: an entity found no free spot.
    """
    n_max = config.max_robots
    target, first_obstacle = n_max, n_max + 1
    points = np.zeros((len(radii), 2))
    order = [target, *range(first_obstacle, len(radii)), *range(n_max)]
    placed: list[int] = []
    for entity in (e for e in order if present[e]):
        for _ in range(config.max_spawn_tries):
            if entity == first_obstacle and world_on_circle:
                bearing = rng.uniform(0.0, 2.0 * np.pi)
                point = points[target] + rng.uniform(near, far) * np.array([np.cos(bearing), np.sin(bearing)])
                if (np.abs(point) > limit[entity]).any():
                    continue
            else:
                point = rng.uniform(-1.0, 1.0, size=2) * limit[entity]
            gaps = np.linalg.norm(points[placed] - point, axis=1) - radii[placed] - radii[entity]
            if (gaps >= 0.0).all():
                points[entity] = point
                placed.append(entity)
                break
        else:
            raise RuntimeError(
                f"no overlap-free layout: too many robots or obstacles for an arena of half size "
                f"{config.arena_half_size} (one entity found no free spot in {config.max_spawn_tries} draws)"
            )
    return points
