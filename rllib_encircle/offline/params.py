"""What ``encircle imitate`` (and a recipe's ``imitate`` phase) clones, and how long: ``ImitationParams``.

Plain Python (no torch, no Ray), so that a recipe validates its phases before anything is loaded.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from rllib_encircle.models.config import EncircleModelConfig
from rllib_encircle.policies.scripted import ScriptedParams
from rllib_encircle.sim.config import EnvConfig, check_range


@dataclass(frozen=True)
class ImitationParams:
    """What to imitate and how long; validated once.

    Example:
        >>> ImitationParams(team_sizes=(2, 3), episodes=50).team_sizes
        (2, 3)
        >>> ImitationParams(team_sizes=(1,))
        Traceback (most recent call last):
        ...
        ValueError: team_sizes[0]=1 is out of range [2, 8]
    """

    team_sizes: tuple[int, ...] = (2, 3, 4, 5, 6, 7, 8)
    """Team sizes n to demonstrate, each with the same number of episodes."""
    target_speeds: tuple[float, ...] = ()
    """Escape speeds v_T to demonstrate, each with every team size; empty: ``env.target_speed`` only."""
    episodes: int = 400
    """Episodes per task (team size and speed) and round."""
    rounds: int = 3
    """Data rounds: 1 = the scripted controller's own episodes only; each more is a DAgger round."""
    epochs: int = 4
    """Passes over all data gathered so far after each round."""
    minibatch_size: int = 1024
    """Robot observations per gradient step."""
    lr: float = 1e-3
    """Adam learning rate."""
    value_loss_coeff: float = 0.5
    """Weight of the value head's squared error beside the action cross-entropy."""
    gamma: float = 0.99
    """Discount of the value head's returns (PPO's)."""
    reward_scale: float = 0.1
    """Rewards are multiplied by this for the value head (PPO's ``reward_scale``)."""
    seed: int = 0
    """Seed of the simulator, the minibatch order and the module's initial weights."""
    env: EnvConfig = field(default_factory=lambda: EnvConfig(n_robots=2, n_obstacles=2, frame="target"))
    """The task apart from the team size: obstacles, target speed, frame, padding."""
    model_config: dict[str, Any] = field(default_factory=dict)
    """``EncircleModelConfig`` keys of a fresh module (ignored with ``init``); empty: the paper's network."""
    obstacle_weight: float = 1.0
    """Weight, in the action cross-entropy, of the robot observations where the obstacles change the
    controller's action (its avoidance steps), against 1 for the rest; 1: all alike. Not
    1: the controller labels each observation twice (as it is, and with the obstacles hidden)."""
    teacher_params: dict[str, Any] = field(default_factory=dict)
    """Settings of the labelling controller, ``ScriptedParams`` fields (e.g. ``{"approach_rate": 8.0}``, as
    ``ppo.teacher_params``); empty: its defaults."""
    label_temperature: float = 0.0
    """0: fit the controller's action (hard labels). Above 0: fit the soft target
    ``softmax(-(c - min c) / T)`` over the controller's first-action plan costs ``c``
    (:meth:`ScriptedPolicy.first_action_costs`), so near-ties, where either action costs the plan about the
    same, are not fitted as if one were wrong. Plan-cost margins are around 0.1-1."""

    def __post_init__(self) -> None:
        sizes = self.team_sizes
        if isinstance(sizes, (str, bytes)) or not isinstance(sizes, (list, tuple)) or not sizes:
            raise ValueError(f"team_sizes must be a non-empty list of team sizes, got {sizes!r}")
        object.__setattr__(self, "team_sizes", tuple(sizes))
        for i, n in enumerate(self.team_sizes):
            check_range(f"team_sizes[{i}]", n, 2, self.env.max_robots, integer=True)
        speeds = self.target_speeds
        if isinstance(speeds, (str, bytes)) or not isinstance(speeds, (list, tuple)):
            raise ValueError(f"target_speeds must be a list of speeds, got {speeds!r}")
        object.__setattr__(self, "target_speeds", tuple(float(v) for v in speeds) or (self.env.target_speed,))
        for i, v in enumerate(self.target_speeds):
            check_range(f"target_speeds[{i}]", v, 0.0, 10.0)
        check_range("episodes", self.episodes, 1, 10**6, integer=True)
        check_range("rounds", self.rounds, 1, 100, integer=True)
        check_range("epochs", self.epochs, 1, 1000, integer=True)
        check_range("minibatch_size", self.minibatch_size, 1, 10**6, integer=True)
        check_range("lr", self.lr, 0.0, 1.0, low_open=True)
        check_range("value_loss_coeff", self.value_loss_coeff, 0.0, 100.0)
        check_range("gamma", self.gamma, 0.0, 1.0)
        check_range("reward_scale", self.reward_scale, 0.0, 100.0, low_open=True)
        check_range("seed", self.seed, 0, 2**31 - 1, integer=True)
        check_range("obstacle_weight", self.obstacle_weight, 0.0, 1000.0, low_open=True)
        check_range("label_temperature", self.label_temperature, 0.0, 100.0)
        object.__setattr__(self, "teacher_params", dict(self.teacher_params))
        ScriptedParams.from_dict(self.teacher_params, "teacher_params")  # unknown keys and bad values raise here
        if self.model_config:
            object.__setattr__(self, "model_config", dict(self.model_config))
            EncircleModelConfig.from_dict(self.model_config)  # unknown keys and bad values raise here
