"""Faults a deployed team meets, for robustness tests: lost messages, sensing noise, a robot that drops out.

The simulator's physics, reward and success test stay exact; a :class:`Disturbance` changes only what the robots
observe (and, for a drop-out, who is in the team):

- ``message_loss`` p: each step, each directed link (robot i hearing robot j) is down with probability p, for
  all K rounds of that step. A robot's team view then holds the robots whose broadcasts still reach it within
  K hops over the links that are up, and only those links: exactly what the decentralised runtime computes over
  the same graph (``tests/test_onboard.py``).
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
from rllib_encircle.sim.geometry import TeamGeometry, k_hop_reach, team_geometry
from rllib_encircle.sim.observe import observe
from rllib_encircle.sim.state import WorldState

MAX_NOISE = 1.0
"""Largest σ accepted (m or m/s): the arena is 2 m across."""


@dataclass(frozen=True)
class Disturbance:
    """What goes wrong during an evaluation (see the module docstring); the defaults are a clean run."""

    message_loss: float = 0.0
    """Probability in [0, 1] that a directed communication link is down for a step."""
    position_noise: float = 0.0
    """σ (m) of each robot's sensed own position, per axis, each step."""
    velocity_noise: float = 0.0
    """σ (m/s) of each robot's sensed own velocity, per axis, each step."""
    dropout_step: int | None = None
    """Step (>= 1) at which the team's first robot leaves; None: nobody leaves."""

    def __post_init__(self) -> None:
        check_range("message_loss", self.message_loss, 0.0, 1.0)
        check_range("position_noise", self.position_noise, 0.0, MAX_NOISE)
        check_range("velocity_noise", self.velocity_noise, 0.0, MAX_NOISE)
        if self.dropout_step is not None:
            check_range("dropout_step", self.dropout_step, 1, 100_000, integer=True)

    @property
    def changes_observation(self) -> bool:
        """Whether observations differ from the clean simulator's."""
        return bool(self.message_loss or self.position_noise or self.velocity_noise)

    def label(self) -> str:
        """A short name of what is disturbed ("clean" for nothing), for tables."""
        parts = [
            f"message loss {self.message_loss:g}" if self.message_loss else "",
            f"position noise {self.position_noise:g} m" if self.position_noise else "",
            f"velocity noise {self.velocity_noise:g} m/s" if self.velocity_noise else "",
            f"robot drops out at step {self.dropout_step}" if self.dropout_step is not None else "",
        ]
        return ", ".join(p for p in parts if p) or "clean"


def links_up(comm: np.ndarray, loss: float, rng: np.random.Generator) -> np.ndarray:
    """(B, N, N) bool: the links of ``comm`` (B, N, N) that carry messages this step, each down with probability
    ``loss`` independently (directed: i may hear j while j misses i)."""
    if loss <= 0.0:
        return comm
    return comm & (rng.random(comm.shape) >= loss)


def sensed_world(
    state: WorldState, geom: TeamGeometry, config: EnvConfig, disturbance: Disturbance, rng: np.random.Generator
) -> tuple[WorldState, TeamGeometry]:
    """The state and geometry the robots' observations are built from this step, under ``disturbance``.

    Returns:
        (state, geometry): noisy own positions and velocities where asked, the true communication graph with
        this step's lost links removed, and the K-hop reach over what is left.
    """
    sensed, sensed_geom = state, geom
    if disturbance.position_noise or disturbance.velocity_noise:
        active = state.robot_active[..., None]  # (B, N, 1)
        sensed = state.copy()
        sensed.robot_pos += disturbance.position_noise * rng.standard_normal(state.robot_pos.shape) * active
        sensed.robot_vel += disturbance.velocity_noise * rng.standard_normal(state.robot_vel.shape) * active
        sensed_geom = team_geometry(sensed, config)
    comm = links_up(geom.comm, disturbance.message_loss, rng)  # (B, N, N) who hears whom: the true distances
    reach = k_hop_reach(comm, state.robot_active, config.comm_hops) if comm is not geom.comm else geom.reach
    return sensed, dataclasses.replace(sensed_geom, comm=comm, reach=reach)


def observe_disturbed(
    state: WorldState, geom: TeamGeometry, config: EnvConfig, disturbance: Disturbance, rng: np.random.Generator
) -> dict[str, np.ndarray]:
    """Every robot's observation (``sim.observe.observe``'s layout) under ``disturbance``, drawn with ``rng``."""
    sensed, sensed_geom = sensed_world(state, geom, config, disturbance, rng)
    return observe(sensed, sensed_geom, config)
