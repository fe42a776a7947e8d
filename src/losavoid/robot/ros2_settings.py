"""What ``losavoid robot --ros2 URL`` talks to on ROS 2, from one ``ros2://`` URL.

::

    ros2://[localhost][/NAMESPACE][?domain=N&cmd=TOPIC&pose=TOPIC&obstacles=T0,T1
                                   &kind=pose|odom&stamped=0|1&frame=FRAME_ID]

* host: empty (``ros2://``, ``ros2:///robot_0``): DDS's default discovery, on every
  interface; ``localhost``: loopback only, nothing leaves the machine (also forced by
  ``LOSAVOID_ROS2_LOCALHOST=1``). Any other host is refused: DDS finds its peers itself.
* path: the namespace of relative topics (``/robot_0``), empty for none.
* ``domain``: the DDS domain id, 0-232 (default: ``ROS_DOMAIN_ID`` or 0).
* ``cmd``: the velocity command topic (``/cmd_vel``); ``stamped=1``: ``TwistStamped``
  instead of ``Twist`` (Jazzy's diff_drive_controller takes only the stamped one).
* ``pose``: the robot's pose topic (``/robot/pose``); ``kind``: its type, ``pose``
  (``PoseStamped``) or ``odom`` (``Odometry``); ``frame``: its poses' ``frame_id`` (default
  ``world``, ``odom`` with ``kind=odom``).
* ``obstacles``: obstacle j's ``PoseStamped`` topic, comma-separated, one per obstacle
  (default ``/obstacle_j/pose``).

This module parses and registers the scheme only (kind ``ros2`` of ``losavoid.io.urls``);
it imports no DDS, so ``losavoid schemes`` lists it without loading Cyclone DDS.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from losavoid.io import urls

WORLD_FRAME = "world"
ODOM_FRAME = "odom"  # REP 105: the odometry frame; diff_drive_controller's and TurtleBot's
MAX_DOMAIN_ID = 232  # the largest DDS domain id a ROS 2 node can use
OPTIONS = ("domain", "cmd", "pose", "obstacles", "kind", "stamped", "frame")


class Ros2UrlError(ValueError):
    """A ``ros2://`` URL that cannot be used; the message is one line naming the part."""


@dataclass(frozen=True)
class Ros2Settings:
    """Topics and domain of ``robot --ros2`` (defaults: the ones ``sim-ros2`` uses)."""

    cmd_topic: str = "/cmd_vel"
    pose_topic: str = "/robot/pose"
    obstacle_topics: Sequence[str] = ()
    pose_kind: str = "pose"  # the robot's topic: "pose" (PoseStamped) or "odom" (Odometry)
    stamped: bool = False  # TwistStamped instead of Twist
    frame_id: str | None = None  # the robot's poses' frame; None: world, odom for Odometry
    world_frame: str = WORLD_FRAME  # the obstacles' frame, where the scenario is laid out
    max_jump: float = 1.0  # m
    domain_id: int | None = None
    namespace: str = ""
    localhost: bool = False  # bind loopback only (ros2.Ros2Node)

    @property
    def robot_frame(self) -> str:
        if self.frame_id is not None:
            return self.frame_id
        return ODOM_FRAME if self.pose_kind == "odom" else self.world_frame


def _flag(name: str, text: str) -> bool:
    low = text.strip().lower()
    if low in ("1", "true", "yes", "on"):
        return True
    if low in ("0", "false", "no", "off"):
        return False
    raise Ros2UrlError(f"ros2: {name}={text!r} (expected 1 or 0)")


def settings_from_url(u: urls.RobotURL) -> Ros2Settings:
    """The :class:`Ros2Settings` a ``ros2://`` URL names (bad parts: :class:`Ros2UrlError`)."""
    urls.unknown_options(u, OPTIONS, Ros2UrlError)
    if u.port is not None or u.host not in ("", "localhost"):
        raise Ros2UrlError(
            f"ros2: host {u.netloc!r}: give ros2://localhost/... (loopback only) or "
            "ros2:///... (DDS's default discovery); DDS finds its peers itself"
        )
    opts = u.options
    domain = None
    if "domain" in opts:
        text = opts["domain"]
        if not text.isdigit() or int(text) > MAX_DOMAIN_ID:
            raise Ros2UrlError(f"ros2: domain={text!r} (a whole number in 0-{MAX_DOMAIN_ID})")
        domain = int(text)
    kind = opts.get("kind", "pose")
    if kind not in ("pose", "odom"):
        raise Ros2UrlError(f"ros2: kind={kind!r} (expected pose or odom)")
    frame = opts.get("frame")
    if frame is not None and (
        not frame or frame.startswith("/") or any(c.isspace() for c in frame)
    ):
        raise Ros2UrlError(f"ros2: frame={frame!r} is not a frame id (no leading slash, no spaces)")
    obstacles = opts.get("obstacles")
    topics = () if obstacles is None else tuple(t.strip() for t in obstacles.split(","))
    if any(not t for t in topics):
        raise Ros2UrlError(f"ros2: obstacles={obstacles!r} has an empty topic")
    namespace = u.path.rstrip("/")
    return Ros2Settings(
        cmd_topic=opts.get("cmd", "/cmd_vel"),
        pose_topic=opts.get("pose", "/robot/pose"),
        obstacle_topics=topics,
        pose_kind=kind,
        stamped=_flag("stamped", opts["stamped"]) if "stamped" in opts else False,
        frame_id=frame,
        domain_id=domain,
        namespace=namespace,
        localhost=u.host == "localhost",
    )


urls.set_error("ros2", Ros2UrlError)
urls.register_scheme(
    "ros2",
    "ros2",
    settings_from_url,
    example="ros2://localhost/NS?domain=N",
    help="ROS 2 topics as pose source and command sink (Cyclone DDS); localhost: loopback "
    "only, ros2:///NS: default discovery; options domain, cmd, pose, obstacles, kind "
    "(pose|odom), stamped, frame",
)
