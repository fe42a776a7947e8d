"""ROS 2 messages as Cyclone DDS IDL structs, ROS 2's topic names and QoS, without ROS 2.

ROS 2 (rmw_cyclonedds, rmw_fastrtps) puts a message ``pkg/msg/Name`` on the
wire as the DDS type ``pkg::msg::dds_::Name_``, serialised as plain
little-endian CDR (XCDR1, encapsulation header ``00 01 00 00``), on the DDS
topic ``rt/<fully qualified topic without the leading slash>``. The structs
below carry those type names and the fields of the ROS 2 message definitions
in their order, so a ROS 2 node and losavoid read each other's samples.

Units are ROS's (REP 103): metres, seconds, radians, m/s, rad/s; x forward,
z up, angles counter-clockwise positive. Times are ``builtin_interfaces/Time``
(sec, nanosec) of the publisher's clock.

QoS: ``default_qos()`` is ROS 2's default profile (reliable, keep last 10,
volatile) for commands; ``sensor_qos()`` is ROS 2's sensor-data profile
(best effort, keep last 5, volatile) for poses. Both pin the data
representation to XCDR1, as ROS 2 uses it.
"""

# no `from __future__ import annotations`: cyclonedds resolves the field annotations itself
import math
import re
from dataclasses import dataclass, field

from cyclonedds.core import Policy, Qos
from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t
from cyclonedds.idl.annotations import final
from cyclonedds.util import duration


@dataclass
@final
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    """builtin_interfaces/Time: seconds and nanoseconds (ROS time, epoch-based)."""

    sec: t.int32 = 0
    nanosec: t.uint32 = 0


@dataclass
@final
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    """std_msgs/Header: stamp and the coordinate frame the data is in."""

    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
@final
class Bool(IdlStruct, typename="std_msgs::msg::dds_::Bool_"):
    """std_msgs/Bool."""

    data: bool = False


@dataclass
@final
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    """geometry_msgs/Vector3 (m, m/s or rad/s by use)."""

    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
@final
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    """geometry_msgs/Point (m)."""

    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
@final
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    """geometry_msgs/Quaternion (x, y, z, w); ROS's default is the identity."""

    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0
    w: t.float64 = 1.0


@dataclass
@final
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    """geometry_msgs/Pose: position (m) and orientation."""

    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
@final
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    """geometry_msgs/PoseStamped."""

    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
@final
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    """geometry_msgs/Twist: linear (m/s) and angular (rad/s) velocity in the body frame."""

    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
@final
class TwistStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    """geometry_msgs/TwistStamped."""

    header: Header = field(default_factory=Header)
    twist: Twist = field(default_factory=Twist)


def _zeros36() -> list[float]:
    return [0.0] * 36


@dataclass
@final
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    """geometry_msgs/PoseWithCovariance: row-major 6x6 covariance of (x, y, z, rotX, rotY, rotZ)."""

    pose: Pose = field(default_factory=Pose)
    covariance: t.array[t.float64, 36] = field(default_factory=_zeros36)


@dataclass
@final
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    """geometry_msgs/TwistWithCovariance."""

    twist: Twist = field(default_factory=Twist)
    covariance: t.array[t.float64, 36] = field(default_factory=_zeros36)


@dataclass
@final
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    """nav_msgs/Odometry: pose in ``header.frame_id``, twist in ``child_frame_id``."""

    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)


@dataclass
@final
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    """geometry_msgs/Transform: the child frame's origin and orientation in the parent's."""

    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


@dataclass
@final
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    """geometry_msgs/TransformStamped: ``header.frame_id`` (parent) to ``child_frame_id``."""

    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = field(default_factory=Transform)


@dataclass
@final
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    """tf2_msgs/TFMessage: what ``/tf`` and ``/tf_static`` carry."""

    transforms: t.sequence[TransformStamped] = field(default_factory=list)


MESSAGE_TYPES = (
    Time,
    Header,
    Bool,
    Vector3,
    Point,
    Quaternion,
    Pose,
    PoseStamped,
    Twist,
    TwistStamped,
    PoseWithCovariance,
    TwistWithCovariance,
    Odometry,
    Transform,
    TransformStamped,
    TFMessage,
)

_DDS_NAME = re.compile(r"^(\w+)::msg::dds_::(\w+)_$")


def dds_type_name(cls: type[IdlStruct]) -> str:
    """The DDS type name of a struct, e.g. ``geometry_msgs::msg::dds_::Twist_``."""
    return cls.__idl_typename__


def ros_type_name(cls: type[IdlStruct]) -> str:
    """The ROS 2 name of a struct's message, e.g. ``geometry_msgs/msg/Twist``."""
    m = _DDS_NAME.match(dds_type_name(cls))
    if m is None:
        raise ValueError(f"{cls.__name__}: {dds_type_name(cls)!r} is not a ROS 2 DDS type name")
    return f"{m.group(1)}/msg/{m.group(2)}"


# --- names ---------------------------------------------------------------------------------
TOPIC_PREFIX = "rt"  # ROS 2 topics on DDS; services use rq/ and rr/
_TOKEN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class Ros2NameError(ValueError):
    """A topic or namespace that ROS 2 would reject."""


def _check_tokens(kind: str, name: str, tokens: list[str]) -> None:
    for tok in tokens:
        if not _TOKEN.match(tok) or "__" in tok:
            raise Ros2NameError(
                f"{kind}: {name!r} is not a valid ROS 2 name (token {tok!r}: letters, digits, "
                "single underscores, not starting with a digit)"
            )


def resolve_topic(topic: str, namespace: str = "") -> str:
    """The fully qualified ROS 2 topic name: ``/ns/topic`` for a relative topic, else as given.

    Raises ``Ros2NameError`` naming the bad part (empty tokens, ``~``, substitutions
    and a trailing slash are rejected, as ``rcl`` rejects them).
    """
    if not topic or topic.endswith("/") or "//" in topic:
        raise Ros2NameError(f"topic: {topic!r} is not a valid ROS 2 name")
    ns = namespace.strip()
    if ns:
        if not ns.startswith("/") or (ns != "/" and (ns.endswith("/") or "//" in ns)):
            raise Ros2NameError(f"namespace: {namespace!r} must be absolute, like /robot1")
        _check_tokens("namespace", namespace, [s for s in ns.split("/") if s])
    name = topic if topic.startswith("/") else f"{ns.rstrip('/')}/{topic}"
    _check_tokens("topic", topic, name.split("/")[1:])
    return name


def dds_topic_name(topic: str, namespace: str = "") -> str:
    """The DDS topic a ROS 2 topic travels on: ``/cmd_vel`` -> ``rt/cmd_vel``."""
    return TOPIC_PREFIX + resolve_topic(topic, namespace)


# --- QoS -----------------------------------------------------------------------------------
_XCDR1 = Policy.DataRepresentation(use_cdrv0_representation=True)


def default_qos(depth: int = 10) -> Qos:
    """ROS 2's default profile: reliable, keep last ``depth`` (10), volatile; XCDR1."""
    return Qos(
        Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
        Policy.History.KeepLast(depth),
        Policy.Durability.Volatile,
        _XCDR1,
    )


def sensor_qos(depth: int = 5) -> Qos:
    """ROS 2's sensor-data profile: best effort, keep last ``depth`` (5), volatile; XCDR1."""
    return Qos(
        Policy.Reliability.BestEffort,
        Policy.History.KeepLast(depth),
        Policy.Durability.Volatile,
        _XCDR1,
    )


def tf_static_qos(depth: int = 100) -> Qos:
    """``/tf_static``'s profile: reliable, keep last ``depth``, transient local; XCDR1."""
    return Qos(
        Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
        Policy.History.KeepLast(depth),
        Policy.Durability.TransientLocal,
        _XCDR1,
    )


# --- conversions ---------------------------------------------------------------------------
def stamp(seconds: float) -> Time:
    """A ``Time`` from seconds (epoch-based, >= 0)."""
    ns = round(seconds * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds(time: Time) -> float:
    """A ``Time`` as float seconds."""
    return time.sec + time.nanosec * 1e-9


def yaw_quaternion(yaw: float) -> Quaternion:
    """The rotation by ``yaw`` rad about +z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def quaternion_yaw(q: Quaternion) -> float:
    """Heading (rad, CCW about +z) of a quaternion: its ZYX yaw."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def pose_stamped(x: float, y: float, yaw: float, time_s: float, frame_id: str) -> PoseStamped:
    """A planar pose (m, m, rad) as a PoseStamped at ``time_s`` in ``frame_id``."""
    return PoseStamped(
        header=Header(stamp=stamp(time_s), frame_id=frame_id),
        pose=Pose(position=Point(x=x, y=y, z=0.0), orientation=yaw_quaternion(yaw)),
    )


def transform_stamped(
    parent: str, child: str, x: float, y: float, yaw: float, time_s: float
) -> TransformStamped:
    """A planar transform: ``child``'s origin at (x, y) m and rotated ``yaw`` in ``parent``."""
    return TransformStamped(
        header=Header(stamp=stamp(time_s), frame_id=parent),
        child_frame_id=child,
        transform=Transform(translation=Vector3(x=x, y=y, z=0.0), rotation=yaw_quaternion(yaw)),
    )


def twist(speed: float, turn_rate: float) -> Twist:
    """A unicycle command: forward speed (m/s) along body x, turn rate (rad/s) about z."""
    return Twist(linear=Vector3(x=speed), angular=Vector3(z=turn_rate))
