"""Faults a deployed team meets, for robustness tests: sensing noise and a robot that drops out.

Lost messages are the environment's own ``EnvConfig.message_loss`` (each step, each directed link is down with
probability p for all K rounds: a robot's team view then holds the robots whose broadcasts still reach it within
K hops over the links that are up, exactly what the decentralised runtime computes over the same graph,
``tests/test_onboard.py``), so that a policy can also be trained with them; a shorter radio is its
``comm_range``. The simulator's physics, reward and success test stay exact; a :class:`Disturbance` changes only
what the robots observe (and, for a drop-out, who is in the team):

- ``position_noise`` / ``velocity_noise`` σ: each step each robot's own position and velocity, as it senses
  and broadcasts them, are off by N(0, σ²) per axis (localisation and odometry error); its distance to the
  target and which obstacles it sees follow the noisy position. Who hears whom stays the true geometry.
- ``dropout_step`` s: at step s of each episode the team's first robot stops and leaves the arena (it lands,
  or is switched off); the rest go on, and success is the remaining team's encirclement (Definition 1 with
  n - 1 robots).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from rllib_encircle.sim.config import EnvConfig, check_range
from rllib_encircle.sim.geometry import TeamGeometry, team_geometry
from rllib_encircle.sim.observe import observe
from rllib_encircle.sim.state import WorldState

MAX_NOISE = 1.0
"""Largest σ accepted (m or m/s): the arena is 2 m across."""


@dataclass(frozen=True)
class Disturbance:
    """What goes wrong during an evaluation (see the module docstring); the defaults are a clean run."""

    position_noise: float = 0.0
    """σ (m) of each robot's sensed own position, per axis, each step."""
    velocity_noise: float = 0.0
    """σ (m/s) of each robot's sensed own velocity, per axis, each step."""
    dropout_step: int | None = None
    """Step (>= 1) at which the team's first robot leaves; None: nobody leaves."""

    def __post_init__(self) -> None:
        check_range("position_noise", self.position_noise, 0.0, MAX_NOISE)
        check_range("velocity_noise", self.velocity_noise, 0.0, MAX_NOISE)
        if self.dropout_step is not None:
            check_range("dropout_step", self.dropout_step, 1, 100_000, integer=True)

    @property
    def changes_observation(self) -> bool:
        """Whether observations differ from the clean simulator's."""
        return bool(self.position_noise or self.velocity_noise)

    def label(self) -> str:
        """A short name of what is disturbed ("clean" for nothing), for tables."""
        parts = [
            f"position noise {self.position_noise:g} m" if self.position_noise else "",
            f"velocity noise {self.velocity_noise:g} m/s" if self.velocity_noise else "",
            f"robot drops out at step {self.dropout_step}" if self.dropout_step is not None else "",
        ]
        return ", ".join(p for p in parts if p) or "clean"


def sensed_world(
    state: WorldState, geom: TeamGeometry, config: EnvConfig, disturbance: Disturbance, rng: np.random.Generator
) -> tuple[WorldState, TeamGeometry]:
    """The state and geometry the robots' observations are built from this step, under ``disturbance``.

    Args:
        geom: the world's geometry of ``state`` (its communication graph: who hears whom this step).

    Returns:
        (state, geometry): noisy own positions and velocities where asked, with ``geom``'s communication graph
        and reach (who hears whom follows the true positions, not what the robots think they are).
    """
    if not disturbance.changes_observation:
        return state, geom
    active = state.robot_active[..., None]  # (B, N, 1)
    sensed = state.copy()
    sensed.robot_pos += disturbance.position_noise * rng.standard_normal(state.robot_pos.shape) * active
    sensed.robot_vel += disturbance.velocity_noise * rng.standard_normal(state.robot_vel.shape) * active
    return sensed, dataclasses.replace(team_geometry(sensed, config), comm=geom.comm, reach=geom.reach)


def observe_disturbed(
    state: WorldState, geom: TeamGeometry, config: EnvConfig, disturbance: Disturbance, rng: np.random.Generator
) -> dict[str, np.ndarray]:
    """Every robot's observation (``sim.observe.observe``'s layout) under ``disturbance``, drawn with ``rng``."""
    sensed, sensed_geom = sensed_world(state, geom, config, disturbance, rng)
    return observe(sensed, sensed_geom, config)
