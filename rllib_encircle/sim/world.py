"""The batched simulator: B encirclement worlds stepped together, with masked partial reset."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.geometry import TeamGeometry, drop_links, team_geometry
from rllib_encircle.sim.observe import observe
from rllib_encircle.sim.physics import step_robots
from rllib_encircle.sim.reward import RewardTerms, encircled, reward_terms
from rllib_encircle.sim.spawn import spawn
from rllib_encircle.sim.state import WorldState
from rllib_encircle.sim.target import escape_direction, move_target


@dataclass
class StepResult:
    """What one step of B worlds returns.

    Attributes:
        obs: per-robot observations with leading (B, N) axes (see ``observe``).
        reward: (B, N) R_i (0 for inactive robots).
        terms: the reward terms of eqs. (5)-(7).
        terminated: (B,) bool, the target is encircled.
        truncated: (B,) bool, the time limit was reached without encirclement.
        encircled: (B,) bool, Definition 1 holds after this step.
        collided: (B, N) bool, robot i overlaps another robot or an obstacle.
    """

    obs: dict[str, np.ndarray]
    reward: np.ndarray
    terms: RewardTerms
    terminated: np.ndarray
    truncated: np.ndarray
    encircled: np.ndarray
    collided: np.ndarray


@dataclass(frozen=True)
class Task:
    """What the next episodes look like: team size, obstacle count, target speed."""

    n_robots: int
    n_obstacles: int
    target_speed: float


class EncircleWorld:
    """B encirclement worlds (paper.md "Task"), numpy only, no Python loop over robots.

    Example:
        >>> import numpy as np
        >>> world = EncircleWorld(EnvConfig(n_robots=3), num_worlds=2, seed=0)
        >>> obs = world.reset()
        >>> obs["robots"].shape  # (B, N_max, N_max, 5)
        (2, 8, 8, 5)
        >>> result = world.step(np.zeros((2, 8), dtype=int))
        >>> result.reward.shape, bool(result.terminated.any())
        ((2, 8), False)
    """

    def __init__(self, config: EnvConfig, num_worlds: int = 1, seed: int | None = None) -> None:
        if not isinstance(num_worlds, int) or num_worlds < 1:
            raise ValueError(f"num_worlds={num_worlds!r} is out of range [1, inf)")
        self.config = config
        self.num_worlds = num_worlds
        self.task = Task(config.n_robots, config.n_obstacles, config.target_speed)
        self.rng = np.random.default_rng(seed)
        self.link_rng = _link_generator(seed)  # lost messages (config.message_loss) draw apart: same layouts
        self.state = WorldState.zeros(num_worlds, config.max_robots, config.max_obstacles)
        self._geom: TeamGeometry | None = None

    def set_task(
        self,
        n_robots: int | None = None,
        n_obstacles: int | None = None,
        target_speed: float | None = None,
    ) -> Task:
        """Change the task of the episodes that start after this call (running ones keep theirs).

        Values are validated against the config's ``max_robots`` / ``max_obstacles``.

        Returns:
            The new task.
        """
        checked = self.config.replace(
            n_robots=self.task.n_robots if n_robots is None else n_robots,
            n_obstacles=self.task.n_obstacles if n_obstacles is None else n_obstacles,
            target_speed=self.task.target_speed if target_speed is None else target_speed,
        )
        self.task = Task(checked.n_robots, checked.n_obstacles, checked.target_speed)
        return self.task

    @property
    def geometry(self) -> TeamGeometry:
        """Geometry of the current state (computed once per step or reset); with ``config.message_loss``, the
        communication graph of this step's links that are up (``sim.geometry.drop_links``)."""
        if self._geom is None:
            geom = team_geometry(self.state, self.config)
            self._geom = drop_links(geom, self.state.robot_active, self.config, self.link_rng)
        return self._geom

    def load_state(self, state: WorldState) -> None:
        """Replace the whole state (for tests and replays); B must match."""
        if state.num_worlds != self.num_worlds:
            raise ValueError(f"state has {state.num_worlds} worlds, this simulator {self.num_worlds}")
        self.state = state.copy()
        self._geom = None

    def remove_robots(self, leaving: np.ndarray) -> dict[str, np.ndarray]:
        """Take the robots where ``leaving`` (B, N) is True out of their teams for the rest of their episodes
        (a robot that stops and leaves the arena); the others go on, judged as a team of the rest.

        Raises:
            ValueError: a team would keep fewer than 2 robots.

        Returns:
            Observations of all B worlds without them.
        """
        leaving = np.asarray(leaving, bool) & self.state.robot_active
        remaining = (self.state.robot_active & ~leaving).sum(axis=1)
        if (leaving.any(axis=1) & (remaining < 2)).any():
            raise ValueError("a team cannot drop below 2 robots")
        self.state.robot_active = self.state.robot_active & ~leaving
        self.state.robot_vel[leaving] = 0.0
        self._geom = None
        return self.observe()

    def reset(
        self, mask: np.ndarray | None = None, seed: int | None = None, tasks: Sequence[Task] | None = None
    ) -> dict[str, np.ndarray]:
        """Start new episodes in the worlds where ``mask`` (B,) is True (all when None).

        Args:
            mask: (B,) bool, the worlds to reset; None: all.
            seed: reseed the generator first.
            tasks: one task per reset world, in world order (``mask.sum()`` of them); None: ``self.task``
                for all. Each must fit the config's ``max_robots`` / ``max_obstacles`` (not checked here:
                :meth:`set_task` validates).

        Returns:
            Observations of all B worlds (see ``observe``).
        """
        if seed is not None:
            self.rng = np.random.default_rng(seed)
            self.link_rng = _link_generator(seed)
        mask = np.ones(self.num_worlds, bool) if mask is None else np.asarray(mask, bool)
        count = int(mask.sum())
        if tasks is not None and len(tasks) != count:
            raise ValueError(f"reset got {len(tasks)} tasks for {count} worlds")
        if count:
            chosen = [self.task] * count if tasks is None else list(tasks)
            fresh = spawn(
                self.rng,
                np.array([t.n_robots for t in chosen]),
                np.array([t.n_obstacles for t in chosen]),
                np.array([t.target_speed for t in chosen], dtype=float),
                self.config,
            )
            self.state.assign(mask, fresh)
            self._geom = None
        return self.observe()

    def observe(self) -> dict[str, np.ndarray]:
        """Observations of the current state, leading axes (B, N)."""
        return observe(self.state, self.geometry, self.config)

    def step(self, actions: np.ndarray) -> StepResult:
        """Advance all B worlds by one step.

        Args:
            actions: (B, N_max) int actions; entries of inactive robots are ignored.
        """
        state, config = self.state, self.config
        heading = escape_direction(state, self.geometry, self.rng)  # from the pre-step layout
        robot_pos, robot_vel = step_robots(state, self.geometry, actions, config)
        target_pos, target_vel = move_target(state, heading, config)
        self.state = WorldState(
            robot_pos=robot_pos,
            robot_vel=robot_vel,
            robot_active=state.robot_active,
            target_pos=target_pos,
            target_vel=target_vel,
            target_speed=state.target_speed,
            obstacle_pos=state.obstacle_pos,
            obstacle_active=state.obstacle_active,
            steps=state.steps + 1,
        )
        self._geom = None
        geom = self.geometry
        terms = reward_terms(self.state, geom, config)
        done = encircled(self.state, geom, config)
        truncated = (self.state.steps >= config.max_steps) & ~done
        return StepResult(
            obs=observe(self.state, geom, config),
            reward=terms.total,
            terms=terms,
            terminated=done,
            truncated=truncated,
            encircled=done,
            collided=terms.collided,
        )


def _link_generator(seed: int | None) -> np.random.Generator:
    """The generator of a world's lost messages: its own stream of ``seed``, so that lossy and lossless runs of
    one seed spawn the same layouts."""
    return np.random.default_rng(None if seed is None else np.random.SeedSequence([seed, 7]))
