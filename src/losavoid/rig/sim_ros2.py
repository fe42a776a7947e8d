"""``losavoid sim-ros2``: the simulator acting as a ROS 2 robot, in real time.

``SimWorld`` steps one scenario's robot and obstacles with the engine's own
models (``losavoid.sim.models``: the exact unicycle step, the bounded
tracking errors drawn as the engine draws them, constant / schedule /
pursuit / intercept obstacles) and folds the engine's metrics
(``losavoid.sim.metrics``) over time; it has no controller; the commands come
from outside.

``SimRos2`` puts it on ROS 2 topics (defaults):

* subscribes ``/cmd_vel`` as ``geometry_msgs/Twist`` and as ``geometry_msgs/TwistStamped``
  (Jazzy's diff_drive_controller takes only the stamped one; the second type is read by a
  second participant, as a topic has one type per participant), ROS 2 default QoS: the
  latest command of either is held until a new one comes; a command older than
  ``cmd_timeout`` s stops the robot (as a base's watchdog does); DDS's invalid samples (a
  writer that went away) are skipped;
* publishes ``/robot/pose`` and ``/obstacle_j/pose`` (``geometry_msgs/PoseStamped``,
  frame ``world``, sensor-data QoS), ``/odom`` (``nav_msgs/Odometry`` in frame ``odom``,
  child ``base_link``, the twist actually driven) and ``/tf`` (``world`` -> ``odom``,
  identity: the odometry starts where the world does) at ``rate`` Hz;
* subscribes ``/losavoid/avoidance_active`` (``std_msgs/Bool``), which
  ``losavoid robot --ros2`` publishes: the avoidance metrics come from it (a
  controller that does not publish it gets none: those keys are null).

The scenario clock starts with the first non-zero command on ``cmd_vel``
(poses are published from the start, the world standing still while the
commands are zero: a runtime holding still before ARM), runs ``duration`` s of
scenario time in steps of the scenario's ``dt`` on the wall clock, and the
summary (the keys of ``losavoid run``) is written to ``DIR/summary.json``.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from losavoid.geometry import eta_from_los
from losavoid.io import atomic
from losavoid.robot import ros2_msgs as msgs
from losavoid.robot.ros2 import (
    ACTIVE_TOPIC,
    DEFAULT_CMD_TOPIC,
    DEFAULT_ODOM_TOPIC,
    DEFAULT_POSE_TOPIC,
    ROBOT_BODY,
    TF_TOPIC,
    Ros2Node,
    default_obstacle_topic,
)
from losavoid.robot.ros2_settings import ODOM_FRAME, WORLD_FRAME
from losavoid.scenario import Scenario
from losavoid.sim.stepped_world import SimWorld


class SimRos2:
    """``SimWorld`` on ROS 2 topics, stepped on the wall clock (module docstring)."""

    def __init__(
        self,
        scenario: Scenario,
        node: Ros2Node,
        rate: float = 50.0,
        cmd_topic: str = DEFAULT_CMD_TOPIC,
        pose_topic: str = DEFAULT_POSE_TOPIC,
        odom_topic: str = DEFAULT_ODOM_TOPIC,
        cmd_timeout: float = 0.5,
        seed: int = 0,
        clock: Callable[[], float] = time.monotonic,
        wall: Callable[[], float] = time.time,
    ):
        self.world = SimWorld(scenario, seed)
        self.node, self.rate, self.cmd_timeout = node, rate, cmd_timeout
        self.clock, self.wall = clock, wall
        self._lock = threading.Lock()
        self._cmd: tuple[float, float] | None = None
        self.started = False  # a non-zero command has come
        self._t_cmd = -math.inf
        self._active = False
        self.active_known = False
        self.commands = 0
        self.bad_commands = 0
        self.stamped_commands = 0
        sensor = msgs.sensor_qos()
        self.pose_writers = {ROBOT_BODY: node.publisher(pose_topic, msgs.PoseStamped, sensor)}
        for j in range(len(self.world.ox)):
            self.pose_writers[f"obstacle_{j}"] = node.publisher(
                default_obstacle_topic(j), msgs.PoseStamped, sensor
            )
        self.odom_writer = node.publisher(odom_topic, msgs.Odometry, sensor)
        self.tf_writer = node.publisher(TF_TOPIC, msgs.TFMessage, msgs.default_qos(100))
        node.subscription(cmd_topic, msgs.Twist, msgs.default_qos(), on_data=self._on_cmd)
        node.subscription(ACTIVE_TOPIC, msgs.Bool, msgs.default_qos(), on_data=self._on_active)
        # TwistStamped on the same topic: a topic has one type per participant
        self.stamped_node = Ros2Node(node.domain_id, node.namespace, node.localhost)
        self.stamped_node.subscription(
            cmd_topic, msgs.TwistStamped, msgs.default_qos(), on_data=self._on_cmd_stamped
        )

    def close(self) -> None:
        """Delete the second participant (the caller closes ``node``)."""
        self.stamped_node.close()

    def _on_cmd(self, reader) -> None:
        self._commands([s for s in reader.take(16) if _valid(s)], stamped=False)

    def _on_cmd_stamped(self, reader) -> None:
        self._commands([s.twist for s in reader.take(16) if _valid(s)], stamped=True)

    def _commands(self, samples, stamped: bool) -> None:
        for s in samples:
            v, w = s.linear.x, s.angular.z
            with self._lock:
                self.stamped_commands += stamped
                if math.isfinite(v) and math.isfinite(w):
                    self._cmd, self._t_cmd = (v, w), self.clock()
                    self.commands += 1
                    self.started = self.started or v != 0.0 or w != 0.0
                else:
                    self.bad_commands += 1

    def _on_active(self, reader) -> None:
        for s in reader.take(16):
            if not _valid(s):
                continue
            with self._lock:
                self._active, self.active_known = bool(s.data), True

    def command(self, now: float) -> tuple[float, float] | None:
        """The command to apply now: the latest, zero once it is ``cmd_timeout`` s old."""
        with self._lock:
            if self._cmd is None:
                return None
            return (0.0, 0.0) if now - self._t_cmd > self.cmd_timeout else self._cmd

    def log_scene(self, scene, cmd: tuple[float, float]) -> None:
        """One step of the world into a ``SceneLog`` (true geometry; the flag as last heard)."""
        w = self.world
        sep, near = w.separation()
        los = math.atan2(w.oy[near] - w.y, w.ox[near] - w.x) if len(w.ox) else 0.0
        with self._lock:
            active = self._active
        scene.log_step(
            w.t,
            (w.x, w.y, w.heading),
            np.column_stack([w.ox, w.oy]),
            sep,
            float(eta_from_los(w.heading, los)),
            active,
            cmd[0],
            cmd[1],
            nearest=near,
            los=los,
        )

    def publish(self) -> None:
        """The robot's and obstacles' poses, and the odometry, stamped with the wall clock."""
        w, stamp = self.world, self.wall()
        self.pose_writers[ROBOT_BODY].write(
            msgs.pose_stamped(w.x, w.y, w.heading, stamp, WORLD_FRAME)
        )
        for j in range(len(w.ox)):
            self.pose_writers[f"obstacle_{j}"].write(
                msgs.pose_stamped(float(w.ox[j]), float(w.oy[j]), 0.0, stamp, WORLD_FRAME)
            )
        odom = msgs.Odometry(
            header=msgs.Header(stamp=msgs.stamp(stamp), frame_id=ODOM_FRAME),
            child_frame_id="base_link",
        )
        odom.pose.pose = msgs.pose_stamped(w.x, w.y, w.heading, stamp, ODOM_FRAME).pose
        odom.twist.twist = msgs.twist(w.v_act, w.w_act)
        self.odom_writer.write(odom)
        tf = msgs.transform_stamped(WORLD_FRAME, ODOM_FRAME, 0.0, 0.0, 0.0, stamp)
        self.tf_writer.write(msgs.TFMessage(transforms=[tf]))

    def run(
        self,
        wait_timeout: float = 60.0,
        progress: Callable[[float], None] | None = None,
        stop: threading.Event | None = None,
        scene=None,
    ) -> dict:
        """Publish until the first non-zero command, then play the scenario; returns the summary.

        Raises ``TimeoutError`` when none comes within ``wait_timeout`` s. ``scene``: a
        ``losavoid.foxglove.scene.SceneLog`` that gets the world at every publish tick.
        """
        w = self.world
        period = 1.0 / self.rate
        stop = stop or threading.Event()
        start = self.clock()
        while not self.started:
            if self.clock() - start > wait_timeout:
                raise TimeoutError(f"no non-zero command on cmd_vel in {wait_timeout:g} s")
            if stop.is_set():
                raise KeyboardInterrupt
            self.publish()
            time.sleep(period)
        t0 = self.clock()
        next_pub = w.t  # publish ticks on the simulation clock: a loaded host that falls
        # behind wall time still publishes once per period of simulated time, never in bursts
        while not w.done and not stop.is_set():
            now = self.clock()
            cmd = self.command(now) or (0.0, 0.0)
            if w.t >= next_pub - 1e-9:
                self.publish()
                while next_pub <= w.t + 1e-9:  # one publish per tick, none owed when dt > period
                    next_pub += period
                if scene is not None:
                    self.log_scene(scene, cmd)
                if progress is not None:
                    progress(w.t)
            with self._lock:
                active = self._active
            w.step(cmd[0], cmd[1], active)
            wait = t0 + w.t - self.clock()  # the wall time the new state is due
            if wait > 0:
                time.sleep(wait)
        w.observe(self._active)
        self.publish()
        return self._summary()

    def _summary(self) -> dict:
        return self.world.summary(self.active_known) | {
            "commands_received": self.commands,
            "commands_rejected": self.bad_commands,
            "commands_stamped": self.stamped_commands,
        }

    def partial_summary(self) -> dict:
        """The summary of a run stopped early (Ctrl-C): metrics up to now, ``interrupted_at``."""
        return self._summary() | {"interrupted_at": self.world.t}


def _valid(sample) -> bool:
    """False for DDS's invalid samples (a disposed or unregistered instance: no data)."""
    info = getattr(sample, "sample_info", None)
    return info is None or bool(getattr(info, "valid_data", True))


def write_summary(summary: dict, out: Path) -> Path:
    """``out/summary.json``, written atomically."""
    return atomic.write_json(out / "summary.json", summary)
