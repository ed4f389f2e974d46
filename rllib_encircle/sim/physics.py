"""MPE double-integrator physics for the robots: action forces, soft contacts, damping, speed clip."""

from __future__ import annotations

import numpy as np

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.geometry import TeamGeometry
from rllib_encircle.sim.state import WorldState

# Unit force directions of the four axis accelerations: +x, -x, +y, -y.
AXIS_DIRECTIONS = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])


def action_table(config: EnvConfig) -> np.ndarray:
    """(A, 2) force (N) of each discrete action, A = ``config.n_actions``.

    Rows 0-3 push along +x, -x, +y, -y with ``action_force``; then the no-op (zero) when
    ``noop_action``; then, when ``fine_actions``, the same four axes at ``fine_action_scale`` of it.
    """
    rows = [AXIS_DIRECTIONS * config.action_force]
    if config.noop_action:
        rows.append(np.zeros((1, 2)))
    if config.fine_actions:
        rows.append(AXIS_DIRECTIONS * config.action_force * config.fine_action_scale)
    return np.concatenate(rows)


def action_forces(actions: np.ndarray, active: np.ndarray, config: EnvConfig) -> np.ndarray:
    """(B, N, 2) forces of the discrete ``actions`` (B, N) int; inactive robots get none.

    Raises:
        ValueError: an action of an active robot is outside [0, n_actions).
    """
    actions = np.asarray(actions)
    if actions.shape != active.shape:
        raise ValueError(f"actions must have shape {active.shape} (B, N_max), got {actions.shape}")
    bad = active & ((actions < 0) | (actions >= config.n_actions))
    if bad.any():
        raise ValueError(f"actions must be in [0, {config.n_actions - 1}], got {actions[bad][:5].tolist()}")
    safe = np.where(active, actions, 0).astype(np.int64)
    return np.where(active[..., None], action_table(config)[safe], 0.0)


# MPE's penetration k * log(1 + exp(-(dist - min_dist) / k)) is below k * exp(-CUTOFF) past
# CUTOFF margins of clearance; such pairs are skipped (their force is under 1e-10 N).
CONTACT_CUTOFF = 25.0


def _soft_contact(
    pos_a: np.ndarray, pos_b: np.ndarray, dist: np.ndarray, min_dist: float, config: EnvConfig
) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """MPE's contact force on entity a of each pair closer than the cutoff.

    Args:
        pos_a: (B, P, 2) positions of the pushed entities.
        pos_b: (B, Q, 2) positions of the pushing entities.
        dist: (B, P, Q) centre distances (inf for pairs that do not interact).

    Returns:
        (b, p) indices of the near pairs and their forces on a, shape (K, 2).
    """
    k = config.contact_margin
    b, p, q = np.nonzero(dist < min_dist + CONTACT_CUTOFF * k)
    d = dist[b, p, q]
    delta = pos_a[b, p] - pos_b[b, q]  # (K, 2)
    penetration = np.logaddexp(0.0, -(d - min_dist) / k) * k
    scale = np.where(d > 0.0, config.contact_force * penetration / np.maximum(d, 1e-12), 0.0)
    return (b, p), delta * scale[:, None]


def contact_forces(state: WorldState, geom: TeamGeometry, config: EnvConfig) -> np.ndarray:
    """(B, N, 2) soft contact forces on each robot from other robots, obstacles and the target.

    Obstacles are static and the target moves by its own rule, so only robots are pushed.
    ``geom`` is the geometry of ``state`` (its inf distances mark pairs that do not interact).
    """
    force = np.zeros_like(state.robot_pos)
    pairs = [
        (state.robot_pos, geom.robot_dist, 2 * config.robot_radius),
        (state.obstacle_pos, geom.obstacle_dist, config.robot_radius + config.obstacle_radius),
        (state.target_pos[:, None, :], geom.target_dist[:, :, None], config.robot_radius + config.target_radius),
    ]
    for others, dist, min_dist in pairs:
        index, f = _soft_contact(state.robot_pos, others, dist, min_dist, config)
        np.add.at(force, index, f)
    return force


def integrate(pos: np.ndarray, vel: np.ndarray, force: np.ndarray, config: EnvConfig) -> tuple[np.ndarray, np.ndarray]:
    """One MPE integration step: damp, accelerate, clip speed, move.

    Args:
        pos: (B, N, 2) positions.
        vel: (B, N, 2) velocities.
        force: (B, N, 2) total forces.

    Returns:
        New (pos, vel), both (B, N, 2).
    """
    vel = vel * (1.0 - config.damping) + force / config.robot_mass * config.dt
    speed = np.sqrt(np.einsum("bnc,bnc->bn", vel, vel))[..., None]  # (B, N, 1)
    vel = np.where(speed > config.max_speed, vel / np.maximum(speed, 1e-12) * config.max_speed, vel)
    return pos + vel * config.dt, vel


def step_robots(
    state: WorldState, geom: TeamGeometry, actions: np.ndarray, config: EnvConfig
) -> tuple[np.ndarray, np.ndarray]:
    """New robot (pos, vel), each (B, N, 2), after applying ``actions`` (B, N) for one step."""
    force = action_forces(actions, state.robot_active, config) + contact_forces(state, geom, config)
    pos, vel = integrate(state.robot_pos, state.robot_vel, force, config)
    active = state.robot_active[..., None]
    return np.where(active, pos, state.robot_pos), np.where(active, vel, 0.0)
