"""What an episode file holds: topics, schemas, the clock, and our own protobuf messages.

An episode file is an MCAP file with protobuf-encoded messages on three topics:

| topic      | schema                     | messages                       | what                                   |
| ---------- | -------------------------- | ------------------------------ | -------------------------------------- |
| /scene     | foxglove.SceneUpdate       | one per step (reset included)  | top-down scene, frame ``world``        |
| /metrics   | encircle.EpisodeMetrics    | one per step (reset included)  | per-robot and team numbers (Plot)      |
| /episode   | encircle.EpisodeInfo       | two: at reset and at the end   | config, seed, policy; outcome at end   |

The same episode, config and outcome key-value pairs are also MCAP metadata records named
``episode``, ``config`` and ``outcome`` (see ``metadata.py``).

Log times are simulation time: step k is logged at ``SIM_EPOCH_NS + k * round(dt * 1e9)`` ns, never
the wall clock, so two runs with the same seed write the same bytes.

Our two message types are defined here as a protobuf descriptor built in code (no protoc step); the
file embeds it, so Foxglove and :mod:`mcap_protobuf` decode it without this package. In ``.proto``
form::

    syntax = "proto3";
    package encircle;
    import "google/protobuf/timestamp.proto";
    import "foxglove/KeyValuePair.proto";

    message RobotMetrics {
      uint32 index = 1;             // robot slot i (entity robot_<i> in /scene)
      int32 action = 2;             // action of the step that led here; -1 at reset
      double reward = 3;            // R_i = R_i^c + R^o + R^d; NaN at reset
      double reward_collision = 4;  // R_i^c, eq. (5); NaN at reset
      double reward_radius = 5;     // R^o, eq. (6) (shared by the team); NaN at reset
      double reward_spacing = 6;    // R^d, eq. (7) (shared by the team); NaN at reset
      double distance_error = 7;    // |p_i - p_T| - rho (m), signed: < 0 inside the circle
      double nearest_gap = 8;       // d_min of eq. (5): surface gap to the nearest robot or obstacle (m)
      double bearing_gap = 9;       // angle to the next robot counter-clockwise around the target (rad)
      bool collided = 10;           // d_min < 0
      double x = 11;                // position (m)
      double y = 12;
      double vx = 13;               // velocity (m/s)
      double vy = 14;
    }
    message EpisodeMetrics {
      google.protobuf.Timestamp timestamp = 1;  // simulation time
      uint32 step = 2;                          // steps since reset
      repeated RobotMetrics robots = 3;         // the n robots of the team, by slot
      bool encircled = 4;                       // Definition 1 holds
      double largest_bearing_gap = 5;           // largest angular gap between bearing neighbours (rad)
      double team_reward = 6;                   // mean of R_i over the team; NaN at reset
      uint32 collisions = 7;                    // robots colliding at this step
      double target_x = 8;
      double target_y = 9;
      double target_vx = 10;
      double target_vy = 11;
    }
    message EpisodeInfo {
      google.protobuf.Timestamp timestamp = 1;
      repeated foxglove.KeyValuePair episode = 2;  // run, stage, episode, seeds, policy
      repeated foxglove.KeyValuePair config = 3;   // every EnvConfig field
      repeated foxglove.KeyValuePair outcome = 4;  // empty at reset; success, length, collisions at the end
    }
"""

from __future__ import annotations

from typing import Any

from foxglove_schemas_protobuf import KeyValuePair_pb2  # noqa: F401  (registers foxglove/KeyValuePair.proto)
from google.protobuf import descriptor_pb2, descriptor_pool, timestamp_pb2
from google.protobuf.message_factory import GetMessageClass

TOPIC_SCENE = "/scene"
TOPIC_METRICS = "/metrics"
TOPIC_EPISODE = "/episode"
FRAME_ID = "world"
"""Frame of every scene entity (the simulator's world coordinates, z up)."""

SCENE_SCHEMA = "foxglove.SceneUpdate"
METRICS_SCHEMA = "encircle.EpisodeMetrics"
EPISODE_SCHEMA = "encircle.EpisodeInfo"
TOPIC_SCHEMAS: dict[str, str] = {
    TOPIC_SCENE: SCENE_SCHEMA,
    TOPIC_METRICS: METRICS_SCHEMA,
    TOPIC_EPISODE: EPISODE_SCHEMA,
}
"""Every topic of an episode file and the schema its messages use."""
ENCODING = "protobuf"
"""Schema and message encoding of every channel."""

SIM_EPOCH_NS = 0
"""Log time of the reset state. Foxglove shows times this small as elapsed seconds."""
EPISODE_INFO_MESSAGES = 2
"""Messages on /episode: one at reset, one at the end with the outcome."""

PROTO_FILE = "encircle/episode.proto"
_TIMESTAMP_FILE = "google/protobuf/timestamp.proto"
_KEY_VALUE_FILE = "foxglove/KeyValuePair.proto"

_F = descriptor_pb2.FieldDescriptorProto
_DOUBLE, _BOOL, _UINT32, _INT32, _MESSAGE = _F.TYPE_DOUBLE, _F.TYPE_BOOL, _F.TYPE_UINT32, _F.TYPE_INT32, _F.TYPE_MESSAGE

ROBOT_FIELDS: tuple[tuple[str, int], ...] = (
    ("index", _UINT32),
    ("action", _INT32),
    ("reward", _DOUBLE),
    ("reward_collision", _DOUBLE),
    ("reward_radius", _DOUBLE),
    ("reward_spacing", _DOUBLE),
    ("distance_error", _DOUBLE),
    ("nearest_gap", _DOUBLE),
    ("bearing_gap", _DOUBLE),
    ("collided", _BOOL),
    ("x", _DOUBLE),
    ("y", _DOUBLE),
    ("vx", _DOUBLE),
    ("vy", _DOUBLE),
)
"""Fields of ``encircle.RobotMetrics`` in field-number order (numbers from 1)."""
TEAM_FIELDS: tuple[tuple[str, int], ...] = (
    ("encircled", _BOOL),
    ("largest_bearing_gap", _DOUBLE),
    ("team_reward", _DOUBLE),
    ("collisions", _UINT32),
    ("target_x", _DOUBLE),
    ("target_y", _DOUBLE),
    ("target_vx", _DOUBLE),
    ("target_vy", _DOUBLE),
)
"""Scalar fields of ``encircle.EpisodeMetrics`` after timestamp (1), step (2) and robots (3)."""


def _field(
    name: str, number: int, kind: int, type_name: str = "", repeated: bool = False
) -> descriptor_pb2.FieldDescriptorProto:
    label = _F.LABEL_REPEATED if repeated else _F.LABEL_OPTIONAL
    field = _F(name=name, number=number, type=kind, label=label, json_name=_camel(name))
    if type_name:  # setting it at all, even to "", marks a scalar field as a message field
        field.type_name = type_name
    return field


def _camel(name: str) -> str:
    head, *rest = name.split("_")
    return head + "".join(part.title() for part in rest)


def file_descriptor() -> descriptor_pb2.FileDescriptorProto:
    """The ``encircle/episode.proto`` descriptor (see the module docstring for its text form)."""
    robot = descriptor_pb2.DescriptorProto(
        name="RobotMetrics",
        field=[_field(name, i + 1, kind) for i, (name, kind) in enumerate(ROBOT_FIELDS)],
    )
    team = descriptor_pb2.DescriptorProto(
        name="EpisodeMetrics",
        field=[
            _field("timestamp", 1, _MESSAGE, ".google.protobuf.Timestamp"),
            _field("step", 2, _UINT32),
            _field("robots", 3, _MESSAGE, ".encircle.RobotMetrics", repeated=True),
            *(_field(name, i + 4, kind) for i, (name, kind) in enumerate(TEAM_FIELDS)),
        ],
    )
    info = descriptor_pb2.DescriptorProto(
        name="EpisodeInfo",
        field=[
            _field("timestamp", 1, _MESSAGE, ".google.protobuf.Timestamp"),
            *(
                _field(name, i + 2, _MESSAGE, ".foxglove.KeyValuePair", repeated=True)
                for i, name in enumerate(("episode", "config", "outcome"))
            ),
        ],
    )
    return descriptor_pb2.FileDescriptorProto(
        name=PROTO_FILE,
        package="encircle",
        syntax="proto3",
        dependency=[_TIMESTAMP_FILE, _KEY_VALUE_FILE],
        message_type=[robot, team, info],
    )


def _message_classes() -> tuple[Any, Any, Any]:
    # The default pool already holds both dependencies: timestamp_pb2 and KeyValuePair_pb2 are imported.
    pool = descriptor_pool.Default()
    try:
        pool.FindFileByName(PROTO_FILE)
    except KeyError:
        pool.Add(file_descriptor())
    return tuple(GetMessageClass(pool.FindMessageTypeByName(f"encircle.{name}")) for name in _MESSAGE_NAMES)


_MESSAGE_NAMES = ("RobotMetrics", "EpisodeMetrics", "EpisodeInfo")
RobotMetrics, EpisodeMetrics, EpisodeInfo = _message_classes()
"""Protobuf message classes of ``encircle/episode.proto``."""


def step_duration_ns(dt: float) -> int:
    """One simulation step in integer nanoseconds.

    Raises:
        ValueError: ``dt`` rounds to less than 1 ns (log times would not increase).

    Example:
        >>> step_duration_ns(0.1)
        100000000
    """
    ns = round(dt * 1e9)
    if ns < 1:
        raise ValueError(f"dt={dt!r} is below 1 ns; log times would not increase")
    return ns


def sim_time_ns(step: int, dt: float) -> int:
    """Log time of step ``step``: ``SIM_EPOCH_NS + step * step_duration_ns(dt)``.

    Example:
        >>> sim_time_ns(3, 0.1)
        300000000
    """
    return SIM_EPOCH_NS + int(step) * step_duration_ns(dt)


def timestamp(ns: int) -> timestamp_pb2.Timestamp:
    """A protobuf ``Timestamp`` of ``ns`` nanoseconds after the Unix epoch."""
    return timestamp_pb2.Timestamp(seconds=ns // 1_000_000_000, nanos=ns % 1_000_000_000)
