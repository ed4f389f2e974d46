"""The batched world state: plain arrays over B worlds, N_max robot slots and M_max obstacle slots."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np


@dataclass
class WorldState:
    """State of B worlds. Inactive slots (robots beyond n, obstacles beyond m) are masked out.

    Attributes:
        robot_pos: (B, N, 2) robot centres (m).
        robot_vel: (B, N, 2) robot velocities (m/s).
        robot_active: (B, N) bool, True for the n robots of each world's task.
        target_pos: (B, 2) target centre (m).
        target_vel: (B, 2) target velocity over the last step (m/s).
        target_speed: (B,) escape speed of each world's target (m/s).
        obstacle_pos: (B, M, 2) obstacle centres (m).
        obstacle_active: (B, M) bool, True for the m obstacles of each world's task.
        steps: (B,) int, steps taken in the current episode.
    """

    robot_pos: np.ndarray
    robot_vel: np.ndarray
    robot_active: np.ndarray
    target_pos: np.ndarray
    target_vel: np.ndarray
    target_speed: np.ndarray
    obstacle_pos: np.ndarray
    obstacle_active: np.ndarray
    steps: np.ndarray

    @property
    def num_worlds(self) -> int:
        """B."""
        return self.robot_pos.shape[0]

    @property
    def n_active(self) -> np.ndarray:
        """(B,) int: robots in each world's team."""
        return self.robot_active.sum(axis=1)

    def copy(self) -> WorldState:
        """A deep copy (arrays are copied)."""
        return WorldState(**{f.name: getattr(self, f.name).copy() for f in dataclasses.fields(self)})

    def select(self, index: np.ndarray | slice | int) -> WorldState:
        """The worlds at ``index`` along B, as a new state (copied; an int keeps a B axis of 1)."""
        if isinstance(index, (int, np.integer)):
            index = slice(int(index), int(index) + 1)
        return WorldState(**{f.name: getattr(self, f.name)[index].copy() for f in dataclasses.fields(self)})

    def assign(self, mask: np.ndarray, other: WorldState) -> None:
        """Overwrite the worlds where ``mask`` (B,) is True with ``other`` (B' = mask.sum() worlds)."""
        for f in dataclasses.fields(self):
            getattr(self, f.name)[mask] = getattr(other, f.name)

    @staticmethod
    def zeros(num_worlds: int, max_robots: int, max_obstacles: int) -> WorldState:
        """An all-zero state with no active robot or obstacle."""
        b, n, m = num_worlds, max_robots, max_obstacles
        return WorldState(
            robot_pos=np.zeros((b, n, 2)),
            robot_vel=np.zeros((b, n, 2)),
            robot_active=np.zeros((b, n), dtype=bool),
            target_pos=np.zeros((b, 2)),
            target_vel=np.zeros((b, 2)),
            target_speed=np.zeros(b),
            obstacle_pos=np.zeros((b, m, 2)),
            obstacle_active=np.zeros((b, m), dtype=bool),
            steps=np.zeros(b, dtype=np.int64),
        )

    @staticmethod
    def from_layout(
        robot_pos: np.ndarray,
        target_pos: np.ndarray,
        obstacle_pos: np.ndarray | None = None,
        *,
        robot_vel: np.ndarray | None = None,
        target_speed: float = 0.0,
        max_robots: int | None = None,
        max_obstacles: int | None = None,
    ) -> WorldState:
        """One world (B = 1) from hand-placed entities; handy for tests and examples.

        Args:
            robot_pos: (n, 2) robot centres.
            target_pos: (2,) target centre.
            obstacle_pos: (m, 2) obstacle centres, or None for none.
            robot_vel: (n, 2) robot velocities, or None for rest.
            target_speed: escape speed (m/s).
            max_robots: N_max padding (default n).
            max_obstacles: M_max padding (default m).
        """
        robot_pos = np.asarray(robot_pos, dtype=float).reshape(-1, 2)
        obstacle_pos = np.zeros((0, 2)) if obstacle_pos is None else np.asarray(obstacle_pos, float).reshape(-1, 2)
        n, m = len(robot_pos), len(obstacle_pos)
        state = WorldState.zeros(1, max_robots or n, m if max_obstacles is None else max_obstacles)
        state.robot_pos[0, :n] = robot_pos
        if robot_vel is not None:
            state.robot_vel[0, :n] = np.asarray(robot_vel, float).reshape(-1, 2)
        state.robot_active[0, :n] = True
        state.target_pos[0] = np.asarray(target_pos, float)
        state.target_speed[0] = target_speed
        state.obstacle_pos[0, :m] = obstacle_pos
        state.obstacle_active[0, :m] = True
        return state
