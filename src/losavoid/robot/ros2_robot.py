"""``losavoid robot --ros2``: the robot runtime's loop with ROS 2 poses in and ``cmd_vel`` out.

The loop is ``losavoid.robot.runtime.Runtime``, unchanged: this module gives
it a pose source (``Ros2PoseSource``) and, in place of the firmware link, a
``Ros2CommandLink`` with the same methods (``arm``, ``cmd_vel``,
``heartbeat``, ``estop``, ``poll``):

* ``arm()`` first waits (``match_timeout`` s) for a subscriber of the command topic with the
  same message type to match: a robot that takes ``TwistStamped`` does not hear ``Twist``
  (Jazzy's diff_drive_controller), and a run would otherwise "complete" with the robot
  standing still; none -> ``NoSubscriberError`` and the run ends with an e-stop, naming the
  topic and the type;
* ``cmd_vel(v, omega, ttl)`` publishes a ``geometry_msgs/Twist`` (or
  ``TwistStamped``); refused before ``arm()``, as on the serial link;
* ``heartbeat()`` (before ARM: the robot holds still) publishes a zero Twist;
* ``estop()`` publishes a zero Twist three times and then nothing: the sink
  stays silent after it, whatever the loop does;
* ``poll()``: a ROS 2 velocity topic has no acknowledgement and no firmware
  state, so the link reports its own state as telemetry (ARMED after
  ``arm()``, ESTOP after ``estop()``, the last command as the set speeds).
  The safety checks that remain are the pose topics': a pose older than
  ``max_pose_age`` or an invalid one (NaN, wrong frame, a jump) e-stops.

While it runs it also publishes the supervisor's avoidance flag as
``std_msgs/Bool`` on ``/losavoid/avoidance_active`` (``sim-ros2`` computes
its avoidance metrics from it).
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

from losavoid.robot import protocol
from losavoid.robot import ros2_msgs as msgs
from losavoid.robot.ros2 import (
    ACTIVE_TOPIC,
    Ros2CommandSink,
    Ros2Node,
    Ros2PoseSource,
    pose_topics,
)
from losavoid.robot.ros2_settings import Ros2Settings
from losavoid.robot.runtime import RefusedError, Runtime, RuntimeConfig
from losavoid.scenario import Scenario


@dataclass
class _LinkState:
    """What the runtime reads of a link: its state ("open" while the participant lives)."""

    state: str = "open"


@dataclass
class _NoFrames:
    """Stands in for the serial receiver's rejection counters (a DDS topic has none)."""

    counts: dict = field(default_factory=dict)


class NoSubscriberError(RuntimeError):
    """No subscriber of the command topic (with our message type) matched before ARM."""


class Ros2CommandLink:
    """The runtime's command link over a ROS 2 velocity topic (module docstring)."""

    def __init__(
        self,
        sink: Ros2CommandSink,
        clock: Callable[[], float] = time.monotonic,
        match_timeout: float = 2.0,
    ):
        self.sink = sink
        self.clock = clock
        self.match_timeout = match_timeout
        self.t0 = clock()
        self.link = _LinkState()
        self.receiver = _NoFrames()
        self.armed = False
        self.estopped = False
        self.sent: Counter[str] = Counter()
        self.sender = protocol.Sender()  # numbers the commands as the serial link does
        self._set = (0.0, 0.0)

    def _next(self, kind: str) -> int:
        self.sent[kind] += 1
        seq = self.sender.seq
        self.sender.seq = (seq + 1) % protocol.SEQ_MOD
        return seq

    @property
    def last_seq(self) -> int:
        """The number of the last command (what firmware telemetry would report)."""
        return (self.sender.seq - 1) % protocol.SEQ_MOD

    def arm(self) -> int:
        """Allow motion commands from now on, once a subscriber matched (module docstring)."""
        if not self.armed:
            end = self.clock() + self.match_timeout
            while not self.sink.matched():
                if self.clock() >= end:
                    kind = "geometry_msgs/msg/" + ("TwistStamped" if self.sink.stamped else "Twist")
                    other = (
                        "Twist (drop --stamped)"
                        if self.sink.stamped
                        else "TwistStamped (--stamped)"
                    )
                    raise NoSubscriberError(
                        f"no subscriber of {self.sink.topic} ({kind}) matched in "
                        f"{self.match_timeout:g} s: is the robot's controller running on this "
                        f"domain, and does it take {other}?"
                    )
                time.sleep(0.02)
        self.armed = True
        return self._next("Arm")

    def cmd_vel(self, v: float, omega: float, ttl: float) -> int:
        """Publish (v m/s, omega rad/s); ``ttl`` is the base's own watchdog's business."""
        if not self.armed:
            self.sent["refused"] += 1
            raise RefusedError("CMD_VEL before ARM")
        if self.sink.send(v, omega):
            self._set = (v, omega)
        return self._next("CmdVel")

    def heartbeat(self) -> int:
        """Before ARM: a zero command, so the robot holds still."""
        self.sink.send(0.0, 0.0)
        return self._next("Heartbeat")

    def estop(self, repeat: int = 3) -> None:
        """Zero command ``repeat`` times, then silence."""
        self.armed = False
        self.estopped = True
        self._set = (0.0, 0.0)
        self.sink.stop(repeat)
        self.sent["Estop"] += repeat

    def poll(self) -> list[protocol.Frame]:
        """The link's own state as one telemetry frame (there is no firmware to ask)."""
        if self.estopped:
            state = protocol.State.ESTOP
        elif self.armed:
            state = protocol.State.ARMED
        else:
            state = protocol.State.DISARMED
        v, w = self._set
        mm = round(v * 1000.0)
        telem = protocol.Telem(
            ticks_left=0,
            ticks_right=0,
            speed_left_mm_s=mm,
            speed_right_mm_s=mm,
            v_set_mm_s=mm,
            omega_set_mrad_s=round(w * 1000.0),
            state=int(state),
            fault=int(protocol.Fault.NONE),
            last_seq=self.last_seq,
        )
        t_ms = int((self.clock() - self.t0) * 1000.0)
        return [protocol.Frame(message=telem, seq=self.last_seq, t_ms=t_ms, tagged=False)]


class ActiveFlagLog:
    """Wraps the runtime's log (or none): publishes ``active`` of every measurement as Bool."""

    def __init__(self, node: Ros2Node, inner=None):
        self.inner = inner
        self.writer = node.publisher(ACTIVE_TOPIC, msgs.Bool, msgs.default_qos())

    def measurement(self, t: float, m: dict, command=None) -> None:
        self.writer.write(msgs.Bool(data=bool(m.get("active", False))))
        if self.inner is not None:
            self.inner.measurement(t, m, command)

    def __getattr__(self, name: str):
        inner = self.__dict__.get("inner")
        if inner is not None:
            return getattr(inner, name)
        return lambda *args, **kwargs: None


def build_runtime(
    scenario: Scenario, config: RuntimeConfig, settings: Ros2Settings, log=None
) -> tuple[Runtime, Ros2Node, Ros2PoseSource]:
    """The runtime wired to ROS 2 (raises ``Ros2Error`` on a bad setting, before anything runs)."""
    topics = pose_topics(len(scenario.obstacles), settings.pose_topic, settings.obstacle_topics)
    node = Ros2Node(settings.domain_id, settings.namespace, settings.localhost)
    for t in [settings.cmd_topic, *topics.values()]:
        node.dds_topic(t)  # every name checked first
    kinds = dict.fromkeys(topics, "pose") | {"robot": settings.pose_kind}
    frames = dict.fromkeys(topics, settings.world_frame) | {"robot": settings.robot_frame}
    poses = Ros2PoseSource(
        node, topics, kinds, frames, settings.max_jump, world_frame=settings.world_frame
    )
    sink = Ros2CommandSink(node, settings.cmd_topic, stamped=settings.stamped)
    runtime = Runtime(scenario, poses, Ros2CommandLink(sink), config, log=ActiveFlagLog(node, log))
    return runtime, node, poses
