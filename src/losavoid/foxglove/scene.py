"""Foxglove channels for one scenario: a 3D scene, transforms and plots, to MCAP and/or live.

``SceneLog`` declares every channel when it is created (a bad MCAP path or a
port in use fails there, before anything runs) and logs one step at a time:

=====================  ========================  ==========================================
topic                  schema                    content
=====================  ========================  ==========================================
``/scene/robot``       foxglove.SceneUpdate      robot footprint (box) and heading arrow
``/scene/obstacles``   foxglove.SceneUpdate      obstacle discs (radius) and safety rings
``/scene/path``        foxglove.SceneUpdate      the reference path (re-sent every
                                                 ``static_period`` s for late viewers)
``/scene/detection``   foxglove.SceneUpdate      detection circle of radius R on the robot
``/scene/los``         foxglove.SceneUpdate      line-of-sight ray robot -> nearest obstacle
``/tf``                foxglove.FrameTransforms  ``world`` -> ``robot``, ``obstacle_j``
``/robot/pose``        foxglove.PoseInFrame      robot pose in ``world``
``/losavoid/state``    JSON (schema given)       t, d, eta, lambda, active, commands, pose
``/scene/fault``       foxglove.SceneUpdate      a red cross and the reason where a fault or
                                                 an e-stop happened (only once one did)
=====================  ========================  ==========================================

Conventions: frame ``world`` is the scenario's plane (x east, y north, metres,
z up); headings and angles in radians, CCW positive from +x. Message log
times are ``time_origin_ns + t`` (t in seconds from the scenario's start).

An MCAP file is written to a temporary name beside the target and renamed
into place by ``close()``, so a reader never sees half a file under the
final name. ``log_json`` adds extra JSON channels (created on first use; the
robot runtime logs its link state and raw measurements that way).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import foxglove
import numpy as np
from foxglove.channels import (
    FrameTransformsChannel,
    PoseInFrameChannel,
    SceneUpdateChannel,
)
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from losavoid.io import atomic
from losavoid.paths import path_polyline
from losavoid.scenario import Scenario

WORLD = "world"
ROBOT_FRAME = "robot"
TOPIC_ROBOT = "/scene/robot"
TOPIC_OBSTACLES = "/scene/obstacles"
TOPIC_PATH = "/scene/path"
TOPIC_DETECTION = "/scene/detection"
TOPIC_LOS = "/scene/los"
TOPIC_TF = "/tf"
TOPIC_POSE = "/robot/pose"
TOPIC_STATE = "/losavoid/state"
TOPIC_FAULT = "/scene/fault"  # made on the first fault only (log_fault)
SCENE_TOPICS = (TOPIC_ROBOT, TOPIC_OBSTACLES, TOPIC_PATH, TOPIC_DETECTION, TOPIC_LOS)
TOPICS = (*SCENE_TOPICS, TOPIC_TF, TOPIC_POSE, TOPIC_STATE)

# robot footprint drawn as a box (m): a small differential-drive base
FOOTPRINT_LENGTH = 0.30
FOOTPRINT_WIDTH = 0.22
_N_CIRCLE = 72  # segments of a drawn circle

STATE_SCHEMA: dict[str, Any] = {
    "type": "object",
    "title": "losavoid.State",
    "description": "One control step. SI units: m, s, rad, m/s, rad/s; angles CCW positive.",
    "properties": {
        "t": {"type": "number", "description": "time from the scenario's start, s"},
        "x": {"type": "number", "description": "robot x in world, m"},
        "y": {"type": "number", "description": "robot y in world, m"},
        "heading": {"type": "number", "description": "robot heading psi_r, rad"},
        "d": {"type": "number", "description": "distance to the nearest obstacle's surface, m"},
        "eta": {"type": "number", "description": "eta = wrap(psi_r - (lambda - pi/2)), rad"},
        "lambda": {"type": "number", "description": "line-of-sight angle, rad"},
        "active": {"type": "boolean", "description": "collision avoidance engaged"},
        "active_level": {"type": "number", "description": "active as 0/1 for plots"},
        "cmd_speed": {"type": "number", "description": "commanded speed, m/s"},
        "cmd_turn_rate": {"type": "number", "description": "commanded turn rate, rad/s"},
        "nearest": {"type": "integer", "description": "index of the nearest obstacle"},
    },
}


class SceneLogError(RuntimeError):
    """A sink could not be opened (MCAP path, WebSocket port)."""


def _color(r: float, g: float, b: float, a: float = 1.0) -> Color:
    return Color(r=r, g=g, b=b, a=a)


GREY = _color(0.55, 0.55, 0.55, 0.8)
BLUE = _color(0.15, 0.45, 0.9)
RED = _color(0.9, 0.15, 0.15)
ORANGE = _color(1.0, 0.55, 0.0, 0.9)
GREEN = _color(0.1, 0.7, 0.3, 0.9)
DARK = _color(0.2, 0.2, 0.2, 0.9)


def _yaw(heading: float) -> Quaternion:
    """Rotation about +z by ``heading`` rad."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * heading), w=math.cos(0.5 * heading))


def _pose(x: float, y: float, heading: float = 0.0, z: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=_yaw(heading))


def _circle(cx: float, cy: float, r: float, color: Color, thickness: float = 0.02) -> LinePrimitive:
    a = np.linspace(0.0, 2.0 * np.pi, _N_CIRCLE + 1)
    pts = [
        Point3(x=float(cx + r * c), y=float(cy + r * s), z=0.01)
        for c, s in zip(np.cos(a), np.sin(a), strict=True)
    ]
    return LinePrimitive(
        type=LinePrimitiveLineType.LineStrip,
        pose=_pose(0.0, 0.0),
        thickness=thickness,
        points=pts,
        color=color,
    )


def scenario_path_points(scenario: Scenario) -> np.ndarray:
    """Points (N, 2, m) that draw the scenario's path (a line runs as far as the robot can go)."""
    from losavoid.scenario_records import path_params

    params = path_params(scenario)
    if scenario.path.kind == "waypoints":
        pts = np.asarray(scenario.path.points, float)
        return path_polyline(params, pts[:, 0], pts[:, 1])
    reach = scenario.robot.speed_limits[1] * scenario.duration
    extent = max(reach, 1.0) * 1.1 + float(params.s0)
    empty = np.zeros(0)
    return path_polyline(params, empty, empty, extent=extent)


class SceneLog:
    """Foxglove channels of one scenario, logged to an MCAP file and/or a live WebSocket server.

    ``mcap_path``: file to write (parents created; written atomically on ``close``).
    ``live_port``: serve the Foxglove WebSocket protocol on ``live_host:live_port`` (0 picks a
    free port: read ``port`` after). ``time_origin_ns``: epoch ns of t = 0 (default: now).
    ``static_period``: s of scenario time between re-sends of the path.
    ``json_topics``: extra JSON channels declared now, as topic names or as a mapping of topic
    to its JSON schema (None: schemaless); ``log_json`` makes others on first use.
    Use as a context manager or call ``close()``.
    """

    def __init__(
        self,
        scenario: Scenario,
        mcap_path: str | os.PathLike | None = None,
        live_port: int | None = None,
        *,
        live_host: str = "127.0.0.1",
        time_origin_ns: int | None = None,
        static_period: float = 1.0,
        json_topics: Sequence[str] | Mapping[str, dict | None] = (),
    ):
        if mcap_path is None and live_port is None:
            raise SceneLogError("SceneLog: give mcap_path, live_port or both")
        self.scenario = scenario
        self.origin_ns = time.time_ns() if time_origin_ns is None else int(time_origin_ns)
        self.static_period = float(static_period)
        self.counts: dict[str, int] = {}
        self._context = foxglove.Context()
        self._closed = False
        self._writer = None
        self._server = None
        self._relay = None
        self._fault = None  # /scene/fault, made on the first fault
        self._mcap_final: Path | None = None
        self._mcap_tmp: Path | None = None
        self._next_static = -math.inf
        self._radii = [float(o.radius) for o in scenario.obstacles]
        self._path = scenario_path_points(scenario)

        ctx = self._context
        self._scene = {topic: SceneUpdateChannel(topic, context=ctx) for topic in SCENE_TOPICS}
        self._tf = FrameTransformsChannel(TOPIC_TF, context=ctx)
        self._pose_channel = PoseInFrameChannel(TOPIC_POSE, context=ctx)
        self._state = foxglove.Channel(TOPIC_STATE, schema=STATE_SCHEMA, context=ctx)
        self._json: dict[str, foxglove.Channel] = {}
        self._images: dict = {}  # topic -> CompressedImageChannel, made on first use
        schemas = json_topics if isinstance(json_topics, Mapping) else dict.fromkeys(json_topics)
        for topic, schema in schemas.items():
            self._json_channel(topic, schema)
        try:
            if mcap_path is not None:
                final = Path(mcap_path)
                final.parent.mkdir(parents=True, exist_ok=True)
                tmp = atomic.part_name(final)
                self._writer = foxglove.open_mcap(tmp, allow_overwrite=True, context=ctx)
                self._mcap_final, self._mcap_tmp = final, tmp
            if live_port is not None:
                # the SDK's server on a loopback port of its own; the public port is the relay
                # that also takes the foxglove.websocket.v1 subprotocol (losavoid.foxglove.ws_relay)
                from losavoid.foxglove.ws_relay import RelayError, SubprotocolRelay

                try:
                    self._server = foxglove.start_server(
                        name=f"losavoid {scenario.name}", host="127.0.0.1", port=0, context=ctx
                    )
                    self._relay = SubprotocolRelay(live_host, int(live_port), self._server.port)
                except (Exception, RelayError) as err:
                    raise SceneLogError(
                        f"live_port: cannot serve on {live_host}:{live_port} ({err})"
                    ) from err
        except BaseException:
            self._abort()
            raise

    # --- sinks ---
    @property
    def port(self) -> int | None:
        """The live server's TCP port (None without a live server)."""
        return None if self._relay is None else self._relay.port

    @property
    def mcap_path(self) -> Path | None:
        """The MCAP file's final name (None without one)."""
        return self._mcap_final

    def _abort(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        if self._mcap_tmp is not None:
            self._mcap_tmp.unlink(missing_ok=True)
        self._stop_live()
        self._closed = True

    def flush(self) -> None:
        """Push what is logged so far into the (temporary) MCAP file: a killed process leaves it."""
        if self._writer is not None:
            self._writer.flush()

    def close(self) -> Path | None:
        """Finish the MCAP file (rename into place) and stop the server; returns the MCAP path."""
        if self._closed:
            return self._mcap_final
        self._closed = True
        if self._writer is not None:
            self._writer.close()
            self._writer = None
            atomic.commit(self._mcap_tmp, self._mcap_final)
        self._stop_live()
        return self._mcap_final

    def _stop_live(self) -> None:
        if self._relay is not None:
            self._relay.stop()
            self._relay = None
        if self._server is not None:
            self._server.stop()
            self._server = None

    def __enter__(self) -> SceneLog:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    # --- logging ---
    def _stamp(self, t: float) -> tuple[int, Timestamp]:
        ns = self.origin_ns + round(float(t) * 1e9)
        return ns, Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)

    def _count(self, topic: str) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def _json_channel(self, topic: str, schema: dict | None = None) -> foxglove.Channel:
        if not topic.startswith("/") or topic in TOPICS:
            raise ValueError(f"topic: {topic!r} must start with '/' and not be one of {TOPICS}")
        ch = self._json.get(topic)
        if ch is None:
            if schema is None:
                ch = foxglove.Channel(topic, message_encoding="json", context=self._context)
            else:
                ch = foxglove.Channel(topic, schema=schema, context=self._context)
            self._json[topic] = ch
        return ch

    def log_json(self, topic: str, t: float, payload: Mapping[str, Any]) -> None:
        """Log a JSON object on ``topic`` at scenario time ``t`` (s); the channel is made once,
        with a JSON schema taken from this first payload's fields if none was declared."""
        ch = self._json.get(topic) or self._json_channel(topic, json_schema_of(topic, payload))
        ns, _ = self._stamp(t)
        ch.log(dict(payload), log_time=ns)
        self._count(topic)

    def log_fault(self, t: float, x: float, y: float, text: str) -> None:
        """Mark a fault (an e-stop, a firmware fault) at (x, y) m in ``world`` at time ``t``:
        a red cross and its text on ``/scene/fault`` (the channel is made on the first)."""
        if self._fault is None:
            self._fault = SceneUpdateChannel(TOPIC_FAULT, context=self._context)
        ns, stamp = self._stamp(t)
        red = _color(0.9, 0.05, 0.05)
        arm = 0.25
        cross = LinePrimitive(
            type=LinePrimitiveLineType.LineList,
            pose=_pose(0.0, 0.0),
            thickness=0.05,
            scale_invariant=False,
            points=[
                Point3(x=x - arm, y=y - arm, z=0.05),
                Point3(x=x + arm, y=y + arm, z=0.05),
                Point3(x=x - arm, y=y + arm, z=0.05),
                Point3(x=x + arm, y=y - arm, z=0.05),
            ],
            color=red,
        )
        label = TextPrimitive(
            pose=_pose(x, y + 0.4, z=0.3),
            billboard=True,
            font_size=14.0,
            scale_invariant=True,
            color=red,
            text=text,
        )
        entity = SceneEntity(
            timestamp=stamp,
            frame_id=WORLD,
            id=f"fault-{self.counts.get(TOPIC_FAULT, 0)}",
            lines=[cross],
            texts=[label],
        )
        self._fault.log(SceneUpdate(entities=[entity]), log_time=ns)
        self._count(TOPIC_FAULT)

    def log_image(self, topic: str, t: float, data: bytes, fmt: str = "jpeg") -> None:
        """Log a compressed image (``fmt``: jpeg or png bytes) on ``topic`` at time ``t`` (s)."""
        from foxglove.channels import CompressedImageChannel
        from foxglove.messages import CompressedImage

        if not topic.startswith("/") or topic in TOPICS:
            raise ValueError(f"topic: {topic!r} must start with '/' and not be one of {TOPICS}")
        ch = self._images.get(topic)
        if ch is None:
            ch = self._images[topic] = CompressedImageChannel(topic, context=self._context)
        ns, stamp = self._stamp(t)
        ch.log(CompressedImage(timestamp=stamp, frame_id="camera", data=data, format=fmt),
               log_time=ns)  # fmt: skip
        self._count(topic)

    def _update(self, topic: str, ns: int, entities: list[SceneEntity]) -> None:
        self._scene[topic].log(SceneUpdate(entities=entities), log_time=ns)
        self._count(topic)

    def log_step(
        self,
        t: float,
        robot_pose: Sequence[float],
        obstacle_xy: Sequence[Sequence[float]] | np.ndarray,
        d: float,
        eta: float,
        active: bool,
        cmd_speed: float,
        cmd_turn_rate: float,
        *,
        nearest: int = 0,
        los: float | None = None,
    ) -> None:
        """Log one step: robot pose ``(x, y, heading)`` (m, rad), obstacle centres (M, 2) in m,
        distance ``d`` to the nearest obstacle's surface (m), ``eta`` (rad), avoidance ``active``,
        the commanded speed (m/s) and turn rate (rad/s, CCW positive), the nearest obstacle's
        index and the line-of-sight angle ``los`` (rad; computed from the poses when None).
        """
        if self._closed:
            raise RuntimeError("SceneLog is closed")
        x, y, heading = (float(v) for v in robot_pose)
        obs = np.asarray(obstacle_xy, dtype=float).reshape(-1, 2)
        ns, stamp = self._stamp(t)
        sc = self.scenario
        j = min(max(int(nearest), 0), len(obs) - 1) if len(obs) else 0
        if los is None and len(obs):
            los = math.atan2(obs[j, 1] - y, obs[j, 0] - x)

        robot = SceneEntity(
            timestamp=stamp,
            frame_id=WORLD,
            id="robot",
            cubes=[
                CubePrimitive(
                    pose=_pose(x, y, heading, 0.05),
                    size=Vector3(x=FOOTPRINT_LENGTH, y=FOOTPRINT_WIDTH, z=0.1),
                    color=RED if active else BLUE,
                )
            ],
            arrows=[
                ArrowPrimitive(
                    pose=_pose(x, y, heading, 0.12),
                    shaft_length=0.3,
                    shaft_diameter=0.03,
                    head_length=0.1,
                    head_diameter=0.08,
                    color=DARK,
                )
            ],
        )
        self._update(TOPIC_ROBOT, ns, [robot])

        obstacles = []
        for k, (ox, oy) in enumerate(obs):
            r = self._radii[k] if k < len(self._radii) else 0.0
            drawn = max(r, 0.05)
            obstacles.append(
                SceneEntity(
                    timestamp=stamp,
                    frame_id=WORLD,
                    id=f"obstacle_{k}",
                    cylinders=[
                        CylinderPrimitive(
                            pose=_pose(float(ox), float(oy), 0.0, 0.1),
                            size=Vector3(x=2 * drawn, y=2 * drawn, z=0.2),
                            bottom_scale=1.0,
                            top_scale=1.0,
                            color=DARK,
                        )
                    ],
                    lines=[_circle(float(ox), float(oy), r + sc.safety_distance, RED, 0.015)],
                )
            )
        self._update(TOPIC_OBSTACLES, ns, obstacles)

        if t >= self._next_static:
            self._next_static = t + self.static_period
            pts = [Point3(x=float(px), y=float(py), z=0.0) for px, py in self._path]
            lines = (
                [LinePrimitive(pose=_pose(0.0, 0.0), thickness=0.02, points=pts, color=GREY)]
                if len(pts) >= 2
                else []
            )
            self._update(
                TOPIC_PATH,
                ns,
                [SceneEntity(timestamp=stamp, frame_id=WORLD, id="path", lines=lines)],
            )

        radius = sc.avoidance.detection_radius
        detection = SceneEntity(
            timestamp=stamp,
            frame_id=WORLD,
            id="detection",
            lines=[_circle(x, y, radius, ORANGE if active else GREEN)],
        )
        self._update(TOPIC_DETECTION, ns, [detection])

        rays = []
        if len(obs):
            end = Point3(x=float(obs[j, 0]), y=float(obs[j, 1]), z=0.05)
            rays.append(
                LinePrimitive(
                    pose=_pose(0.0, 0.0),
                    thickness=0.03 if active else 0.015,
                    points=[Point3(x=x, y=y, z=0.05), end],
                    color=RED if active else GREY,
                )
            )
        self._update(
            TOPIC_LOS, ns, [SceneEntity(timestamp=stamp, frame_id=WORLD, id="los", lines=rays)]
        )

        transforms = [
            FrameTransform(
                timestamp=stamp,
                parent_frame_id=WORLD,
                child_frame_id=ROBOT_FRAME,
                translation=Vector3(x=x, y=y, z=0.0),
                rotation=_yaw(heading),
            )
        ]
        transforms += [
            FrameTransform(
                timestamp=stamp,
                parent_frame_id=WORLD,
                child_frame_id=f"obstacle_{k}",
                translation=Vector3(x=float(ox), y=float(oy), z=0.0),
                rotation=_yaw(0.0),
            )
            for k, (ox, oy) in enumerate(obs)
        ]
        self._tf.log(FrameTransforms(transforms=transforms), log_time=ns)
        self._count(TOPIC_TF)

        self._pose_channel.log(
            PoseInFrame(timestamp=stamp, frame_id=WORLD, pose=_pose(x, y, heading)), log_time=ns
        )
        self._count(TOPIC_POSE)

        state = {
            "t": float(t),
            "x": x,
            "y": y,
            "heading": heading,
            "d": _finite(d),
            "eta": _finite(eta),
            "lambda": _finite(los),
            "active": bool(active),
            "active_level": 1.0 if active else 0.0,
            "cmd_speed": _finite(cmd_speed),
            "cmd_turn_rate": _finite(cmd_turn_rate),
            "nearest": j,
        }
        self._state.log(state, log_time=ns)
        self._count(TOPIC_STATE)


_JSON_TYPES = ((bool, "boolean"), (int, "integer"), (float, "number"), (str, "string"))


def json_schema_of(topic: str, payload: Mapping[str, Any]) -> dict:
    """A JSON schema naming ``payload``'s fields and their types (a channel never goes out
    schemaless: Foxglove then cannot plot or decode it by field)."""
    props: dict[str, Any] = {}
    for key, value in payload.items():
        kind = next((name for t, name in _JSON_TYPES if isinstance(value, t)), None)
        if isinstance(value, Mapping):
            kind = "object"
        elif isinstance(value, list | tuple):
            kind = "array"
        props[key] = {"type": kind} if kind else {}
    return {"title": "losavoid" + topic.replace("/", "."), "type": "object", "properties": props}


def _finite(v: float | None) -> float | None:
    """JSON has no NaN: non-finite numbers are logged as null."""
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None
