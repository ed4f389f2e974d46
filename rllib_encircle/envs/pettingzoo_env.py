"""The PettingZoo face of ``encircle_v0``."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from rllib_encircle.envs import common
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.world import EncircleWorld

TASK_OPTIONS = ("n_robots", "n_obstacles", "target_speed")


class EncircleParallelEnv(ParallelEnv):
    """``encircle_v0``: n robots cooperatively encircle a target while avoiding collisions.

    Paper: "Multi-Robot Cooperative Target Encirclement through Learning Distributed Transferable
    Policy" (see ``shared/docs/paper.md``). Every constant is a field of
    :class:`~rllib_encircle.sim.config.EnvConfig`; pass them as keyword arguments.

    **Agents.** ``robot_0 … robot_{n-1}``; ``possible_agents`` lists all ``max_robots`` slots. The team
    size, obstacle count and target speed may change between episodes (``set_task`` or
    ``reset(options={"n_robots": …, "n_obstacles": …, "target_speed": …})``).

    **Actions.** ``Discrete(4)``: 0 accelerate +x, 1 −x, 2 +y, 3 −y (force ``action_force`` = 5 N);
    with ``noop_action=True``, ``Discrete(5)`` and 4 is no-op; ``fine_actions=True`` adds four pushes
    along the same axes at ``fine_action_scale`` (0.25) of the force, after the others. MPE double integrator: each step
    v ← (1 − damping) v + F/m · dt, speed clipped to ``max_speed``, p ← p + v · dt, plus MPE soft
    contacts (force 100, margin 0.001) with other robots, obstacles and the target. As in MPE there
    are no walls: robots may leave the 2 m × 2 m arena (entities spawn inside it, and the target is
    kept inside it).

    **Observation of robot i** (dict of float32 arrays; N = ``max_robots``, M = ``max_obstacles``):

    ==============  ==========  ================================================================
    key             shape       content
    ==============  ==========  ================================================================
    target          (4,)        [v_x, v_y, p_x, p_y] of the target (m/s, m; absolute position)
    robots          (N, 5)      [v_x, v_y, p_x, p_y, distance to target] of every robot j
    obstacles       (N, M, 4)   [v_x, v_y, p_x, p_y] of the obstacles robot j sees, nearest first
    obstacle_mask   (N, M)      1 where that obstacle slot is real
    robot_mask      (N,)        1 for robots i hears within K = ``comm_hops`` hops (itself included)
    adjacency       (N, N)      communication graph (distance < ``comm_range``) among those robots
    self_index      (N,)        one-hot of i
    ==============  ==========  ================================================================

    Rows of robots that i cannot reach within K hops are zero: the environment enforces what each
    robot may know. ``frame="world"`` gives absolute positions (the paper's, and exactly the
    simulator's state); ``frame="target"`` gives robot and obstacle positions relative to the target.
    A robot sees obstacles whose centre is within ``obstacle_view_range``.

    **Reward of robot i**, R_i = R_i^c + R^o + R^d (paper Sec. III-C):

    - eq. (5) collision: with d_min the smallest surface gap to another robot or obstacle,
      −2 if d_min < 0, k1 (d_min − D) if 0 ≤ d_min < D (k1 = 15, D = 0.04), else 0;
    - eq. (6) radius: −clip(mean_i |‖p_i − p_T‖ − ρ|, 0, 2), ρ = 0.24, shared by the team;
    - eq. (7) spacing: −clip(mean over bearing-adjacent pairs |‖p_h − p_ℓ‖ − d|, 0, 2),
      d = 2ρ sin(π/n), shared by the team.

    Eqs. (6) and (7) as printed sum signed errors, which cancel; we take absolute errors (docs/spec.md).
    Infos per robot: ``reward_terms`` {collision, radius, spacing}, ``encircled``, ``collided``.

    **Target.** Stationary when ``target_speed`` = 0; otherwise it escapes at that speed toward the
    largest angular gap between bearing-adjacent robots (Fig. 5; midpoint of the two bounding
    robots, or the gap's bisector when the gap is π or more; ties at random), sliding around
    obstacles and staying inside the arena.

    **Episode end.** Terminated (all robots) when the target is encircled — every robot within
    ``radius_tolerance`` (0.05 m) of the ρ circle and every bearing-adjacent pair within
    ``spacing_tolerance`` (0.05 m) of d (Definition 1). Truncated, not terminated, after
    ``max_steps`` = 50 steps. The last infos' ``encircled`` tells the episode's success.

    **Version history.** v0: initial release.

    Example:
        >>> from rllib_encircle.envs import parallel_env
        >>> env = parallel_env(n_robots=3, n_obstacles=1)
        >>> obs, infos = env.reset(seed=0)
        >>> env.agents
        ['robot_0', 'robot_1', 'robot_2']
        >>> obs["robot_0"]["robots"].shape
        (8, 5)
    """

    metadata = {"name": "encircle_v0", "render_modes": ["rgb_array"], "render_fps": 10, "is_parallelizable": True}

    def __init__(self, render_mode: str | None = None, **config: Any) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r} is not one of (None, 'rgb_array')")
        self.config = EnvConfig.from_kwargs(**config)
        self.render_mode = render_mode
        self.world = EncircleWorld(self.config, num_worlds=1)
        self.possible_agents = [common.agent_id(i) for i in range(self.config.max_robots)]
        self.agents: list[str] = []
        self._observation_space = common.observation_space(self.config)
        self._action_space = common.action_space(self.config)

    def observation_space(self, agent: str) -> spaces.Dict:
        """The observation space (the same object for every robot)."""
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Discrete:
        """The action space (the same object for every robot)."""
        return self._action_space

    def set_task(
        self, n_robots: int | None = None, n_obstacles: int | None = None, target_speed: float | None = None
    ) -> None:
        """Change team size, obstacle count or target speed from the next reset on (validated)."""
        self.world.set_task(n_robots, n_obstacles, target_speed)

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        """Start an episode. ``options`` may hold ``n_robots``, ``n_obstacles``, ``target_speed``."""
        task = {k: v for k, v in (options or {}).items() if k in TASK_OPTIONS}
        if task:
            self.set_task(**task)
        obs = self.world.reset(seed=seed)
        self.agents = [common.agent_id(i) for i in range(self.world.task.n_robots)]
        return common.robot_observations(obs, self.agents), {agent: {} for agent in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Step every live robot; after the episode ends ``agents`` is empty."""
        result = self.world.step(common.actions_array(actions, self.agents, self.config.max_robots))
        agents = self.agents
        obs = common.robot_observations(result.obs, agents)
        rewards = {a: float(result.reward[0, common.agent_index(a)]) for a in agents}
        terminated = dict.fromkeys(agents, bool(result.terminated[0]))
        truncated = dict.fromkeys(agents, bool(result.truncated[0]))
        infos = common.robot_infos(result, agents)
        if result.terminated[0] or result.truncated[0]:
            self.agents = []
        return obs, rewards, terminated, truncated, infos

    def render(self) -> np.ndarray | None:
        """An (H, W, 3) uint8 top-down picture when ``render_mode="rgb_array"``."""
        if self.render_mode is None:
            return None
        from rllib_encircle.render import render_frame  # matplotlib is only needed to render

        return render_frame(self.world.state, self.config)

    def state(self) -> np.ndarray:
        """Global state: every robot's [v, p], the target's [v, p] and obstacle positions, flat float32."""
        s = self.world.state
        parts = [s.robot_vel[0], s.robot_pos[0], s.target_vel[0], s.target_pos[0], s.obstacle_pos[0]]
        return np.concatenate([p.ravel() for p in parts]).astype(np.float32)

    def close(self) -> None:
        """Nothing to release."""
