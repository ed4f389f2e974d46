"""A runtime safety filter over any policy: each robot keeps its action unless that action leads into a contact.

Optional and separate from the learned policy (the headline figures are the policy alone): ``encircle eval
--shield`` reports a policy with it. It is decentralised, as the policy is: robot i reads only its own
observation (its own state, the robots it hears and the obstacles it sees) and decides for itself.

For each of its A actions, robot i predicts its own disc through the simulator's integration step
(:func:`~rllib_encircle.sim.physics.integrate`: damping, force, speed clip): the action for one step, then on each
later step the action that leaves it slowest (it brakes). Against the obstacles it sees (static) it looks
``obstacle_horizon`` steps ahead; against the robots it hears, which it takes to coast (velocity damped, no
force), ``robot_horizon`` steps. An action is *safe* when every predicted surface gap stays at or above its margin.
The robot takes the policy's most preferred safe action (highest logit of a learned policy, lowest plan cost of
the scripted controller, else the policy's own action first); when no action is safe, the one with the most room.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from rllib_encircle.policies.base import Policy
from rllib_encircle.policies.learned import LearnedPolicy
from rllib_encircle.policies.scripted import ScriptedPolicy
from rllib_encircle.sim.config import EnvConfig, check_range, from_mapping
from rllib_encircle.sim.physics import action_table


@dataclass(frozen=True)
class ShieldParams:
    """How far ahead and how wide the filter looks at obstacles and at robots; validated once.

    Defaults chosen at seed 123 (docs/results.md, "A safety filter"): longer robot horizons or wider robot
    margins jam the packed ring (more overrides, more contacts and less success).

    Example:
        >>> ShieldParams(obstacle_horizon=2).obstacle_horizon
        2
        >>> ShieldParams(robot_horizon=0)
        Traceback (most recent call last):
        ...
        ValueError: robot_horizon=0 is out of range [1, 20]
    """

    obstacle_horizon: int = 3
    """Steps predicted against the (static) obstacles: the action, then braking (from full speed the
    simulator needs 2 steps to stop)."""
    obstacle_margin: float = 0.0
    """Smallest predicted surface gap (m) to an obstacle that counts as safe; 0: no overlap."""
    robot_horizon: int = 1
    """Steps predicted against the robots heard, which are taken to coast (their next push is unknown)."""
    robot_margin: float = 0.01
    """Smallest predicted surface gap (m) to a robot that counts as safe: room for the neighbour's own push."""

    def __post_init__(self) -> None:
        check_range("obstacle_horizon", self.obstacle_horizon, 1, 20, integer=True)
        check_range("obstacle_margin", self.obstacle_margin, 0.0, 0.1)
        check_range("robot_horizon", self.robot_horizon, 1, 20, integer=True)
        check_range("robot_margin", self.robot_margin, 0.0, 0.1)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "shield") -> ShieldParams:
        """The defaults with ``data``'s overrides; an unknown key raises ValueError naming ``where``, a bad
        value one naming the field.

        Example:
            >>> ShieldParams.from_dict({"robot_margin": 0.02}).robot_margin
            0.02
            >>> ShieldParams.from_dict({"horizon": 2}, "--shield-param")  # doctest: +ELLIPSIS
            Traceback (most recent call last):
            ...
            ValueError: unknown --shield-param keys: ['horizon']; known: ['obstacle_horizon', ...]
        """
        params: ShieldParams = from_mapping(cls, data, where)
        return params

    def label(self) -> str:
        """The settings in one line, e.g. ``obstacle_horizon=3 obstacle_margin=0 robot_horizon=1 robot_margin=0.01``."""
        return " ".join(f"{spec.name}={getattr(self, spec.name):g}" for spec in dataclasses.fields(self))


def preferences(policy: Policy, obs: dict[str, np.ndarray], n_actions: int) -> tuple[np.ndarray, np.ndarray]:
    """The policy's own actions (R,) and (R, A) scores of every action, higher preferred, from one pass.

    A :class:`LearnedPolicy` (greedy) scores by its logits, the scripted controller by minus its plan costs:
    their actions are the scores' argmax. Any other policy scores its own action 1 and the rest 0.
    """
    if isinstance(policy, LearnedPolicy):
        score = np.asarray(policy.logits(obs), np.float64)  # (R, A)
    elif isinstance(policy, ScriptedPolicy):
        score = -np.asarray(policy.first_action_costs(obs), np.float64)  # (R, A)
    else:
        chosen = np.asarray(policy.compute_actions(obs), np.int64)  # (R,)
        score = np.zeros((len(chosen), n_actions))
        score[np.arange(len(chosen)), chosen] = 1.0
        return chosen, score
    return score.argmax(axis=1).astype(np.int64), score


class Shield:
    """The predicted room of every action of every robot (:meth:`slack`), from the robots' own observations."""

    def __init__(self, config: EnvConfig, params: ShieldParams | None = None) -> None:
        self.config = config
        self.params = params or ShieldParams()
        self.forces = action_table(config)  # (A, 2)

    def slack(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """(R, A) predicted room (m) of each action of each robot: the smallest surface gap over the horizons
        minus the margin, to every robot heard and every obstacle seen; an action is safe where it is >= 0.

        ``obs`` holds R per-robot observations (``sim/observe.py``'s layout with a leading axis R); positions
        are in the observation's frame (world or target), which is the same for robots and obstacles.
        """
        cfg, prm = self.config, self.params
        r = obs["robots"].shape[0]
        rows = np.arange(r)
        me = obs["self_index"].argmax(axis=1)  # (R,)
        robots = obs["robots"].astype(np.float64)  # (R, N, 5)
        own_v, own_p = robots[rows, me, 0:2], robots[rows, me, 2:4]  # (R, 2)
        path = self._own_path(own_p, own_v, max(prm.robot_horizon, prm.obstacle_horizon))  # (R, A, H, 2)
        slack = np.full((r, self.forces.shape[0]), np.inf)

        heard = obs["robot_mask"].astype(bool).copy()  # (R, N)
        heard[rows, me] = False
        if heard.any():
            h = prm.robot_horizon
            coast = np.cumsum((1.0 - cfg.damping) ** np.arange(1, h + 1)) * cfg.dt  # (H_r,) coasting distance / speed
            others = robots[:, :, None, 2:4] + robots[:, :, None, 0:2] * coast[None, None, :, None]  # (R, N, H_r, 2)
            d = np.linalg.norm(path[:, :, None, :h] - others[:, None], axis=-1)  # (R, A, N, H_r)
            d = np.where(heard[:, None, :, None], d, np.inf).min(axis=(2, 3))
            slack = np.minimum(slack, d - 2.0 * cfg.robot_radius - prm.robot_margin)
        seen = obs["obstacle_mask"][rows, me].astype(bool)  # (R, M)
        if seen.any():
            h = prm.obstacle_horizon
            obstacles = obs["obstacles"][rows, me, :, 2:4].astype(np.float64)  # (R, M, 2)
            d = np.linalg.norm(path[:, :, None, :h] - obstacles[:, None, :, None], axis=-1)  # (R, A, M, H_o)
            d = np.where(seen[:, None, :, None], d, np.inf).min(axis=(2, 3))
            slack = np.minimum(slack, d - (cfg.robot_radius + cfg.obstacle_radius) - prm.obstacle_margin)
        return slack

    def _own_path(self, pos: np.ndarray, vel: np.ndarray, horizon: int) -> np.ndarray:
        """(R, A, H, 2) own positions after each step: action a first, then the slowest action each step."""
        cfg = self.config
        a = self.forces.shape[0]
        p = np.broadcast_to(pos[:, None], (len(pos), a, 2)).copy()
        v = self._next_velocity(np.broadcast_to(vel[:, None], p.shape), self.forces[None])  # (R, A, 2)
        steps = []
        for _ in range(horizon):
            p = p + v * cfg.dt
            steps.append(p)
            options = self._next_velocity(v[:, :, None], self.forces[None, None])  # (R, A, A', 2)
            slowest = np.linalg.norm(options, axis=-1).argmin(axis=-1)  # (R, A)
            v = np.take_along_axis(options, slowest[..., None, None], axis=2)[:, :, 0]
        return np.stack(steps, axis=2)

    def _next_velocity(self, vel: np.ndarray, force: np.ndarray) -> np.ndarray:
        """Velocity after one step of :func:`~rllib_encircle.sim.physics.integrate` (broadcast shapes)."""
        cfg = self.config
        v = vel * (1.0 - cfg.damping) + force / cfg.robot_mass * cfg.dt
        speed = np.linalg.norm(v, axis=-1, keepdims=True)
        return np.where(speed > cfg.max_speed, v / np.maximum(speed, 1e-12) * cfg.max_speed, v)


class ShieldedPolicy:
    """``policy`` with each robot's action replaced by its most preferred safe one (:class:`Shield`).

    Attributes:
        overrides: robot decisions the filter changed so far; ``decisions``: all it saw.
    """

    def __init__(self, policy: Policy, config: EnvConfig, params: ShieldParams | None = None) -> None:
        self.policy = policy
        self.shield = Shield(config, params)
        self.overrides = 0
        self.decisions = 0

    def compute_actions(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """(R,) actions: the policy's where they are safe, else the most preferred safe one."""
        if obs["robots"].shape[0] == 0:
            return np.zeros(0, np.int64)
        slack = self.shield.slack(obs)  # (R, A)
        chosen, score = preferences(self.policy, obs, slack.shape[1])  # (R,), (R, A)
        safe = slack >= 0.0
        pick = np.where(safe, score, -np.inf).argmax(axis=1)
        none_safe = ~safe.any(axis=1)
        pick[none_safe] = slack[none_safe].argmax(axis=1)
        self.overrides += int((pick != chosen).sum())
        self.decisions += len(chosen)
        return pick.astype(np.int64)

    @property
    def override_rate(self) -> float:
        """Share of the robot decisions so far that the filter changed (0 before any)."""
        return self.overrides / self.decisions if self.decisions else 0.0

    def __repr__(self) -> str:
        return f"ShieldedPolicy({self.policy!r}, {self.shield.params})"
