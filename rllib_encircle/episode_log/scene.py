"""One world's state as a ``foxglove.SceneUpdate``: the top-down picture of ``render.py``, for Foxglove.

Every entity is in frame ``world`` (x, y as in the simulator, z up) and has a stable id, so each
update replaces the previous one:

| entity id      | primitives                                                                   |
| -------------- | ---------------------------------------------------------------------------- |
| ``robot_<i>``  | green cylinder of radius ``robot_radius``; velocity arrow; text label ``i``  |
| ``target``     | red cylinder of radius ``target_radius``; velocity arrow                     |
| ``obstacle_<k>`` | black cylinder of radius ``obstacle_radius``                               |
| ``comm_edges`` | blue line list, one segment per communication edge (i < j)                   |
| ``rho_circle`` | grey line loop of radius rho, posed at the target                            |
| ``arena``      | black line loop on the arena's boundary                                      |

``i`` and ``k`` are simulator slots (``robot_3`` is slot 3, the ``index`` 3 of ``/metrics``). A
velocity arrow starts at the disc's centre, points along the velocity and is ``speed *
ARROW_SECONDS`` long (shaft plus head); it is left out at zero speed.

Example:
    >>> from rllib_encircle.sim import EnvConfig, WorldState
    >>> world = WorldState.from_layout([[0.24, 0.0], [-0.24, 0.0]], [0.0, 0.0], [[0.0, 0.6]])
    >>> update = scene_update(world, EnvConfig(n_robots=2, n_obstacles=1))
    >>> [entity.id for entity in update.entities]
    ['robot_0', 'robot_1', 'target', 'obstacle_0', 'comm_edges', 'rho_circle', 'arena']
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from foxglove_schemas_protobuf.ArrowPrimitive_pb2 import ArrowPrimitive
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.TextPrimitive_pb2 import TextPrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

from rllib_encircle.colours import (  # shared with render.py
    ARENA_COLOUR,
    EDGE_COLOUR,
    LABEL_COLOUR,
    OBSTACLE_COLOUR,
    RHO_COLOUR,
    ROBOT_COLOUR,
    TARGET_COLOUR,
)
from rllib_encircle.episode_log.schema import FRAME_ID, SIM_EPOCH_NS, timestamp
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.geometry import TeamGeometry, team_geometry
from rllib_encircle.sim.state import WorldState

DISC_HEIGHT = 0.02
"""Height (m) of the flat robot and target cylinders; they stand on z = 0."""
OBSTACLE_HEIGHT = 0.04
"""Height (m) of the obstacle cylinders."""
LINE_Z = 0.001
"""Lines lie just above the ground so that the discs cover them."""
ARROW_Z = 0.03
"""Arrows float above the discs so that they stay visible from above."""
LABEL_Z = 0.05
ARROW_SECONDS = 0.3
"""A velocity arrow is as long as the distance covered in this many seconds."""
ARROW_HEAD_FRACTION = 0.3
"""Share of an arrow's length taken by its head."""
ARROW_SHAFT_DIAMETER = 0.01
ARROW_HEAD_DIAMETER = 0.025
EDGE_THICKNESS = 0.006
RHO_THICKNESS = 0.005
ARENA_THICKNESS = 0.01
LABEL_FONT_PX = 12.0
RHO_SEGMENTS = 72
"""Points on the rho circle's line loop."""

IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)


def rgba(hex_colour: str, alpha: float = 1.0) -> Color:
    """A Foxglove ``Color`` from ``#rrggbb``.

    Example:
        >>> c = rgba("#ff8000")
        >>> c.r, round(c.g, 3), c.b, c.a
        (1.0, 0.502, 0.0, 1.0)
    """
    value = hex_colour.lstrip("#")
    if len(value) != 6:
        raise ValueError(f"hex_colour={hex_colour!r} is not of the form #rrggbb")
    r, g, b = (int(value[i : i + 2], 16) / 255.0 for i in (0, 2, 4))
    return Color(r=r, g=g, b=b, a=alpha)


def robot_id(slot: int) -> str:
    """Entity id of the robot in slot ``slot``: ``robot_<slot>``."""
    return f"robot_{slot}"


def obstacle_id(slot: int) -> str:
    """Entity id of the obstacle in slot ``slot``: ``obstacle_<slot>``."""
    return f"obstacle_{slot}"


TARGET_ID, EDGES_ID, RHO_ID, ARENA_ID = "target", "comm_edges", "rho_circle", "arena"


def _set_arrow(arrow: ArrowPrimitive, x: float, y: float, vx: float, vy: float) -> bool:
    """Pose and size ``arrow`` for velocity (vx, vy) at (x, y); False (arrow untouched) at zero speed.

    The velocity comes back as ``(shaft_length + head_length) / ARROW_SECONDS`` along the pose's yaw.
    """
    speed = math.hypot(vx, vy)
    if speed == 0.0:
        return False
    length = speed * ARROW_SECONDS
    yaw = math.atan2(vy, vx)
    position, orientation = arrow.pose.position, arrow.pose.orientation
    position.x, position.y, position.z = x, y, ARROW_Z
    orientation.z, orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    arrow.shaft_length = length * (1.0 - ARROW_HEAD_FRACTION)
    arrow.head_length = length * ARROW_HEAD_FRACTION
    return True


def _points(xy: np.ndarray, z: float) -> list[Point3]:
    """(P, 2) -> P points at height z."""
    return [Point3(x=float(px), y=float(py), z=z) for px, py in xy]


def _cylinder(radius: float, height: float, colour: Color) -> CylinderPrimitive:
    """A flat cylinder standing on z = 0 at the origin (move it by setting its pose's x and y)."""
    return CylinderPrimitive(
        pose=Pose(position=Vector3(x=0.0, y=0.0, z=height / 2), orientation=IDENTITY),
        size=Vector3(x=2 * radius, y=2 * radius, z=height),
        bottom_scale=1.0,
        top_scale=1.0,
        color=colour,
    )


@dataclass(frozen=True)
class _Templates:
    """Primitives built once per config; each step copies them and sets what moves.

    Copying a template and setting two fields is about 2.5x faster than building a primitive from
    keyword arguments, and the scene is most of the recording cost.
    """

    robot: CylinderPrimitive
    target: CylinderPrimitive
    obstacle: CylinderPrimitive
    robot_arrow: ArrowPrimitive
    target_arrow: ArrowPrimitive
    label: TextPrimitive
    edges: LinePrimitive
    rho: LinePrimitive
    arena: LinePrimitive


@functools.lru_cache(maxsize=32)
def _templates(config: EnvConfig) -> _Templates:
    angle = np.linspace(0.0, 2.0 * np.pi, RHO_SEGMENTS, endpoint=False)
    circle = config.encircle_radius * np.stack([np.cos(angle), np.sin(angle)], axis=1)  # (S, 2)
    a = config.arena_half_size
    corners = np.array([[-a, -a], [a, -a], [a, a], [-a, a]])
    robot, target = rgba(ROBOT_COLOUR), rgba(TARGET_COLOUR)
    return _Templates(
        robot=_cylinder(config.robot_radius, DISC_HEIGHT, robot),
        target=_cylinder(config.target_radius, DISC_HEIGHT, target),
        obstacle=_cylinder(config.obstacle_radius, OBSTACLE_HEIGHT, rgba(OBSTACLE_COLOUR)),
        robot_arrow=ArrowPrimitive(shaft_diameter=ARROW_SHAFT_DIAMETER, head_diameter=ARROW_HEAD_DIAMETER, color=robot),
        target_arrow=ArrowPrimitive(
            shaft_diameter=ARROW_SHAFT_DIAMETER, head_diameter=ARROW_HEAD_DIAMETER, color=target
        ),
        label=TextPrimitive(
            pose=Pose(position=Vector3(z=LABEL_Z), orientation=IDENTITY),
            billboard=True,
            font_size=LABEL_FONT_PX,
            scale_invariant=True,
            color=rgba(LABEL_COLOUR),
        ),
        edges=LinePrimitive(
            type=LinePrimitive.LINE_LIST,
            pose=Pose(orientation=IDENTITY),
            thickness=EDGE_THICKNESS,
            color=rgba(EDGE_COLOUR),
        ),
        rho=LinePrimitive(
            type=LinePrimitive.LINE_LOOP,
            pose=Pose(orientation=IDENTITY),  # posed at the target at every step
            thickness=RHO_THICKNESS,
            points=_points(circle, LINE_Z),
            color=rgba(RHO_COLOUR),
        ),
        arena=LinePrimitive(
            type=LinePrimitive.LINE_LOOP,
            pose=Pose(orientation=IDENTITY),
            thickness=ARENA_THICKNESS,
            points=_points(corners, LINE_Z),
            color=rgba(ARENA_COLOUR),
        ),
    )


def _disc(entity: SceneEntity, template: CylinderPrimitive, x: float, y: float) -> None:
    entity.cylinders.append(template)  # appends a copy
    position = entity.cylinders[-1].pose.position
    position.x, position.y = x, y


def _arrow(entity: SceneEntity, template: ArrowPrimitive, x: float, y: float, vx: float, vy: float) -> None:
    if vx != 0.0 or vy != 0.0:
        entity.arrows.append(template)
        _set_arrow(entity.arrows[-1], x, y, vx, vy)


def scene_update(
    world: WorldState,
    config: EnvConfig,
    geometry: TeamGeometry | None = None,
    time_ns: int = SIM_EPOCH_NS,
) -> SceneUpdate:
    """The scene of one world (B = 1) as a ``foxglove.SceneUpdate`` (entities in the module's table).

    Args:
        world: one world (B = 1), e.g. ``state.select(b)``.
        config: the radii, rho, arena size and communication range.
        geometry: ``team_geometry(world, config)`` if already computed (B = 1).
        time_ns: the entities' timestamp (simulation time, ns).

    Returns:
        The update, entities in a fixed order: robots by slot, target, obstacles by slot, edges, rho
        circle, arena.
    """
    if world.num_worlds != 1:
        raise ValueError(f"world must hold one world (B = 1), got B = {world.num_worlds}; use state.select(b)")
    geom = team_geometry(world, config) if geometry is None else geometry
    parts = _templates(config)
    stamp = timestamp(time_ns)
    pos, vel = world.robot_pos[0], world.robot_vel[0]  # (N, 2)
    update = SceneUpdate()

    def entity(entity_id: str) -> SceneEntity:
        added = update.entities.add(id=entity_id, frame_id=FRAME_ID)
        added.timestamp.CopyFrom(stamp)
        return added

    r = config.robot_radius
    for i in np.flatnonzero(world.robot_active[0]):
        x, y = float(pos[i, 0]), float(pos[i, 1])
        robot = entity(robot_id(int(i)))
        _disc(robot, parts.robot, x, y)
        _arrow(robot, parts.robot_arrow, x, y, float(vel[i, 0]), float(vel[i, 1]))
        robot.texts.append(parts.label)
        label = robot.texts[0]
        label.text = str(int(i))
        label.pose.position.x, label.pose.position.y = x + r, y + r

    tx, ty = float(world.target_pos[0, 0]), float(world.target_pos[0, 1])
    target = entity(TARGET_ID)
    _disc(target, parts.target, tx, ty)
    _arrow(target, parts.target_arrow, tx, ty, float(world.target_vel[0, 0]), float(world.target_vel[0, 1]))

    for k in np.flatnonzero(world.obstacle_active[0]):
        _disc(
            entity(obstacle_id(int(k))),
            parts.obstacle,
            float(world.obstacle_pos[0, k, 0]),
            float(world.obstacle_pos[0, k, 1]),
        )

    i_idx, j_idx = np.nonzero(np.triu(geom.comm[0], k=1))  # (E,) each, i < j
    segments = np.stack([pos[i_idx], pos[j_idx]], axis=1).reshape(-1, 2)  # (E, 2, 2) -> (2E, 2)
    edges = entity(EDGES_ID)
    edges.lines.append(parts.edges)
    points = edges.lines[0].points
    for px, py in segments.tolist():
        points.add(x=px, y=py, z=LINE_Z)

    rho = entity(RHO_ID)
    rho.lines.append(parts.rho)
    rho.lines[0].pose.position.x, rho.lines[0].pose.position.y = tx, ty

    entity(ARENA_ID).lines.append(parts.arena)
    return update
