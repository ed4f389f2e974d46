"""The RLlib face of ``encircle_v0``: a ``MultiAgentEnv`` registered under that name.

RLlib's own PettingZoo wrapper freezes the agent set at its first reset, so this adapter drives the
simulator directly; the team may change size between episodes.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, cast

import numpy as np
from ray.rllib.env.multi_agent_env import MultiAgentEnv

from rllib_encircle.envs import common
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.world import EncircleWorld, Task

ENV_ID = "encircle_v0"


class EncircleMultiAgentEnv(MultiAgentEnv):
    """``encircle_v0`` for RLlib's new API stack; see :class:`EncircleParallelEnv` for the full page.

    ``config`` is an ``EnvConfig`` or a mapping of its fields (RLlib's ``env_config``); unknown keys
    are errors. Episodes that end at the time limit are truncated, not terminated: ``truncateds`` holds
    only ``__all__`` (see :meth:`step`).
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, config: Mapping[str, Any] | EnvConfig | None = None) -> None:
        super().__init__()
        if isinstance(config, EnvConfig):
            self.config = config
        else:
            self.config = EnvConfig.from_kwargs(**dict(config or {}))
        self.world = EncircleWorld(self.config, num_worlds=1)
        self.possible_agents = [common.agent_id(i) for i in range(self.config.max_robots)]
        self.agents = [common.agent_id(i) for i in range(self.config.n_robots)]
        obs_space, act_space = common.observation_space(self.config), common.action_space(self.config)
        self.observation_spaces = dict.fromkeys(self.possible_agents, obs_space)
        self.action_spaces = dict.fromkeys(self.possible_agents, act_space)

    def set_task(
        self, n_robots: int | None = None, n_obstacles: int | None = None, target_speed: float | None = None
    ) -> Task:
        """Change team size, obstacle count or target speed from the next reset on (validated)."""
        return self.world.set_task(n_robots, n_obstacles, target_speed)

    @property
    def robots(self) -> list[str]:
        """The live agents, ``robot_<i>`` names (RLlib types ``agents`` as any hashable id)."""
        return cast("list[str]", self.agents)

    @property
    def task(self) -> Task:
        """The task new episodes start with."""
        return self.world.task

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start an episode with the current task."""
        obs = self.world.reset(seed=seed)
        self.agents = [common.agent_id(i) for i in range(self.world.task.n_robots)]
        return common.robot_observations(obs, self.robots), {agent: {} for agent in self.robots}

    # RLlib's MultiAgentEnv inherits gymnasium's single-agent hints for step and render.
    def step(self, action_dict: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:  # type: ignore[override]
        """Step every robot of the team; ``__all__`` ends the episode for all."""
        agents = self.robots
        result = self.world.step(common.actions_array(action_dict, agents, self.config.max_robots))
        done, cut = bool(result.terminated[0]), bool(result.truncated[0])
        obs = common.robot_observations(result.obs, agents)
        rewards = {a: float(result.reward[0, common.agent_index(a)]) for a in agents}
        terminateds = {**dict.fromkeys(agents, done), "__all__": done}
        # Only "__all__" carries the time limit: RLlib 2.60's MultiAgentEpisode declares an episode
        # *terminated* once every agent has its own done flag, even when all of them are truncated, and
        # then drops the bootstrap value of every time-limit ending (``docs/results.md``, "The RL loop").
        # Each agent still reads as truncated: RLlib gives it the episode's ``__all__``.
        truncateds = {"__all__": cut}
        return obs, rewards, terminateds, truncateds, common.robot_infos(result, agents)

    def render(self) -> np.ndarray:  # type: ignore[override]
        """An (H, W, 3) uint8 top-down picture of the current state."""
        from rllib_encircle.render import render_frame

        return render_frame(self.world.state, self.config)


def register() -> None:
    """Register ``encircle_v0`` with Ray Tune's env registry (idempotent)."""
    from ray.tune.registry import register_env

    register_env(ENV_ID, lambda env_config: EncircleMultiAgentEnv(env_config))


register()
