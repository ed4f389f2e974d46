"""The classical baseline: decentralised slot assignment on the rho circle plus a short action search.

Each robot works from its own observation only (one row of the batch). It

1. sorts the robots it hears by bearing around the target and gives rank k the slot
   ``phase + 2 pi k / n`` on the rho circle, with ``phase`` fitted to the current bearings and nudged
   so that slots keep clear of the obstacles the team sees. Robots that hear the same team compute the
   same ring, so they agree without talking, and the bearing order is kept, so nobody has to pass
   (``slot_rule="bisector"`` instead sends each robot to the bisector of its two bearing-neighbours, a
   rule that does not need the count n; the obstacle-clear phase and step 2 then do not apply);
2. when the target escapes fast enough, widens the ring's gap that faces the nearest arena corner: the
   target flees through the widest gap, so it runs into the corner, is clipped there and stops (herding);
3. predicts the target's next move with its known escape rule (head for the midpoint of the largest
   bearing gap, paper Fig. 5) at its observed speed;
4. rolls every sequence of H discrete actions through the known MPE dynamics and takes the first action
   of the sequence that best follows a polar path to its slot, moving with the target, while keeping
   clear of the obstacles it sees and of the robots it hears, which it expects on their own way to
   their slots (``team_physics``: as fast as one push per step lets them get there from their current
   velocity); ``obstacle_contact_weight`` prices each planned step into an obstacle above any way.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from rllib_encircle.policies.base import check_observations, hide_obstacles
from rllib_encircle.policies.ring_shapes import (
    TWO_PI,
    blocking_obstacle,
    chord_excess,
    straddling_rings,
    widen_ring,
    wrap_angle,
)
from rllib_encircle.sim.config import EnvConfig, check_keys, check_range
from rllib_encircle.sim.geometry import bearing_cycle
from rllib_encircle.sim.physics import action_table, integrate
from rllib_encircle.sim.target import gap_heading

SLOT_RULES = ("even", "bisector")
"""Values of :attr:`ScriptedParams.slot_rule`."""
POSITIVE_FIELDS = ("approach_rate", "max_desired_speed", "robot_clearance", "obstacle_clearance")
"""Settings that must be > 0: the planner divides by them (a clearance of 0 made every plan cost NaN, and the
controller then always took action 0)."""


KEEP_CLEAR: dict[str, Any] = {
    "straddle": True,
    "clear_obstacle_weight": 50.0,
    "clear_slot_slack": 0.0,
    "obstacle_contact_weight": 100.0,
    "team_physics": True,
}
"""The settings of ``--policy scripted_clear``: rings that straddle an obstacle on the circle within the success
test's tolerances, paths kept clear of every obstacle that leaves a robot's slot free, no planned step into any
obstacle, and the team expected under the dynamics (made for ``--actions fine``: with four actions robots cannot
place themselves finely enough beside an obstacle). n = 8, m = 2, seed 7001: collision-free S% 90.6 stationary, 87.2
at v_T = 0.6 (docs/results.md, "Where the robots collide")."""


@dataclass
class Ring:
    """The heard robots in counter-clockwise bearing order around the target, per observation row.

    Attributes:
        bearing: (R, N) bearing of each robot slot j.
        order: (R, N) robot at rank k (heard robots first).
        rank: (R, N) rank of robot j.
        sorted_bearing: (R, N) bearing at rank k.
        count: (R,) n, robots heard (at least 1).
        valid: (R, N) bool, rank k < n.
        next_rank: (R, N) rank k + 1, cyclic.
        gap: (R, N) counter-clockwise angle from rank k to rank k + 1 (-inf past the team).
    """

    bearing: np.ndarray
    order: np.ndarray
    rank: np.ndarray
    sorted_bearing: np.ndarray
    count: np.ndarray
    valid: np.ndarray
    next_rank: np.ndarray
    gap: np.ndarray


def bearing_ring(rel: np.ndarray, known: np.ndarray) -> Ring:
    """Sort the ``known`` (R, N) robots at ``rel`` (R, N, 2) (relative to the target) by bearing."""
    n_slots = known.shape[1]
    bearing = np.arctan2(rel[..., 1], rel[..., 0])  # (R, N)
    order, _, gap, valid = bearing_cycle(bearing, known)  # the simulator's own bearing order
    count = np.maximum(known.sum(axis=1), 1)
    k = np.arange(n_slots)[None, :]
    return Ring(
        bearing=bearing,
        order=order,
        rank=np.argsort(order, axis=1, kind="stable"),
        sorted_bearing=np.take_along_axis(bearing, order, axis=1),
        count=count,
        valid=valid,
        next_rank=np.where(k + 1 < count[:, None], k + 1, 0),
        gap=gap,
    )


def bisector_angles(ring: Ring) -> np.ndarray:
    """(R, N) slot angle of each rank: the bisector of the bearings of its two bearing-neighbours, rank
    k - 1 and k + 1 (cyclic), which is its own bearing plus half the difference of the gap ahead of it
    and the gap behind it. A lone robot keeps its bearing; with two, each heads for the opposite side of
    the other. The rule does not use the count n, so it is the same at every team size; repeated, it
    evens the gaps. Ranks past the team get their (meaningless) bearing.

    Example:
        >>> ring = bearing_ring(np.array([[[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]]]), np.ones((1, 3), bool))
        >>> [round(float(a), 4) for a in bisector_angles(ring)[0]]  # bearings 0, pi/2, pi: gaps pi/2, pi/2, pi
        [-0.7854, 1.5708, 3.927]
    """
    n = ring.count[:, None]  # (R, 1)
    k = np.arange(ring.order.shape[1])[None, :]
    gap = np.where(ring.valid, ring.gap, 0.0)  # (R, N); -inf past the team
    behind = np.take_along_axis(gap, np.where(k > 0, k - 1, n - 1), axis=1)  # (R, N) gap from rank k - 1
    ahead = np.where(n > 1, gap, behind)  # a lone robot's one gap is both
    return ring.sorted_bearing + np.where(ring.valid, 0.5 * (ahead - behind), 0.0)


def heard_obstacles(obstacles: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct obstacles seen by any heard robot, packed into M slots.

    Heard robots that see the same obstacle report the same coordinates, so duplicates are exact; and
    at most M_max obstacles exist, so M slots hold them all.

    Args:
        obstacles: (R, N, M, 2) obstacle positions per heard robot.
        mask: (R, N, M) bool, real entries.

    Returns:
        (R, M, 2) positions and (R, M) bool mask of the distinct obstacles.
    """
    r, n, m, _ = obstacles.shape
    flat = obstacles.reshape(r, n * m, 2)  # (R, N, M, 2) -> (R, N*M, 2)
    ok = mask.reshape(r, n * m)
    same = np.all(np.abs(flat[:, :, None, :] - flat[:, None, :, :]) < 1e-6, axis=-1)  # (R, N*M, N*M)
    earlier = np.tril(np.ones((n * m, n * m), bool), k=-1)[None]  # [e, e'] with e' < e
    keep = ok & ~np.any(same & earlier & ok[:, None, :], axis=2)  # (R, N*M)
    first = np.argsort(~keep, axis=1, kind="stable")[:, :m]  # kept entries first
    return np.take_along_axis(flat, first[..., None], axis=1), np.take_along_axis(keep, first, axis=1)


@dataclass(frozen=True)
class ScriptedParams:
    """Gains and margins of :class:`ScriptedPolicy` (defaults tuned on n = 2, 4, 8, v_T = 0 and 0.6)."""

    approach_rate: float = 5.0
    """Share of the way to the slot the planned path should cover per second (1/s)."""
    max_desired_speed: float = 1.0
    """Cap on the planned speed toward the slot, relative to the target (m/s)."""
    velocity_weight: float = 1.0
    """Weight of the end-of-horizon velocity error against position errors in units of dt ((m/s)^2)."""
    robot_clearance: float = 0.05
    """Surface gap to another robot below which a planned path is penalised (m)."""
    robot_weight: float = 5.0
    """Weight of the robot-clearance penalty."""
    obstacle_clearance: float = 0.05
    """Surface gap to an obstacle below which a planned path is penalised (m)."""
    obstacle_weight: float = 5.0
    """Weight of the obstacle-clearance penalty."""
    obstacle_contact_weight: float = 0.0
    """Cost of each planned step whose predicted disc overlaps an obstacle it sees, whatever its slot (0: none,
    the overlap is priced only by the clearance penalty, which the way to the slot can outweigh). 100 outweighs
    any way: the plan brakes or turns in time where the horizon allows."""
    clear_obstacle_weight: float = 5.0
    """The obstacle weight for an obstacle that leaves the robot's slot clear (where one blocks the slot,
    ``obstacle_weight`` with ``obstacle_slack``)."""
    obstacle_slack: float = 0.02
    """Where a slot overlaps an obstacle, the robot stops this much short of the slot's depth (m)."""
    clear_slot_slack: float = 0.02
    """Where a slot is clear of an obstacle but nearer it than ``obstacle_clearance``, the robot may come this
    much nearer the obstacle than its slot is (m); 0: no nearer."""
    phase_candidates: int = 25
    """Formation phases tried, spread over +-pi/n around the bearing fit."""
    slot_clearance: float = 0.03
    """Surface gap a slot should keep from every obstacle (m)."""
    slot_weight: float = 100.0
    """Weight of the slot-obstacle penalty against the squared bearing change (rad^2)."""
    inner_radius: float = 0.1
    """Inside this distance to the target a robot only moves outward; moves along the circle phase in
    between here and rho (m)."""
    herd: bool = True
    """Drive a moving target into the nearest arena corner with a ring whose gap facing it is widest."""
    herd_min_speed: float = 0.3
    """Herd only a target seen moving at least this fast, or one held by a wall (m/s). A slower target is
    encircled where it runs: at v_T = 0.2, herding it cost 10 points of success at n = 5 and 8."""
    chase_spacing: float = 0.9
    """While herding, the other gaps shrink to this share of 2 pi / n (the horseshoe)."""
    herd_gap: float = 0.0
    """While herding, the gap facing the corner is this share of the full turn, whatever n (the other gaps
    share the rest); 0: from ``chase_spacing``, whose gap narrows as n grows (0.28 of the turn at n = 5,
    0.21 at n = 8). At v_T = 0.6 a wider gap at n = 8 (chase_spacing 0.75: 0.34) succeeded 83 % instead of
    75 %, while at n = 5 and 6 a narrower one did best."""
    corner_radius: float = 0.3
    """Within this distance of its corner the herded target is encircled, not chased (m)."""
    close_rate: float = 0.15
    """Near the corner the facing gap closes at most this much per step below its current width (rad)."""
    herd_spacing: float = 0.03
    """How much longer the widened gap's chord is than d (m); keep it below ``spacing_tolerance``."""
    herd_max_angle: float = 0.35
    """Cap on the widening in angle (rad); for n = 2 the chord barely changes with the gap."""
    herd_weight: float = 1.0
    """Weight of the squared angle between the widened gap and the herd direction (rad^2)."""
    predict_team: bool = True
    """Predict that the other robots follow their own planned way to their slots (else keep station)."""
    team_physics: bool = False
    """Predict the others' way under the dynamics: from their current velocity, each step's velocity change no
    larger than one push (else they are where their planned way says, however fast)."""
    predict_escape: bool = True
    """Predict the target's next move from its escape rule (else assume its last velocity goes on)."""
    horizon: int = 3
    """H: steps of the action-sequence search (n_actions ** H sequences)."""
    straddle_radius: float = 0.03
    """How far the two slots bounding a straddling gap may leave the rho circle (m); below ``radius_tolerance``."""
    straddle_margin: float = 0.015
    """How much of ``spacing_tolerance`` a ring's chords keep in reserve (m)."""
    straddle: bool = False
    """Also try rings whose widest gap straddles the obstacle nearest the circle, its two bounding slots in or
    out (``policies.ring_shapes.straddling_rings``); not while herding."""
    straddle_reach: float = 0.2
    """Straddle an obstacle whose centre lies within this distance of the rho circle (m)."""
    spacing_weight: float = 100.0
    """How much more a ring's chords outside the tolerance cost than its slots' intrusion into obstacles."""
    cross_weight: float = 1.0
    """Cost of each robot whose way along the circle to its slot passes the straddled obstacle (rad^2)."""
    straddle_max_angle: float = 0.8
    """The widest widening of the straddling gap tried (rad)."""
    passing_margin: float = 0.0
    """The planned paths treat two discs as touching once their surface gap falls below this (m), for every
    clearance penalty and the contact price: the robot passes robots and obstacles this much wider (0: at the
    discs' edges). Slots and rings are placed as without it."""
    slot_rule: str = "even"
    """How a robot picks its slot on the rho circle: ``even``, rank k of the n robots it hears gets
    ``phase + 2 pi k / n`` (needs the count n; herding and obstacle-clear phases apply); ``bisector``, the
    bisector of the bearings of its two bearing-neighbours (needs only those two: the same rule for every
    team size, repeated until the gaps are equal; no herding, no obstacle-clear phase)."""

    def __post_init__(self) -> None:
        self.check("scripted")

    def check(self, where: str) -> None:
        """Raise ``ValueError`` naming ``where.FIELD`` and its allowed range for a bad value (see
        :meth:`check_field`)."""
        for spec in dataclasses.fields(self):
            self.check_field(spec, getattr(self, spec.name), f"{where}.{spec.name}")

    @staticmethod
    def check_field(spec: dataclasses.Field[Any], value: Any, name: str) -> None:
        """Switches must be bools, ``horizon`` an integer in [1, 5] (n_actions ** H sequences),
        ``phase_candidates`` one in [1, 1000], ``herd_gap`` a share in [0, 1) and ``slot_rule`` one of
        :data:`SLOT_RULES`; every other gain or margin a finite number >= 0 (those of :data:`POSITIVE_FIELDS`
        > 0)."""
        if spec.type in ("bool", bool):
            if not isinstance(value, bool):
                raise ValueError(f"{name} must be a bool, got {value!r}")
        elif spec.name == "horizon":
            check_range(name, value, 1, 5, integer=True)
        elif spec.name == "phase_candidates":
            check_range(name, value, 1, 1000, integer=True)
        elif spec.name == "herd_gap":
            check_range(name, value, 0.0, 1.0, high_open=True)
        elif spec.name == "slot_rule":
            if value not in SLOT_RULES:
                raise ValueError(f"{name} must be one of {list(SLOT_RULES)}, got {value!r}")
        else:
            check_range(name, value, 0.0, low_open=spec.name in POSITIVE_FIELDS)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "scripted") -> ScriptedParams:
        """The defaults with ``data``'s overrides (e.g. ``{"approach_rate": 8.0}``).

        Raises:
            ValueError: a key that is not a field (the message lists the known ones), or a bad value; both
                name ``where``.

        Example:
            >>> ScriptedParams.from_dict({"approach_rate": 8}).approach_rate
            8
        """
        check_keys(cls, data, where, "a mapping of controller settings")
        specs = {spec.name: spec for spec in dataclasses.fields(cls)}
        for key, value in data.items():
            cls.check_field(specs[key], value, f"{where}.{key}")
        return cls(**data)


def avoidance_rows(controller: ScriptedPolicy, obs: dict[str, np.ndarray], actions: np.ndarray) -> np.ndarray:
    """(R,) bool: the robot observations where hiding the obstacles would change ``controller``'s action
    from ``actions`` (its actions on ``obs``): its avoidance decisions."""
    return controller.compute_actions(hide_obstacles(obs)) != actions


class ScriptedPolicy:
    """Decentralised scripted encirclement controller, vectorised over R robot observations.

    Example:
        >>> from rllib_encircle.sim import EncircleWorld
        >>> config = EnvConfig(n_robots=4)
        >>> obs = EncircleWorld(config, seed=0).reset()
        >>> ScriptedPolicy(config).compute_actions({k: v[0] for k, v in obs.items()}).shape
        (8,)
    """

    def __init__(self, config: EnvConfig, params: ScriptedParams | None = None) -> None:
        self.config = config
        self.params = params or ScriptedParams()
        grids = np.meshgrid(*[np.arange(config.n_actions)] * self.params.horizon, indexing="ij")
        self._sequences = np.stack([g.ravel() for g in grids], axis=1)  # (S, H), S = n_actions ** H
        self._obstacle_contact = config.robot_radius + config.obstacle_radius  # centre distance at touch

    def compute_actions(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """(R,) int64 actions for R robot observations (leading axis R on every key)."""
        cost = self._plan_costs(obs)  # (R, S)
        return self._sequences[np.argmin(cost, axis=1), 0].astype(np.int64)

    def first_action_costs(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """(R, A) for each first action, the cost of the best plan that starts with it.

        ``compute_actions`` is the argmin of each row (the first of equal minima). The gaps between the
        entries say how much the controller prefers one action: near-equal costs are near-ties.
        """
        cost = self._plan_costs(obs)  # (R, S); sequences run first action slowest (meshgrid "ij")
        return cost.reshape(cost.shape[0], self.config.n_actions, -1).min(axis=2)

    def _plan_costs(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """(R, S) the cost of each of the S action sequences for R robot observations."""
        r = check_observations(obs, self.config)
        rows = np.arange(r)
        own = np.argmax(obs["self_index"], axis=1)  # (R,)
        known = obs["robot_mask"] > 0.5  # (R, N)
        target = obs["target"].astype(np.float64)  # (R, 4)
        robots = obs["robots"].astype(np.float64)  # (R, N, 5)
        # Work relative to the target in both frames; the target row always has its absolute position.
        origin = target[:, 2:4] if self.config.frame == "world" else np.zeros((r, 2))  # (R, 2)
        rel = robots[..., 2:4] - origin[:, None, :]  # (R, N, 2)
        vel = robots[..., 0:2]  # (R, N, 2)
        obstacles = obs["obstacles"][..., 2:4].astype(np.float64) - origin[:, None, None, :]  # (R, N, M, 2)
        obstacle_mask = obs["obstacle_mask"] > 0.5  # (R, N, M)

        ring = bearing_ring(rel, known)
        if self.params.slot_rule == "bisector":
            slot_angles = bisector_angles(ring)  # (R, N) by rank
            slot_radii = np.full(slot_angles.shape, self.config.encircle_radius)
        else:
            herd = self._herd(target, ring) if self.params.herd else (None, None)
            slot_angles, slot_radii = self._slot_angles(ring, *heard_obstacles(obstacles, obstacle_mask), *herd)
        team_angle = np.take_along_axis(slot_angles, ring.rank, axis=1)  # (R, N) slot of robot j
        team_radius = np.take_along_axis(slot_radii, ring.rank, axis=1)[..., None]  # (R, N, 1)
        team_slot = team_radius * np.stack([np.cos(team_angle), np.sin(team_angle)], axis=-1)
        team_offset = self._slot_offset(rel.reshape(-1, 2), team_slot.reshape(-1, 2)).reshape(rel.shape)  # (R, N, 2)
        slot, offset = team_slot[rows, own], team_offset[rows, own]  # (R, 2)
        target_vel = self._target_velocity(ring, rel, target) if self.params.predict_escape else target[:, 0:2]

        others = known.copy()
        others[rows, own] = False
        if not self.params.predict_team:
            team_offset = np.zeros_like(team_offset)  # the others keep station relative to the target
        own_obstacles, own_obstacle_mask = obstacles[rows, own], obstacle_mask[rows, own]  # (R, M, 2), (R, M)
        # Where no phase keeps every slot clear (an obstacle on a crowded circle), a robot may go nearly as
        # close to an obstacle as its slot is: encircling with a touch beats not encircling.
        slot_gap = np.linalg.norm(slot[:, None, :] - own_obstacles, axis=-1) - self._obstacle_contact  # (R, M)
        slack = np.where(slot_gap >= 0.0, self.params.clear_slot_slack, self.params.obstacle_slack)  # (R, M)
        allowed = np.minimum(self.params.obstacle_clearance, slot_gap + slack)
        return self._sequence_costs(
            rel[rows, own],
            vel[rows, own],
            offset,
            target_vel,
            rel,
            vel,
            team_offset,
            others,
            own_obstacles,
            own_obstacle_mask,
            allowed,
            np.where(slot_gap >= 0.0, self.params.clear_obstacle_weight, self.params.obstacle_weight),
        )

    def _slot_angles(
        self,
        ring: Ring,
        obstacles: np.ndarray,
        obstacle_mask: np.ndarray,
        herd: np.ndarray | None,
        extra: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(R, N) angle and (R, N) radius of the slot of each rank.

        The ring is evenly spaced, rotated by the phase that moves the robots least while keeping slots
        clear of obstacles. When ``herd`` is given, the gap facing the herd direction is widened: the
        target always flees through the widest gap, so a clearly widest gap makes its course steady and
        points it where the team wants (see :meth:`_herd`).

        Args:
            ring: the heard robots in bearing order.
            obstacles: (R, M, 2) distinct obstacles heard of, relative to the target.
            obstacle_mask: (R, M) bool, real obstacle slots.
            herd: (R,) direction to drive the target in (rad), NaN where the target is not herded.
            extra: (R,) widening of the gap facing ``herd`` (rad).
        """
        cfg, prm = self.config, self.params
        r, n_slots = ring.order.shape
        n = ring.count[:, None]  # (R, 1)
        valid = ring.valid
        even = TWO_PI / n  # (R, 1) gap of an even ring
        rank = np.arange(n_slots)[None, :]
        # Least-motion phase of an even ring: the circular mean of bearing_k - 2 pi k / n.
        offset = ring.sorted_bearing - rank * even
        phase0 = np.arctan2((np.sin(offset) * valid).sum(1), (np.cos(offset) * valid).sum(1))  # (R,)
        # Shifting by more than pi/n never helps: a shift of 2 pi/n is the same ring relabelled.
        phases = phase0[:, None] + np.linspace(-1.0, 1.0, prm.phase_candidates)[None, :] * (np.pi / n)  # (R, C)
        angles = phases[:, :, None] + (rank * even)[:, None, :]  # (R, C, N)
        cost = np.zeros(phases.shape)

        if herd is not None:
            if extra is None:
                raise ValueError("a herd direction needs its gap widening, extra")
            herding = np.isfinite(herd)[:, None]  # (R, 1)
            aim = np.where(herding, herd[:, None], 0.0) - phases  # (R, C) herd direction seen from the phase
            miss, shift = widen_ring(aim, ring.count, extra, n_slots)
            cost += np.where(herding, prm.herd_weight * miss**2, 0.0)
            angles = angles + np.where(herding[:, :, None], shift, 0.0)

        radii = np.full(angles.shape, cfg.encircle_radius)  # (R, C, N)
        straddle = prm.straddle and obstacle_mask.any()
        aim, has = blocking_obstacle(obstacles, obstacle_mask, cfg.encircle_radius, prm.straddle_reach)
        cost = self._ring_costs(angles, radii, cost, ring, obstacles, obstacle_mask, (aim, has) if straddle else None)
        best = np.argmin(cost, axis=1)  # (R,)
        rows = np.arange(r)
        angles, radii = angles[rows, best], radii[rows, best]
        # Rings that straddle the obstacle nearest the circle, only where one is near it and the target is not
        # herded (elsewhere they are not candidates); one wins only where it costs strictly less.
        straddling = has & straddle if herd is None else has & straddle & ~np.isfinite(herd)
        if not straddling.any():
            return angles, radii
        sub = np.flatnonzero(straddling)
        sub_ring = Ring(*(getattr(ring, f.name)[sub] for f in dataclasses.fields(Ring)))
        extras = np.linspace(0.0, prm.straddle_max_angle, 5)[1:]
        rim = np.array([-1.0, -0.6, -0.3, 0.0, 0.5]) * prm.straddle_radius + cfg.encircle_radius
        wide_a, wide_r, real = straddling_rings(aim[sub], sub_ring.count, n_slots, extras, rim)
        wide_r = np.where(np.isnan(wide_r), cfg.encircle_radius, wide_r)
        blocking = (aim[sub], has[sub])
        wide_cost = self._ring_costs(
            wide_a, wide_r, np.where(real, 0.0, np.inf), sub_ring, obstacles[sub], obstacle_mask[sub], blocking
        )
        wide_best = np.argmin(wide_cost, axis=1)  # (R',)
        wins = wide_cost[np.arange(len(sub)), wide_best] < cost[sub, best[sub]]
        angles[sub[wins]] = wide_a[wins, wide_best[wins]]
        radii[sub[wins]] = wide_r[wins, wide_best[wins]]
        return angles, radii

    def _ring_costs(
        self,
        angles: np.ndarray,
        radii: np.ndarray,
        cost: np.ndarray,
        ring: Ring,
        obstacles: np.ndarray,
        obstacle_mask: np.ndarray,
        blocking: tuple[np.ndarray, np.ndarray] | None,
    ) -> np.ndarray:
        """(R, C) the cost of each candidate ring: ``cost`` (R, C) plus, where ``blocking`` (the bearing (R,) of
        the obstacle nearest the circle and (R,) bool, a row has one) is given, one per robot whose way along
        the circle passes that obstacle; then the squared bearing change, the slots' intrusion into the
        obstacles (R, M, 2) and, with ``straddle``, how far its chords leave the tolerance.

        Args:
            angles, radii: (R, C, N) each rank's slot in each candidate.
        """
        cfg, prm = self.config, self.params
        valid = ring.valid
        if blocking is not None:
            aim, has = blocking
            # A robot whose way along the circle to its slot passes the obstacle's bearing must get round it.
            ahead = wrap_angle(angles - ring.sorted_bearing[:, None, :])  # (R, C, N)
            towards = wrap_angle(aim[:, None, None] - ring.sorted_bearing[:, None, :])
            crosses = (np.sign(ahead) == np.sign(towards)) & (np.abs(towards) < np.abs(ahead)) & valid[:, None, :]
            cost = cost + np.where(has[:, None], prm.cross_weight * crosses.sum(-1), 0.0)
        cost = cost + (wrap_angle(ring.sorted_bearing[:, None, :] - angles) ** 2 * valid[:, None, :]).sum(2)
        slots = radii[..., None] * np.stack([np.cos(angles), np.sin(angles)], axis=-1)  # (R, C, N, 2)
        dist = np.sqrt(((slots[:, :, :, None, :] - obstacles[:, None, None, :, :]) ** 2).sum(-1))  # (R, C, N, M)
        clearance = self._obstacle_contact + prm.slot_clearance
        intrusion = np.maximum(clearance - dist, 0.0) * obstacle_mask[:, None, None, :] * valid[:, None, :, None]
        cost += prm.slot_weight * (intrusion**2).sum(axis=(2, 3)) / clearance**2
        if prm.straddle:  # only straddling rings vary their chords; even or herding candidates share one set of gaps
            d = 2.0 * cfg.encircle_radius * np.sin(np.pi / np.maximum(ring.count, 2))  # (R,)
            reach = cfg.spacing_tolerance - prm.straddle_margin
            low = np.maximum(d - reach, 2 * cfg.robot_radius + prm.robot_clearance)
            excess = chord_excess(slots, valid, ring.count, low, d + reach)  # (R, C)
            cost += prm.slot_weight * prm.spacing_weight * (excess / cfg.spacing_tolerance) ** 2
        return cost

    def _herd(self, target: np.ndarray, ring: Ring) -> tuple[np.ndarray, np.ndarray]:
        """Where to drive the target, and how much to widen the ring's gap that faces that way.

        An escaping target always flees through the widest gap. While it runs, the team follows it in a
        horseshoe (one gap much wider than the rest) that sends it into the arena corner nearest to it,
        where it is clipped on both axes and stops. Near the corner the horseshoe closes, by at most
        ``close_rate`` per step below the gap the robots actually leave, so that the facing gap stays
        the widest and the target stays pinned, down to an even ring whose facing gap is only slightly
        wider (within the spacing tolerance). A target that is still or slow (below ``herd_min_speed``,
        away from the walls) is left alone: an even ring is the most tolerant, and the robots, five times
        faster than a 0.2 m/s target, catch it where it runs.

        Args:
            target: (R, 4) the target row [v, p] (absolute position).
            ring: the heard robots in bearing order.

        Returns:
            (R,) herd direction (rad), NaN where the target is not herded, and (R,) widening (rad).
        """
        cfg, prm = self.config, self.params
        count = ring.count
        pos = target[:, 2:4]
        limit = cfg.arena_half_size - cfg.target_radius
        sign = np.where(pos >= 0.0, 1.0, -1.0)  # (R, 2) quadrant of the nearest corner
        at_wall = np.abs(pos) >= limit - 1e-6  # (R, 2)
        speed = np.linalg.norm(target[:, 0:2], axis=1)
        moving = (speed >= max(prm.herd_min_speed, 1e-6)) | at_wall.any(axis=1)
        to_corner = sign * limit - pos
        distance = np.linalg.norm(to_corner, axis=1)
        toward = np.where((distance < 1e-6)[:, None], sign, to_corner)  # in the corner: diagonally into it
        direction = np.arctan2(toward[:, 1], toward[:, 0])

        even = TWO_PI / count
        if prm.herd_gap > 0.0:  # the facing gap is a fixed share of the turn: widen it by the rest
            chase = np.maximum(prm.herd_gap * TWO_PI - even, 0.0)
        else:
            chase = (count - 1) * (1.0 - prm.chase_spacing) * even  # others shrink to chase_spacing * even
        chord_slope = cfg.encircle_radius * np.cos(np.pi / count)  # d(chord)/d(gap angle)
        capture = np.minimum(prm.herd_max_angle, prm.herd_spacing / np.maximum(chord_slope, 1e-9))
        # The gap the robots leave now around the herd direction: the rank just clockwise of it.
        behind = np.argmin(np.where(ring.valid, np.mod(direction[:, None] - ring.sorted_bearing, TWO_PI), np.inf), 1)
        facing = ring.gap[np.arange(len(count)), behind]
        closing = np.clip(facing - prm.close_rate - even, capture, np.maximum(chase, capture))
        extra = np.where(distance <= prm.corner_radius, closing, chase)
        return np.where(moving, direction, np.nan), extra

    def _target_velocity(self, ring: Ring, rel: np.ndarray, target: np.ndarray) -> np.ndarray:
        """(R, 2) the target's velocity over the coming step, from its escape rule (paper Fig. 5).

        The target heads for the midpoint of the two robots bounding the largest bearing gap (along the
        gap's bisector when the gap is pi or more), at the speed it was last seen moving, and stays in
        the arena. This is the simulator's rule applied to the robots this robot hears.

        Args:
            ring: the heard robots in bearing order.
            rel: (R, N, 2) robot positions relative to the target.
            target: (R, 4) the target row [v, p] (absolute position).
        """
        cfg = self.config
        rows = np.arange(ring.order.shape[0])
        nxt, gap = ring.next_rank, ring.gap
        widest = np.argmax(gap, axis=1)  # (R,)
        first = ring.order[rows, widest]
        second = ring.order[rows, nxt[rows, widest]]
        widest_gap = np.where(np.isfinite(gap[rows, widest]), gap[rows, widest], 2 * np.pi)  # lone robot rows
        heading = gap_heading(rel[rows, first], rel[rows, second], ring.sorted_bearing[rows, widest], widest_gap)
        speed = np.linalg.norm(target[:, 0:2], axis=1, keepdims=True)  # unknown (0) before it first moves
        limit = cfg.arena_half_size - cfg.target_radius
        next_pos = np.clip(target[:, 2:4] + heading * speed * cfg.dt, -limit, limit)
        return (next_pos - target[:, 2:4]) / cfg.dt

    def _slot_offset(self, own_rel: np.ndarray, slot: np.ndarray) -> np.ndarray:
        """(R, 2) the way to ``slot`` (R, 2) in polar form: the radius error along the radial direction plus
        the arc length to the slot along the tangent.

        Steering along this polar offset rather than the straight line to the slot keeps robots from
        cutting across the target and through each other on their way around the circle.
        """
        prm = self.params
        rho = np.linalg.norm(slot, axis=1)  # (R,) the slot's radius
        slot_angle = np.arctan2(slot[:, 1], slot[:, 0])
        radius = np.linalg.norm(own_rel, axis=1)  # (R,)
        # A robot sitting on the target has no bearing: use its slot's direction.
        bearing = np.where(radius > 1e-6, np.arctan2(own_rel[:, 1], own_rel[:, 0]), slot_angle)
        radial_dir = np.stack([np.cos(bearing), np.sin(bearing)], axis=1)  # (R, 2)
        tangent_dir = np.stack([-radial_dir[:, 1], radial_dir[:, 0]], axis=1)
        arc = rho * wrap_angle(slot_angle - bearing)
        # Near the target a robot's bearing swings with every small move, and with it the bearing order
        # that assigns the slots; so a robot deep inside the circle first moves out radially.
        arc *= np.clip((radius - prm.inner_radius) / (self.config.encircle_radius - prm.inner_radius), 0.0, 1.0)
        return (rho - radius)[:, None] * radial_dir + arc[:, None] * tangent_dir

    def _planned(self, start: np.ndarray, offset: np.ndarray, target_vel: np.ndarray, lead: float) -> np.ndarray:
        """Where a robot at ``start`` should be ``lead`` seconds on (relative to the target now).

        It covers a growing share of its polar ``offset`` to the slot, no faster than
        ``max_desired_speed``, while moving with the target. Shapes (..., 2), broadcast together.
        """
        prm = self.params
        distance = np.linalg.norm(offset, axis=-1, keepdims=True)
        share = np.minimum(prm.approach_rate * lead, prm.max_desired_speed * lead / np.maximum(distance, 1e-12))
        return start + target_vel * lead + offset * np.minimum(share, 1.0)

    def _sequence_costs(
        self,
        own_rel: np.ndarray,
        own_vel: np.ndarray,
        offset: np.ndarray,
        target_vel: np.ndarray,
        rel: np.ndarray,
        team_vel: np.ndarray,
        team_offset: np.ndarray,
        others: np.ndarray,
        obstacles: np.ndarray,
        obstacle_mask: np.ndarray,
        obstacle_allowed: np.ndarray,
        obstacle_weight: np.ndarray,
    ) -> np.ndarray:
        """(R, S) cost of each action sequence: how well its predicted path follows the way to the slot.

        Every sequence of H actions is rolled out with the known MPE dynamics (no contacts). Planning
        positions a few steps ahead matters: with only four fixed pushes of 0.5 m/s, a one-step
        velocity tracker falls into a two-step flutter whose mean velocity is zero and stalls short of
        its slot.

        The rollout runs over the tree of action prefixes (:func:`prefix_rollout`): each prefix's running
        cost is shared by the sequences that start with it.

        Args:
            own_rel, own_vel: (R, 2) the robot's position (relative to the target) and velocity.
            offset: (R, 2) polar way to the slot (see :meth:`_slot_offset`).
            target_vel: (R, 2) predicted target velocity, assumed to hold over the horizon.
            rel: (R, N, 2) heard robots' positions relative to the target.
            team_vel: (R, N, 2) their velocities.
            team_offset: (R, N, 2) the polar way of each heard robot to its slot (zero: keep station).
            others: (R, N) bool, heard robots other than itself.
            obstacles: (R, M, 2) obstacles the robot sees, relative to the target.
            obstacle_mask: (R, M) bool, real obstacle slots.
            obstacle_allowed: (R, M) smallest surface gap to each obstacle that goes unpenalised (m).
            obstacle_weight: (R, M) weight of coming closer than that.
        """
        cfg, prm = self.config, self.params
        n_actions = cfg.n_actions
        cost = np.zeros((own_rel.shape[0], 1))  # (R, P) running cost of each prefix (one, empty, before step 0)
        others_pos, others_v = rel, team_vel  # (R, N, 2) under team_physics
        robot_touch = 2 * cfg.robot_radius + prm.passing_margin  # centre distances planned as touching
        obstacle_touch = self._obstacle_contact + prm.passing_margin
        rollout = list(prefix_rollout(own_rel, own_vel, prm.horizon, cfg))  # H steps of (R, A ** (t + 1), 2)
        for t, (pos, _) in enumerate(rollout):
            cost = np.repeat(cost, n_actions, axis=1)  # each prefix's cost goes on in its A continuations
            lead = (t + 1) * cfg.dt
            goal = self._planned(own_rel, offset, target_vel, lead)  # (R, 2)
            cost += ((pos - goal[:, None, :]) ** 2).sum(-1) / cfg.dt**2

            # The others are expected on their own planned way, not extrapolated from their velocity:
            # that is mostly the +-0.3 m/s flutter of the discrete pushes and raises false alarms.
            others_t = self._planned(rel, team_offset, target_vel[:, None, :], lead)  # (R, N, 2)
            if prm.team_physics:  # they head for that point with at most one full push per step
                wanted = ((others_t - others_pos) / cfg.dt - others_v * (1.0 - cfg.damping)) * cfg.robot_mass / cfg.dt
                size = np.sqrt((wanted**2).sum(-1, keepdims=True))  # (R, N, 1) the force that would get there
                force = wanted * np.minimum(1.0, cfg.action_force / np.maximum(size, 1e-12))
                others_pos, others_v = integrate(others_pos, others_v, force, cfg)
                others_t = others_pos
            gap = np.sqrt(((pos[:, :, None, :] - others_t[:, None]) ** 2).sum(-1)) - robot_touch
            close = np.maximum(prm.robot_clearance - gap, 0.0) / prm.robot_clearance * others[:, None, :]
            cost += prm.robot_weight * (close**2).sum(-1)  # (R, P)

            gap = np.sqrt(((pos[:, :, None, :] - obstacles[:, None]) ** 2).sum(-1)) - obstacle_touch
            close = np.maximum(obstacle_allowed[:, None] - gap, 0.0) / prm.obstacle_clearance * obstacle_mask[:, None]
            cost += (obstacle_weight[:, None] * close**2).sum(-1)
            if prm.obstacle_contact_weight > 0.0:
                cost += prm.obstacle_contact_weight * ((gap < 0.0) & obstacle_mask[:, None]).sum(-1)
        # Arrive moving with the target: a path that ends fast overshoots after the horizon.
        v = rollout[-1][1]  # (R, S, 2)
        cost += prm.velocity_weight * ((v - target_vel[:, None, :]) ** 2).sum(-1)
        return cost  # (R, S): after H steps the prefixes are the sequences, in self._sequences' order


def prefix_rollout(
    own_rel: np.ndarray, own_vel: np.ndarray, horizon: int, config: EnvConfig
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Roll one robot out under every sequence of ``horizon`` discrete actions, over the tree of their prefixes.

    Step t has A ** (t + 1) distinct states, not A ** H: A + A ** 2 + A ** 3 for H = 3 instead of 3 A ** 3 (at
    nine actions 819 rows, not 2,187). The dynamics are the MPE step without contacts: damp, push, clip the
    speed, move.

    Args:
        own_rel: (R, 2) the robot's position; own_vel: (R, 2) its velocity.

    Yields:
        For t = 0 ... H - 1, (R, A ** (t + 1), 2) positions and velocities after step t, one row per prefix
        of t + 1 actions, first action slowest (the order of ``meshgrid(..., indexing="ij")``); after the last
        step the rows are the A ** H sequences.
    """
    dv = action_table(config) / config.robot_mass * config.dt  # (A, 2) velocity change of each push
    n_actions = len(dv)
    r = own_rel.shape[0]
    pos, v = own_rel[:, None, :], own_vel[:, None, :]  # (R, P, 2), P = 1 before the first step
    for _ in range(horizon):
        prefixes = pos.shape[1] * n_actions
        v = (v[:, :, None, :] * (1.0 - config.damping) + dv[None, None]).reshape(r, prefixes, 2)
        speed = np.sqrt((v**2).sum(-1, keepdims=True))
        v = v * np.minimum(1.0, config.max_speed / np.maximum(speed, 1e-12))
        pos = np.repeat(pos, n_actions, axis=1) + v * config.dt
        yield pos, v


def soft_targets(costs: np.ndarray, temperature: float) -> np.ndarray:
    """(R, A) float32 ``softmax(-(costs - row min) / temperature)``: the controller's preference per action,
    from its (R, A) :meth:`ScriptedPolicy.first_action_costs` (the soft labels of imitation and of PPO's
    teacher term).

    Example:
        >>> [round(float(p), 3) for p in soft_targets(np.array([[0.0, 0.1, 2.0, 2.0]]), 0.1)[0]]
        [0.731, 0.269, 0.0, 0.0]
    """
    z = -(costs - costs.min(axis=1, keepdims=True)) / temperature  # (R, A), max 0
    e = np.exp(z)
    return (e / e.sum(axis=1, keepdims=True)).astype(np.float32)
