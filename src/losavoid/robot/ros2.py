"""ROS 2 over Cyclone DDS: a participant, a pose source and a velocity-command sink.

No ROS 2 install is needed: ``cyclonedds`` speaks DDS, and the types, topic
names and QoS of ``losavoid.robot.ros2_msgs`` are ROS 2's, so ROS 2 nodes on
the same domain see losavoid's topics as their own (``ros2 topic echo
/cmd_vel`` works).

Discovery (``discovery_config``) is ROS 2's own, read from the same environment rcl reads
and turned into Cyclone DDS settings exactly as ``rmw_cyclonedds_cpp`` does, so a stock ROS 2
node with the same environment (none, by default) sees losavoid's participants and topics:

* ``ROS_AUTOMATIC_DISCOVERY_RANGE``: ``SUBNET`` (unset or empty: ROS 2's default) leaves
  Cyclone's defaults: multicast discovery on the machine's chosen interface, so every host on
  the subnet finds the topics, ``/cmd_vel`` included, unauthenticated (as in ROS 2 itself;
  SROS2, DDS security, is the secure path, and losavoid does not configure it);
  ``LOCALHOST``: no multicast, unicast discovery to localhost; ``OFF``: no discovery at all
  (a domain tag no other process has); ``SYSTEM_DEFAULT``: Cyclone's defaults, untouched. Any
  other value is taken as ``LOCALHOST`` with a warning, as rcl does;
* ``ROS_STATIC_PEERS``: ``;``-separated addresses added as unicast peers (with ``SUBNET``
  and ``LOCALHOST``; ignored with a warning for ``OFF`` and ``SYSTEM_DEFAULT``);
* ``ROS_LOCALHOST_ONLY=1`` (deprecated in ROS 2, still honoured): ``LOCALHOST``, and the
  static peers ignored;
* ``ROS_DOMAIN_ID``: the domain (0 if unset);
* ``CYCLONEDDS_URI``: appended after those settings, as rmw_cyclonedds does (it wins).

``localhost=True`` (``--localhost`` on the command line, or ``LOSAVOID_ROS2_LOCALHOST=1``)
is stricter than ROS 2's ``LOCALHOST``: the participant binds the loopback interface only
(``LOOPBACK_CONFIG``), so nothing of it is reachable from another host, and it still finds
and is found by ROS 2 nodes on the same machine (they reach it by unicast on localhost).

Poses (``Ros2PoseSource``): ``geometry_msgs/PoseStamped`` or
``nav_msgs/Odometry`` on one topic per body (``robot``, ``obstacle_0``, ...),
sensor-data QoS. A sample whose numbers are not finite, whose frame is not the
expected one, whose quaternion is not a rotation, or that jumps more than
``max_jump`` m from the body's last good pose is kept as an *invalid* pose
(the runtime stops the robot on it) and logged once per cause on the
``losavoid.ros2`` logger.

Commands (``Ros2CommandSink``): ``geometry_msgs/Twist`` (or ``TwistStamped``)
on ``cmd_vel`` with ROS 2's default QoS; ``stop()`` publishes a zero command
and then nothing more.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from collections.abc import Callable, Sequence

from cyclonedds.core import Listener
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from losavoid.robot import ros2_msgs as msgs
from losavoid.robot.mocap import BodyPose, PoseSource
from losavoid.robot.ros2_settings import WORLD_FRAME

log = logging.getLogger("losavoid.ros2")

ROBOT_BODY = "robot"
OBSTACLE_PREFIX = "obstacle_"
TF_TOPIC = "/tf"
DEFAULT_CMD_TOPIC = "/cmd_vel"
DEFAULT_POSE_TOPIC = "/robot/pose"
DEFAULT_ODOM_TOPIC = "/odom"
ACTIVE_TOPIC = "/losavoid/avoidance_active"  # std_msgs/Bool: the supervisor's avoidance flag
MAX_DOMAIN_ID = 232  # the largest id whose DDS ports fit (ROS 2 recommends 0-101)

LOOPBACK_CONFIG = """<?xml version="1.0" encoding="UTF-8"?>
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>
      <Peers><Peer Address="127.0.0.1"/></Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
"""


RANGES = ("SUBNET", "LOCALHOST", "OFF", "SYSTEM_DEFAULT")
LOCALHOST_ENV = "LOSAVOID_ROS2_LOCALHOST"
MAX_PEER_LENGTH = 255  # rmw's RMW_DISCOVERY_OPTIONS_STATIC_PEERS_MAX_LENGTH - 1


def _xml_attr(text: str) -> str:
    return text.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")


def discovery_settings(env: dict | None = None) -> tuple[str, list[str]]:
    """(range, static peers) from ``env`` as rcl reads them (module docstring)."""
    env = os.environ if env is None else env
    if env.get("ROS_LOCALHOST_ONLY", "")[:1] == "1":
        return "LOCALHOST", []
    raw = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "")
    if raw == "":
        rng = "SUBNET"
    elif raw in RANGES:
        rng = raw
    else:
        log.warning(
            "ros2: invalid value %r for ROS_AUTOMATIC_DISCOVERY_RANGE, assuming localhost only",
            raw,
        )
        rng = "LOCALHOST"
    peers = []
    if rng != "OFF":
        for peer in env.get("ROS_STATIC_PEERS", "").split(";"):
            if not peer:
                continue
            if len(peer) > MAX_PEER_LENGTH:
                log.warning("ros2: static peer %r is too long; skipped", peer[:40])
                continue
            peers.append(peer)
    return rng, peers


def discovery_config(env: dict | None = None, localhost: bool = False) -> str:
    """The Cyclone DDS configuration a participant gets (module docstring), '' for none."""
    env = os.environ if env is None else env
    rng, peers = discovery_settings(env)
    parts = []
    if rng in ("OFF", "SYSTEM_DEFAULT") and peers:
        log.warning("ros2: ROS_STATIC_PEERS ignored with discovery range %s", rng)
    add_local = rng == "LOCALHOST"
    add_peers = rng in ("SUBNET", "LOCALHOST")
    no_multicast = rng in ("LOCALHOST", "OFF")
    if add_local or (add_peers and peers) or no_multicast:
        xml = "<CycloneDDS><Domain>"
        if no_multicast:
            xml += "<General><AllowMulticast>false</AllowMulticast></General>"
        if rng == "OFF":
            xml += "<Discovery><ParticipantIndex>none</ParticipantIndex>"
            xml += f"<Tag>ros_discovery_off_{os.getpid()}</Tag>"
        else:
            xml += "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
            xml += "<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>"
        if add_local or (add_peers and peers):
            xml += "<Peers>"
            if add_local:
                xml += '<Peer address="localhost"/>'
            for p in peers if add_peers else []:
                xml += f'<Peer address="{_xml_attr(p)}"/>'
            xml += "</Peers>"
        xml += "</Discovery></Domain></CycloneDDS>"
        parts.append(xml)
    if env.get("CYCLONEDDS_URI"):
        parts.append(env["CYCLONEDDS_URI"])
    if localhost or env.get(LOCALHOST_ENV, "") == "1":
        parts.append(LOOPBACK_CONFIG)
    return ",".join(parts)


def default_obstacle_topic(j: int) -> str:
    """Obstacle j's pose topic: ``/obstacle_j/pose``."""
    return f"/{OBSTACLE_PREFIX}{j}/pose"


class Ros2Error(ValueError):
    """A ROS 2 setting that cannot work (domain id, topic name, message kind)."""


def domain_id_from_env(value: int | None = None) -> int:
    """``value``, else ``ROS_DOMAIN_ID``, else 0; checked to lie in 0..232."""
    if value is None:
        raw = os.environ.get("ROS_DOMAIN_ID", "").strip()
        try:
            value = int(raw) if raw else 0
        except ValueError:
            raise Ros2Error(f"ROS_DOMAIN_ID: {raw!r} is not an integer") from None
    if not 0 <= int(value) <= MAX_DOMAIN_ID:
        raise Ros2Error(f"domain_id: {value} is outside 0..{MAX_DOMAIN_ID}")
    return int(value)


_domains: dict[int, tuple[str, Domain | None]] = {}
_domains_lock = threading.Lock()


def _domain(domain_id: int, localhost: bool) -> Domain | None:
    """The process's Domain for ``domain_id`` with ``discovery_config`` (None: Cyclone's own
    defaults, as a ROS 2 node on the default range gets them).

    One configuration per domain and process, as rmw_cyclonedds has it: a second node asking
    for another one on the same domain is an error.
    """
    config = discovery_config(localhost=localhost)
    with _domains_lock:
        if domain_id in _domains:
            have, domain = _domains[domain_id]
            if have != config:
                raise Ros2Error(
                    f"domain {domain_id}: already open in this process with other discovery "
                    "settings"
                )
            return domain
        domain = Domain(domain_id, config) if config else None
        _domains[domain_id] = (config, domain)
        return domain


class Ros2Node:
    """One DDS participant on ROS 2 domain ``domain_id``; topics resolve under ``namespace``."""

    def __init__(self, domain_id: int | None = None, namespace: str = "", localhost: bool = False):
        self.domain_id = domain_id_from_env(domain_id)
        self.localhost = localhost
        if namespace:
            try:
                msgs.resolve_topic("x", namespace)
            except msgs.Ros2NameError as err:
                raise Ros2Error(str(err)) from None
        self.namespace = namespace
        self._domain = _domain(self.domain_id, localhost)
        self.participant = DomainParticipant(self.domain_id)
        self._topics: dict[str, Topic] = {}
        self._entities: list = []

    def dds_topic(self, topic: str) -> str:
        """The DDS name of a ROS 2 topic under this node's namespace."""
        try:
            return msgs.dds_topic_name(topic, self.namespace)
        except msgs.Ros2NameError as err:
            raise Ros2Error(str(err)) from None

    def _topic(self, topic: str, msg_type) -> Topic:
        name = self.dds_topic(topic)
        if name not in self._topics:
            self._topics[name] = Topic(self.participant, name, msg_type)
        elif self._topics[name].data_type is not msg_type:
            raise Ros2Error(f"topic: {topic} is already used with another message type")
        return self._topics[name]

    def publisher(self, topic: str, msg_type, qos=None) -> DataWriter:
        """A writer of ``msg_type`` on ``topic`` (ROS 2 default QoS unless given)."""
        w = DataWriter(self.participant, self._topic(topic, msg_type), qos or msgs.default_qos())
        self._entities.append(w)
        return w

    def subscription(
        self, topic: str, msg_type, qos=None, on_data: Callable[[DataReader], None] | None = None
    ) -> DataReader:
        """A reader of ``msg_type`` on ``topic``; ``on_data(reader)`` runs on DDS's thread."""
        listener = Listener(on_data_available=on_data) if on_data else None
        r = DataReader(
            self.participant,
            self._topic(topic, msg_type),
            qos=qos or msgs.default_qos(),
            listener=listener,
        )
        self._entities.append(r)
        return r

    def close(self) -> None:
        """Delete every reader, writer and topic, then the participant (idempotent).

        ``cyclonedds`` keeps each entity in a registry of its own, so dropping the
        Python reference deletes nothing; ``__del__`` is the binding's deletion path.
        """
        for entity in [*self._entities, *self._topics.values(), self.participant]:
            if entity is not None:
                entity.__del__()
        self._entities.clear()
        self._topics.clear()
        self.participant = None


def _planar(sample, kind: str):
    """(header, pose) of a PoseStamped or an Odometry sample."""
    if kind == "odom":
        return sample.header, sample.pose.pose
    return sample.header, sample.pose


def check_pose(
    sample, kind: str, frame_id: str, last: BodyPose | None, max_jump: float
) -> tuple[float, float, float, float, float, str]:
    """(x, y, z, yaw, stamp, problem) of a sample; ``problem`` is '' for a usable pose.

    ``kind``: "pose" (PoseStamped) or "odom" (Odometry). ``last``: the body's
    last good pose, for the jump check (m).
    """
    header, pose = _planar(sample, kind)
    p, q = pose.position, pose.orientation
    t = msgs.seconds(header.stamp)
    for name, v in (("x", p.x), ("y", p.y), ("z", p.z)):
        if not math.isfinite(v):
            return 0.0, 0.0, 0.0, 0.0, t, f"position.{name} is {v}"
    for name, v in (("x", q.x), ("y", q.y), ("z", q.z), ("w", q.w)):
        if not math.isfinite(v):
            return p.x, p.y, p.z, 0.0, t, f"orientation.{name} is {v}"
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if abs(norm - 1.0) > 0.1:
        return p.x, p.y, p.z, 0.0, t, f"orientation is not a rotation (|q| = {norm:.3g})"
    yaw = msgs.quaternion_yaw(q)
    if header.frame_id != frame_id:
        return p.x, p.y, p.z, yaw, t, f"frame_id {header.frame_id!r}, expected {frame_id!r}"
    if last is not None:
        jump = math.hypot(p.x - last.x, p.y - last.y)
        if jump > max_jump:
            return p.x, p.y, p.z, yaw, t, f"jumped {jump:.2f} m (max {max_jump:g} m)"
    return p.x, p.y, p.z, yaw, t, ""


class Ros2PoseSource(PoseSource):
    """Latest pose per body from ROS 2 topics; ``latest(name)`` never blocks.

    ``topics`` maps body names (``robot``, ``obstacle_0`` ...) to ROS 2 topics;
    ``kind`` is "pose" (geometry_msgs/PoseStamped) or "odom" (nav_msgs/Odometry),
    one for every topic or one per body (a dict). Poses must be in ``frame_id``;
    ``max_jump`` (m) bounds the distance from a body's last good pose.
    """

    def __init__(
        self,
        node: Ros2Node,
        topics: dict[str, str],
        kind: str | dict[str, str] = "pose",
        frame_id: str | dict[str, str] = WORLD_FRAME,
        max_jump: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
        world_frame: str = WORLD_FRAME,
    ):
        kinds = kind if isinstance(kind, dict) else dict.fromkeys(topics, kind)
        for body, k in kinds.items():
            if k not in ("pose", "odom"):
                raise Ros2Error(f"pose kind of {body}: {k!r}, expected 'pose' or 'odom'")
        frames = frame_id if isinstance(frame_id, dict) else dict.fromkeys(topics, frame_id)
        super().__init__("ros2:" + ",".join(f"{b}={t}" for b, t in topics.items()), clock)
        self.node, self.body_frames, self.max_jump = node, frames, max_jump
        self.world_frame = world_frame
        self.topics = dict(topics)
        self._good: dict[str, BodyPose] = {}
        self._reported: dict[str, str] = {}
        self._readers = []
        self.tf = TfBuffer(node) if any(f != world_frame for f in frames.values()) else None
        for body, topic in topics.items():
            msg_type = msgs.Odometry if kinds[body] == "odom" else msgs.PoseStamped
            self._readers.append(
                node.subscription(
                    topic,
                    msg_type,
                    msgs.sensor_qos(),
                    on_data=self._on_data(
                        body, msgs.resolve_topic(topic, node.namespace), kinds[body]
                    ),
                )
            )

    def _on_data(self, body: str, topic: str, kind: str):
        def handle(reader: DataReader) -> None:
            try:
                samples = reader.take(16)
            except Exception as err:  # a DDS error must not kill DDS's listener thread
                self._problem(body, topic, f"cannot take samples: {err}")
                return
            for sample in samples:
                self._accept(body, topic, kind, sample)

        return handle

    def _problem(self, body: str, topic: str, problem: str) -> None:
        self.errors += 1
        self.last_error = f"{topic}: {problem}"
        if self._reported.get(body) != problem:
            self._reported[body] = problem
            log.warning("ros2: %s (%s): %s; pose marked invalid", topic, body, problem)

    def _accept(self, body: str, topic: str, kind: str, sample) -> None:
        now = self.clock()
        if not getattr(sample.sample_info, "valid_data", True):
            return
        with self._lock:
            last = self._good.get(body)
        frame = self.body_frames[body]
        x, y, z, yaw, t, problem = check_pose(sample, kind, frame, None, self.max_jump)
        if not problem and frame != self.world_frame:  # into the world frame by /tf
            x, y, yaw, problem = self.tf.to_parent(self.world_frame, frame, x, y, yaw)
        if not problem and last is not None:
            jump = math.hypot(x - last.x, y - last.y)
            if jump > self.max_jump:
                problem = f"jumped {jump:.2f} m (max {self.max_jump:g} m)"
        pose = BodyPose(body, x, y, z, yaw, not problem, t, now)
        if problem:
            self._problem(body, topic, problem)
        elif body in self._reported:
            del self._reported[body]
            log.info("ros2: %s (%s): poses usable again", topic, body)
        if not problem:
            with self._lock:
                self._good[body] = pose
        self._store([pose])  # the latest pose, good or not: the runtime stops on a bad one

    def _release(self) -> None:
        self._readers.clear()  # the readers themselves go with the node


class TfBuffer:
    """The latest planar transform per (parent, child) from ``/tf`` and ``/tf_static``.

    One hop only: a pose in ``odom`` goes into ``world`` through a ``world`` -> ``odom``
    transform, as a localisation node (or ``sim-ros2``) publishes it; a chain is not followed.
    """

    def __init__(self, node: Ros2Node):
        self._lock = threading.Lock()
        self._latest: dict[tuple[str, str], tuple[float, float, float]] = {}
        node.subscription(TF_TOPIC, msgs.TFMessage, msgs.default_qos(100), self._on_data)
        node.subscription("/tf_static", msgs.TFMessage, msgs.tf_static_qos(), self._on_data)

    def _on_data(self, reader: DataReader) -> None:
        try:
            samples = reader.take(16)
        except Exception:  # a DDS error must not kill DDS's listener thread
            return
        for s in samples:
            if not getattr(s.sample_info, "valid_data", True):
                continue
            for tf in s.transforms:
                tr, q = tf.transform.translation, tf.transform.rotation
                vals = (tr.x, tr.y, q.x, q.y, q.z, q.w)
                if not all(math.isfinite(v) for v in vals):
                    continue
                with self._lock:
                    key = (tf.header.frame_id, tf.child_frame_id)
                    self._latest[key] = (tr.x, tr.y, msgs.quaternion_yaw(q))

    def to_parent(
        self, parent: str, child: str, x: float, y: float, yaw: float
    ) -> tuple[float, float, float, str]:
        """(x, y, yaw) of a pose in ``child`` expressed in ``parent``, and a problem or ''."""
        with self._lock:
            t = self._latest.get((parent, child))
        if t is None:
            return x, y, yaw, f"no transform {parent} -> {child} on /tf or /tf_static yet"
        tx, ty, tyaw = t
        c, s = math.cos(tyaw), math.sin(tyaw)
        return tx + c * x - s * y, ty + s * x + c * y, yaw + tyaw, ""


def pose_topics(
    n_obstacles: int,
    pose_topic: str = DEFAULT_POSE_TOPIC,
    obstacle_topics: Sequence[str] | None = None,
) -> dict[str, str]:
    """Body name -> topic: ``robot`` on ``pose_topic``, ``obstacle_j`` on the j-th topic.

    Fewer obstacle topics than obstacles is an error naming the count.
    """
    obstacle_topics = list(obstacle_topics or [])
    if not obstacle_topics:
        obstacle_topics = [default_obstacle_topic(j) for j in range(n_obstacles)]
    if len(obstacle_topics) != n_obstacles:
        raise Ros2Error(
            f"obstacles: {len(obstacle_topics)} topics given, the scenario has {n_obstacles} "
            "obstacles"
        )
    out = {ROBOT_BODY: pose_topic}
    out |= {f"{OBSTACLE_PREFIX}{j}": t for j, t in enumerate(obstacle_topics)}
    return out


class Ros2CommandSink:
    """Velocity commands on a ROS 2 topic: Twist, or TwistStamped in ``frame_id``.

    ``send(speed, turn_rate)`` publishes (m/s along body x, rad/s about z);
    ``stop()`` publishes a zero command ``repeat`` times and ends the sink:
    every later ``send`` is dropped (counted in ``dropped``), so the robot hears
    nothing after its stop.
    """

    def __init__(
        self,
        node: Ros2Node,
        topic: str = DEFAULT_CMD_TOPIC,
        stamped: bool = False,
        frame_id: str = "base_link",
        clock: Callable[[], float] = time.time,
    ):
        self.topic, self.stamped, self.frame_id, self.clock = topic, stamped, frame_id, clock
        msg_type = msgs.TwistStamped if stamped else msgs.Twist
        self.writer = node.publisher(topic, msg_type, msgs.default_qos())
        self.sent = 0
        self.dropped = 0
        self.stopped = False

    def _publish(self, speed: float, turn_rate: float) -> None:
        tw = msgs.twist(float(speed), float(turn_rate))
        if self.stamped:
            header = msgs.Header(stamp=msgs.stamp(self.clock()), frame_id=self.frame_id)
            self.writer.write(msgs.TwistStamped(header=header, twist=tw))
        else:
            self.writer.write(tw)
        self.sent += 1

    def matched(self) -> bool:
        """True once a subscriber of this topic and message type has matched the writer."""
        return bool(self.writer.get_matched_subscriptions())

    def send(self, speed: float, turn_rate: float) -> bool:
        """Publish one command; False (and nothing sent) once stopped or if not finite."""
        if self.stopped:
            self.dropped += 1
            return False
        if not (math.isfinite(speed) and math.isfinite(turn_rate)):
            log.warning(
                "ros2: %s: command (%r, %r) not finite; not sent", self.topic, speed, turn_rate
            )
            self.dropped += 1
            return False
        self._publish(speed, turn_rate)
        return True

    def stop(self, repeat: int = 3) -> None:
        """Publish a zero command ``repeat`` times, then stay silent."""
        if self.stopped:
            return
        for _ in range(repeat):
            self._publish(0.0, 0.0)
        self.stopped = True
