"""``Robot``: what one robot runs each step, and the ``Message`` it broadcasts each communication round."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch

from rllib_encircle.models.nearby import STATE, nearby_robots
from rllib_encircle.onboard.robot_policy import RobotPolicy


@dataclass(frozen=True)
class Message:
    """One robot's broadcast of one communication round: E = W h (H,) and its attention key (W,), in the
    policy's float type (float32 on a robot), and the sender's [v_x, v_y, p_x, p_y] (4,), which a module with
    ``nearby_hidden`` reads from round 1's broadcasts."""

    sender: int
    round: int
    e: np.ndarray
    key: np.ndarray
    state: np.ndarray


class RobotPieces(Protocol):
    """The three pieces a robot runs (``RobotPolicy`` in torch, ``OnnxPieces`` in ONNX Runtime): numpy in and
    out, one robot (leading axis 1), J heard broadcasts in (1, J, ...) arrays with a (1, J) mask. ``nearby_slots``
    is S of the nearby-robot input (0: the module has none) and ``position_scale`` its factor on positions."""

    rounds: int
    n_actions: int
    nearby_slots: int
    position_scale: float

    def encode(
        self, target: np.ndarray, robot: np.ndarray, obstacles: np.ndarray, obstacle_mask: np.ndarray
    ) -> tuple[np.ndarray, ...]: ...

    def round(
        self, k: int, h: np.ndarray, query: np.ndarray, heard: tuple[np.ndarray, ...]
    ) -> tuple[np.ndarray, ...]: ...

    def decide(
        self,
        s: np.ndarray,
        h: np.ndarray,
        query: np.ndarray,
        heard: tuple[np.ndarray, ...],
        nearby: tuple[np.ndarray, np.ndarray] | None,
    ) -> np.ndarray: ...


class TorchPieces:
    """A :class:`~rllib_encircle.onboard.robot_policy.RobotPolicy` behind :class:`RobotPieces` (numpy in and out)."""

    def __init__(self, policy: RobotPolicy) -> None:
        self.policy = policy.eval()
        self.rounds = int(policy.rounds)
        self.n_actions = int(policy.n_actions)
        self.dtype = next(policy.parameters()).dtype  # float32, or float64 for exactness checks
        self.nearby_slots = policy.nearby_slots
        self.position_scale = float(policy.config.obstacle_position_scale)

    def _tensors(self, *arrays: np.ndarray) -> list[torch.Tensor]:
        return [torch.as_tensor(a).to(self.dtype) for a in arrays]

    def encode(
        self, target: np.ndarray, robot: np.ndarray, obstacles: np.ndarray, obstacle_mask: np.ndarray
    ) -> tuple[np.ndarray, ...]:
        """(s, h, e, query, key) of :meth:`RobotPolicy.encode`."""
        with torch.no_grad():
            out = self.policy.encode(*self._tensors(target, robot, obstacles, obstacle_mask))
        return tuple(t.numpy() for t in out)

    def round(self, k: int, h: np.ndarray, query: np.ndarray, heard: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
        """(h, e, query, key) of :meth:`RobotPolicy.round`."""
        with torch.no_grad():
            out = self.policy.round(k, *self._tensors(h, query, *heard))
        return tuple(t.numpy() for t in out)

    def decide(
        self,
        s: np.ndarray,
        h: np.ndarray,
        query: np.ndarray,
        heard: tuple[np.ndarray, ...],
        nearby: tuple[np.ndarray, np.ndarray] | None,
    ) -> np.ndarray:
        """(1, n_actions) logits of :meth:`RobotPolicy.decide`."""
        with torch.no_grad():
            return self.policy.decide(*self._tensors(s, h, query, *heard, *(nearby or ()))).numpy()


def heard_arrays(
    messages: Sequence[Message], slots: int | None, hidden: int, key_width: int, dtype: type = np.float32
) -> tuple[np.ndarray, ...]:
    """The broadcasts heard as (1, J, H) e, (1, J, W) keys and a (1, J) mask; J = ``slots`` (padded), else the
    count, at least 1 (a robot that heard nobody gets one masked slot: a softmax needs an axis to reduce).

    Raises:
        ValueError: more messages than ``slots``.
    """
    count = len(messages)
    j = max(count, 1) if slots is None else slots
    if count > j:
        raise ValueError(f"heard {count} broadcasts, but the policy has {j} neighbour slots")
    e: np.ndarray = np.zeros((1, j, hidden), dtype)
    key: np.ndarray = np.zeros((1, j, key_width), dtype)
    mask: np.ndarray = np.zeros((1, j), dtype)
    for slot, message in enumerate(messages):
        e[0, slot], key[0, slot], mask[0, slot] = message.e, message.key, 1.0
    return e, key, mask


def nearby_arrays(
    own: np.ndarray, messages: Sequence[Message], slots: int, position_scale: float, dtype: type = np.float32
) -> tuple[np.ndarray, np.ndarray]:
    """The nearby-robot input from the states on the broadcasts heard: (1, S, 4) near and a (1, S) mask, as
    ``models.nearby.nearby_robots`` gives the batched module from the team view (differences taken in float64,
    which is exact for float32 states)."""
    others = np.stack([m.state for m in messages]) if messages else np.zeros((0, 4))
    near, mask = nearby_robots(
        torch.as_tensor(own, dtype=torch.float64)[None],
        torch.as_tensor(others, dtype=torch.float64)[None],
        torch.ones(1, len(messages), dtype=torch.bool),
        slots,
        position_scale,
    )
    return near.numpy().astype(dtype), mask.numpy().astype(dtype)


class Robot:
    """One robot's onboard policy: sense, then K rounds of broadcast and receive, then decide.

    Each step: ``sense(...)`` returns round 1's :class:`Message`; for each round, give ``receive`` the messages
    of that round heard from the neighbours (any order, any count); after the K-th, ``receive`` returns None and
    ``action`` and ``logits`` hold the decision. The robot keeps nothing from one step to the next.

    Example:
        >>> from rllib_encircle.models.config import EncircleModelConfig
        >>> from rllib_encircle.onboard.robot_policy import RobotPolicy
        >>> robot = Robot(TorchPieces(RobotPolicy(EncircleModelConfig(gacm_rounds=2), n_actions=4)), index=0)
        >>> first = robot.sense(np.zeros(4), np.zeros(5), np.zeros((0, 4)), np.zeros(0))
        >>> second = robot.receive([])  # nobody heard in round 1
        >>> robot.receive([]) is None, robot.action in range(4)
        (True, True)
    """

    def __init__(self, pieces: RobotPieces, index: int, neighbour_slots: int | None = None) -> None:
        """Args:
        pieces: the policy's pieces (torch or ONNX Runtime).
        index: this robot's id, put on its messages.
        neighbour_slots: pad what is heard to this many slots (ONNX graphs have a fixed count); None: as many
            as heard.
        """
        self.pieces = pieces
        self.index = index
        self.neighbour_slots = neighbour_slots
        self.logits: np.ndarray | None = None
        self._round = 0
        self._s: np.ndarray = np.zeros(0, np.float32)  # (1, 32) s̃^jn, (1, H) h and (1, W) query of this step
        self._h: np.ndarray = np.zeros(0, np.float32)
        self._query: np.ndarray = np.zeros(0, np.float32)
        self._state: np.ndarray = np.zeros(4, np.float32)  # own [v_x, v_y, p_x, p_y], sent with every broadcast
        self._nearby: tuple[np.ndarray, np.ndarray] | None = None  # from round 1's broadcasts

    @property
    def action(self) -> int:
        """The greedy action (argmax of :attr:`logits`) of the step just decided."""
        if self.logits is None:
            raise RuntimeError("the robot has not decided yet this step: sense, then receive K rounds")
        return int(np.argmax(self.logits))

    def sense(self, target: np.ndarray, robot: np.ndarray, obstacles: np.ndarray, obstacle_mask: np.ndarray) -> Message:
        """Start a step from the robot's own sensing; returns its round 1 broadcast.

        Args:
            target: (4,) target state; robot: (5,) own state; obstacles: (S, 4) seen, nearest first;
                obstacle_mask: (S,) 1 where real (S may be 0).
        """
        f32 = np.float32
        s, h, e, query, key = self.pieces.encode(
            np.asarray(target, f32)[None],
            np.asarray(robot, f32)[None],
            np.asarray(obstacles, f32).reshape(1, -1, 4),
            np.asarray(obstacle_mask, f32)[None],
        )
        self._s, self._h, self._query, self._round, self.logits = s, h, query, 1, None
        self._state, self._nearby = np.asarray(robot, f32)[STATE].copy(), None
        return Message(self.index, 1, e[0], key[0], self._state)

    def receive(self, messages: Sequence[Message]) -> Message | None:
        """The broadcasts heard in the current round; returns the next round's broadcast, or None after round K."""
        if self._round == 0:
            raise RuntimeError("receive before sense: a step starts with sense(...)")
        wrong = [m.sender for m in messages if m.round != self._round]
        if wrong:
            raise ValueError(f"robot {self.index} is in round {self._round}; messages of senders {wrong} are not")
        hidden, width = self._h.shape[1], self._query.shape[1]
        heard = heard_arrays(messages, self.neighbour_slots, hidden, width, self._h.dtype.type)
        slots = self.pieces.nearby_slots
        if self._round == 1 and slots:
            self._nearby = nearby_arrays(self._state, messages, slots, self.pieces.position_scale, self._h.dtype.type)
        if self._round == self.pieces.rounds:
            self.logits = self.pieces.decide(self._s, self._h, self._query, heard, self._nearby)[0]
            self._round = 0
            return None
        self._h, e, self._query, key = self.pieces.round(self._round, self._h, self._query, heard)
        self._round += 1
        return Message(self.index, self._round, e[0], key[0], self._state)
