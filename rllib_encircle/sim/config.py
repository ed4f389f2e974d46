"""The encirclement task's constants: one frozen, validated dataclass.

Every default is the value given in ``paper.md``; every field is checked once, in
``__post_init__``, and a bad value raises ``ValueError`` naming the field, the value and
the allowed range.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal, TypedDict

Frame = Literal["world", "target"]

FRAMES: tuple[str, ...] = ("world", "target")


class ActionFlags(TypedDict):
    """The two EnvConfig fields that name an action set."""

    noop_action: bool
    fine_actions: bool


ACTION_SETS: dict[str, ActionFlags] = {
    "four": {"noop_action": False, "fine_actions": False},
    "noop": {"noop_action": True, "fine_actions": False},
    "fine": {"noop_action": True, "fine_actions": True},
}
"""Named action sets (the command line's ``--actions``) as EnvConfig fields: the paper's four axis
accelerations; those and a no-op (5 actions); those, a no-op and four short pushes (9 actions)."""


def check_keys(cls: type, data: Any, where: str, what: str = "a mapping") -> None:
    """Raise ``ValueError`` naming ``where`` unless ``data`` is a mapping (``what``) whose keys are all fields of
    dataclass ``cls`` (the message lists the known ones)."""
    if not isinstance(data, Mapping):
        raise ValueError(f"{where} must be {what}, got {type(data).__name__}")
    known = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(str(k) for k in data if k not in known)
    if unknown:
        raise ValueError(f"unknown {where} keys: {unknown}; known: {known}")


def from_mapping(cls: type, data: Mapping[str, Any], where: str) -> Any:
    """Build dataclass ``cls`` from ``data`` after :func:`check_keys` (the fields' own checks then name a bad
    value)."""
    check_keys(cls, data, where)
    return cls(**data)


def check_range(
    name: str,
    value: Any,
    low: float,
    high: float = math.inf,
    *,
    low_open: bool = False,
    integer: bool = False,
    high_open: bool = False,
) -> None:
    """Raise ``ValueError`` unless ``value`` is a finite number (an int if ``integer``) in ``[low, high]``.

    ``low_open`` / ``high_open`` leave out that end; ``inf`` passes only when ``high`` is ``inf``. The one
    range check of every config (the training config's too).
    """
    if integer and (isinstance(value, bool) or not isinstance(value, numbers.Integral)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if not integer and (isinstance(value, bool) or not isinstance(value, numbers.Real)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value) and not (value == math.inf and high == math.inf):
        raise ValueError(f"{name} must be finite, got {value!r}")
    bad_low = value <= low if low_open else value < low
    bad_high = value >= high if high_open and math.isfinite(high) else value > high
    if bad_low or bad_high:
        left = "(" if low_open else "["
        right = "]" if math.isfinite(high) and not high_open else ")"
        shown_high = high if math.isfinite(high) else "inf"
        raise ValueError(f"{name}={value!r} is out of range {left}{low}, {shown_high}{right}")


@dataclass(frozen=True)
class EnvConfig:
    """All constants of ``encircle_v0`` (paper.md, "Task" and "Reward").

    Keyword arguments are checked; unknown ones are errors (use :meth:`from_kwargs`).
    """

    n_robots: int = 4
    """Robots in the team for the current task, 2 <= n_robots <= max_robots."""
    n_obstacles: int = 2
    """Static obstacles for the current task, 0 <= n_obstacles <= max_obstacles."""
    target_speed: float = 0.0
    """Escape speed of the target in m/s (0 = stationary; the paper uses 0.2, 0.4, 0.6)."""
    max_robots: int = 8
    """Padding size N_max of the team view; the most robots `set_task` may ask for."""
    max_obstacles: int = 4
    """Padding size M_max of the obstacle view; the most obstacles `set_task` may ask for."""
    frame: Frame = "world"
    """Positions in observations: "world" (absolute, the paper) or "target" (relative to the target)."""
    noop_action: bool = False
    """Add a fifth, no-op action to the four axis accelerations."""
    fine_actions: bool = False
    """Add four short pushes (+x, -x, +y, -y at ``fine_action_scale`` of ``action_force``) after the
    other actions. A full push moves a robot at rest exactly 0.2 m before damping stops it, so a team
    at rest sits on a 0.2 m lattice, four times the 0.05 m tolerances; a quarter push moves it 0.05 m
    (docs/results.md, "Why: a robot cannot park on its slot")."""
    fine_action_scale: float = 0.25
    """Force of a short push as a fraction of ``action_force``, in (0, 1); used with ``fine_actions``."""
    comm_range: float = 1.0
    """Two robots closer than this (m, centre to centre) share a communication edge."""
    comm_hops: int = 3
    """K: a robot hears from robots at most this many graph hops away."""
    message_loss: float = 0.0
    """Probability in [0, 1] that a directed communication link is down for a step (for all K rounds): robot i
    then misses robot j's broadcasts, and hears of robots only over the links still up (the observation only; the
    physics and reward are unchanged). 0: the paper's lossless radio. For robustness tests and training."""
    obstacle_view_range: float = 1.0
    """A robot sees obstacles whose centre is within this distance (m)."""
    arena_half_size: float = 1.0
    """The arena is [-a, a]^2 with a = arena_half_size (m); entities spawn fully inside it."""
    robot_radius: float = 0.05
    """Robot disc radius (m)."""
    target_radius: float = 0.05
    """Target disc radius (m)."""
    obstacle_radius: float = 0.1
    """Obstacle disc radius (m)."""
    encircle_radius: float = 0.24
    """rho: radius of the encirclement circle around the target (m)."""
    comfort_distance: float = 0.04
    """D of eq. (5): a surface gap below this is uncomfortable (m)."""
    collision_gain: float = 15.0
    """k1 of eq. (5): slope of the uncomfortable-zone penalty."""
    collision_penalty: float = 2.0
    """Penalty of eq. (5) when two discs overlap (reward -collision_penalty)."""
    radius_tolerance: float = 0.05
    """Definition 1 test: each robot within this of the rho circle (m), inclusive."""
    spacing_tolerance: float = 0.05
    """Definition 1 test: each bearing-adjacent pair within this of d = 2 rho sin(pi/n) (m), inclusive."""
    reward_clip: float = 2.0
    """Upper clip of the radius (6) and spacing (7) errors."""
    max_steps: int = 50
    """Episode time limit (steps); reaching it truncates, it does not terminate."""
    dt: float = 0.1
    """Integration step (s)."""
    damping: float = 0.25
    """MPE velocity damping per step."""
    robot_mass: float = 1.0
    """Robot mass (kg)."""
    action_force: float = 5.0
    """Force of one action along its axis (N)."""
    max_speed: float = 1.0
    """Robot speed clip (m/s)."""
    contact_force: float = 100.0
    """MPE soft-contact stiffness."""
    contact_margin: float = 0.001
    """MPE soft-contact margin (m)."""
    max_spawn_tries: int = 1000
    """Rejection-sampling rounds for a non-overlapping layout before giving up."""
    obstacle_on_circle: float = 0.0
    """Probability that a new episode's first obstacle is centred in the band where it blocks a slot of
    the rho circle (within robot_radius + obstacle_radius + radius_tolerance of it, at a uniform bearing);
    the others are uniform among the layouts where it fits. 0 is the paper's uniform layout. Such layouts
    come up in about one episode in five by chance and are where trained policies fail most."""

    def __post_init__(self) -> None:
        check_range("max_robots", self.max_robots, 2, 64, integer=True)
        check_range("n_robots", self.n_robots, 2, self.max_robots, integer=True)
        check_range("max_obstacles", self.max_obstacles, 0, 64, integer=True)
        check_range("n_obstacles", self.n_obstacles, 0, self.max_obstacles, integer=True)
        check_range("target_speed", self.target_speed, 0.0, 10.0)
        if self.frame not in FRAMES:
            raise ValueError(f"frame={self.frame!r} is not one of {FRAMES}")
        if not isinstance(self.noop_action, bool):
            raise ValueError(f"noop_action must be a bool, got {self.noop_action!r}")
        if not isinstance(self.fine_actions, bool):
            raise ValueError(f"fine_actions must be a bool, got {self.fine_actions!r}")
        check_range("fine_action_scale", self.fine_action_scale, 0.0, 1.0, low_open=True, high_open=True)
        check_range("comm_range", self.comm_range, 0.0, low_open=True)
        check_range("comm_hops", self.comm_hops, 1, 64, integer=True)
        check_range("message_loss", self.message_loss, 0.0, 1.0)
        check_range("obstacle_view_range", self.obstacle_view_range, 0.0)
        check_range("arena_half_size", self.arena_half_size, 0.0, 100.0, low_open=True)
        check_range("robot_radius", self.robot_radius, 0.0, 1.0, low_open=True)
        check_range("target_radius", self.target_radius, 0.0, 1.0, low_open=True)
        check_range("obstacle_radius", self.obstacle_radius, 0.0, 1.0, low_open=True)
        check_range("encircle_radius", self.encircle_radius, 0.0, self.arena_half_size, low_open=True)
        check_range("comfort_distance", self.comfort_distance, 0.0, 1.0)
        check_range("collision_gain", self.collision_gain, 0.0, 1e3)
        check_range("collision_penalty", self.collision_penalty, 0.0, 1e3)
        check_range("radius_tolerance", self.radius_tolerance, 0.0, 1.0, low_open=True)
        check_range("spacing_tolerance", self.spacing_tolerance, 0.0, 1.0, low_open=True)
        check_range("reward_clip", self.reward_clip, 0.0, 1e3, low_open=True)
        check_range("max_steps", self.max_steps, 1, 100_000, integer=True)
        check_range("dt", self.dt, 0.0, 1.0, low_open=True)
        check_range("damping", self.damping, 0.0, 1.0)
        check_range("robot_mass", self.robot_mass, 0.0, 1e3, low_open=True)
        check_range("action_force", self.action_force, 0.0, 1e3)
        check_range("max_speed", self.max_speed, 0.0, 100.0, low_open=True)
        check_range("contact_force", self.contact_force, 0.0, 1e5)
        check_range("contact_margin", self.contact_margin, 0.0, 1.0, low_open=True)
        check_range("max_spawn_tries", self.max_spawn_tries, 1, 10**7, integer=True)
        check_range("obstacle_on_circle", self.obstacle_on_circle, 0.0, 1.0)

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> EnvConfig:
        """Build a config from keyword arguments; unknown names raise ``ValueError``."""
        known = {f.name for f in dataclasses.fields(cls)}
        extra = {k: v for k, v in kwargs.items() if k not in known}
        if extra:
            raise ValueError(f"unknown EnvConfig fields: {sorted(extra)}; known: {sorted(known)}")
        return cls(**kwargs)

    def replace(self, **changes: Any) -> EnvConfig:
        """A copy with some fields changed (validated again)."""
        return EnvConfig.from_kwargs(**{**self.to_dict(), **changes})

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of every public field (JSON-safe)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @property
    def n_actions(self) -> int:
        """4 axis accelerations, plus one no-op when ``noop_action``, plus 4 short pushes when
        ``fine_actions``."""
        return 4 + int(self.noop_action) + 4 * int(self.fine_actions)

    @property
    def action_set(self) -> str:
        """The name in :data:`ACTION_SETS` of this config's actions ("custom" for short pushes without the
        no-op, which no name covers)."""
        mine: ActionFlags = {"noop_action": self.noop_action, "fine_actions": self.fine_actions}
        return next((name for name, fields in ACTION_SETS.items() if fields == mine), "custom")

    def spacing(self, n_robots: int) -> float:
        """d = 2 rho sin(pi / n): the chord between equally spaced robots on the rho circle."""
        return 2.0 * self.encircle_radius * math.sin(math.pi / n_robots)

    @property
    def blocking_band(self) -> float:
        """Half-width (m) of the band around the rho circle where an obstacle's centre blocks a slot.

        A robot within ``radius_tolerance`` of the circle touches an obstacle whose centre is closer than
        robot_radius + obstacle_radius to it; so an obstacle centre within this band of the circle
        forbids some bearings to the encircling team.
        """
        return self.robot_radius + self.obstacle_radius + self.radius_tolerance
