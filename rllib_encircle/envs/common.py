"""What the PettingZoo and RLlib faces share: agent names, spaces, and per-robot slices of a step."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.observe import observation_shapes
from rllib_encircle.sim.world import StepResult

MASK_KEYS = frozenset({"obstacle_mask", "robot_mask", "adjacency", "self_index"})


def agent_id(index: int) -> str:
    """Name of robot slot ``index``: ``robot_<index>``."""
    return f"robot_{index}"


def agent_index(agent: str) -> int:
    """Slot index of an agent name made by :func:`agent_id`.

    Raises:
        ValueError: the name is not ``robot_<int>``.
    """
    prefix, _, number = agent.partition("_")
    if prefix != "robot" or not number.isdigit():
        raise ValueError(f"agent {agent!r} is not of the form robot_<index>")
    return int(number)


def observation_space(config: EnvConfig) -> spaces.Dict:
    """The per-robot observation space (float32 arrays, masks in [0, 1])."""
    return spaces.Dict(
        {
            key: spaces.Box(
                low=0.0 if key in MASK_KEYS else -np.inf,
                high=1.0 if key in MASK_KEYS else np.inf,
                shape=shape,
                dtype=np.float32,
            )
            for key, shape in observation_shapes(config).items()
        }
    )


def action_space(config: EnvConfig) -> spaces.Discrete:
    """``Discrete(n_actions)``: accelerate +x, -x, +y, -y; then a no-op when ``noop_action``; then four
    short pushes along the same axes when ``fine_actions`` (``rllib_encircle.sim.physics.action_table``)."""
    return spaces.Discrete(config.n_actions)


def robot_observations(obs: dict[str, np.ndarray], agents: list[str]) -> dict[str, dict[str, np.ndarray]]:
    """Split world 0 of batched observations (leading (B, N) axes) into one dict per agent."""
    return {agent: {key: value[0, agent_index(agent)] for key, value in obs.items()} for agent in agents}


def robot_infos(result: StepResult, agents: list[str]) -> dict[str, dict[str, Any]]:
    """Infos of world 0 per agent: ``reward_terms`` {collision, radius, spacing}, ``encircled``, ``collided``."""
    terms = result.terms
    radius, spacing = float(terms.radius[0]), float(terms.spacing[0])
    encircled = bool(result.encircled[0])
    infos = {}
    for agent in agents:
        i = agent_index(agent)
        infos[agent] = {
            "reward_terms": {"collision": float(terms.collision[0, i]), "radius": radius, "spacing": spacing},
            "encircled": encircled,
            "collided": bool(result.collided[0, i]),
        }
    return infos


def actions_array(actions: dict[str, Any], agents: list[str], max_robots: int) -> np.ndarray:
    """(1, N_max) int action array from an agent -> action dict covering every live agent.

    Raises:
        ValueError: a live agent has no action, or an action names an agent that is not live.
    """
    missing = [a for a in agents if a not in actions]
    extra = [a for a in actions if a not in agents]
    if missing or extra:
        raise ValueError(f"actions must cover exactly the live agents; missing {missing}, not live {extra}")
    out = np.zeros((1, max_robots), dtype=np.int64)
    for agent, action in actions.items():
        out[0, agent_index(agent)] = int(action)
    return out
