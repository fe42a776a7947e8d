"""The runtime's MCAP log: written with foxglove-sdk, read back with the ``mcap`` package.

Channels are declared, with their JSON schemas, when the log opens (a typo in
a topic fails there, not mid-run). Every record carries ``t``: seconds on the
runtime's clock (``time.monotonic()`` less the run's start), and its MCAP log
time is the wall-clock instant of that ``t``. Topics:

=====================  ==============================================================
``/losavoid/pose``     every motion-capture body: name, x, y (m), yaw (rad), valid,
                       capture_t (s, the capture system's clock)
``/losavoid/measurement``  what the law saw: bearing, range (m, to the surface), d (m,
                       centre to centre), lambda, eta (rad), active, scenario time ts (s)
``/losavoid/command``  speed (m/s), turn_rate (rad/s), ttl (s), seq, latency (s, pose
                       receipt to send)
``/losavoid/telem``    firmware telemetry (``protocol.Telem`` in SI units and names)
``/losavoid/loop``     period (s) of each control tick and whether it overran
``/losavoid/event``    arm, estop, fault, stale pose, start, end (kind and detail)
``/scene``             ``foxglove.SceneUpdate``: robot (arrow), obstacles (spheres),
                       detection and safety circles, the path and the robot's track,
                       frame ``world``; Foxglove's 3D panel draws it
=====================  ==============================================================

The scenario is stored as metadata ``scenario`` (its JSON), so a log replays
on its own. The file is written as ``NAME.partial`` and renamed when closed;
it is flushed every ``flush_interval`` s so a killed runtime leaves a
readable prefix (``read_log`` reads a truncated file up to its last record).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

TOPICS = (
    "/losavoid/pose",
    "/losavoid/measurement",
    "/losavoid/command",
    "/losavoid/telem",
    "/losavoid/loop",
    "/losavoid/event",
)
SCENE_TOPIC = "/scene"
SCENE_PERIOD = 0.1  # s between scene updates (the 3D view); data topics log every record
_NUM = {"type": "number"}


def _schema(title: str, props: dict) -> dict:
    return {"title": title, "type": "object", "properties": {"t": _NUM, **props}}


SCHEMAS = {
    "/losavoid/pose": _schema(
        "losavoid.Poses",
        {
            "bodies": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {
                        "name": {"type": "string"},
                        "x": _NUM,
                        "y": _NUM,
                        "yaw": _NUM,
                        "valid": {"type": "boolean"},
                        "capture_t": _NUM,
                    },
                },
            }
        },
    ),
    "/losavoid/measurement": _schema(
        "losavoid.Measurement",
        {k: _NUM for k in ("ts", "bearing", "range", "d", "lambda", "eta", "x", "y", "heading")}
        | {"active": {"type": "boolean"}, "ox": _NUM, "oy": _NUM},
    ),
    "/losavoid/command": _schema(
        "losavoid.Command",
        {k: _NUM for k in ("ts", "speed", "turn_rate", "ttl", "seq", "latency")},
    ),
    "/losavoid/telem": _schema(
        "losavoid.Telem",
        {
            k: _NUM
            for k in (
                "speed_left",
                "speed_right",
                "v_set",
                "omega_set",
                "ticks_left",
                "ticks_right",
                "last_seq",
            )
        }
        | {"state": {"type": "string"}, "fault": {"type": "string"}, "rejected": {"type": "object"}},
    ),
    "/losavoid/loop": _schema("losavoid.Loop", {"period": _NUM, "overrun": {"type": "boolean"}}),
    "/losavoid/event": _schema(
        "losavoid.Event", {"kind": {"type": "string"}, "detail": {"type": "string"}}
    ),
}


def _finite(x: float) -> float | None:
    """JSON has no inf/nan: None stands for 'nothing seen'."""
    return float(x) if math.isfinite(x) else None


class LogWriter:
    """Writes a run's MCAP log (module docstring); ``close()`` finishes and renames it."""

    def __init__(
        self, path: str | Path, scenario=None, supervisor=None, flush_interval: float = 1.0
    ):
        import foxglove
        from foxglove.channels import SceneUpdateChannel

        self.path = Path(path)
        self.partial = self.path.with_name(self.path.name + ".partial")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.ctx = foxglove.Context()
        self.writer = foxglove.open_mcap(self.partial, allow_overwrite=True, context=self.ctx)
        self.channels = {
            topic: foxglove.Channel(topic, schema=SCHEMAS[topic], context=self.ctx)
            for topic in TOPICS
        }
        self.scene = SceneUpdateChannel(SCENE_TOPIC, context=self.ctx)
        self.wall0 = time.time()
        self.flush_interval = flush_interval
        self._last_flush = 0.0
        self._last_scene = -math.inf
        self._track: list[tuple[float, float]] = []
        self.scenario = scenario
        self._static: list = []
        if scenario is not None:
            self.writer.write_metadata("scenario", {"json": scenario.model_dump_json()})
        if supervisor is not None:
            self._static = _static_entities(supervisor)
        self.closed = False

    def _ns(self, t: float) -> int:
        return int((self.wall0 + t) * 1e9)

    def write(self, topic: str, t: float, record: dict) -> None:
        """Log ``record`` (a JSON object; ``t`` is added) on ``topic`` at runtime time ``t`` s."""
        if self.closed:
            return
        self.channels[topic].log({"t": t, **record}, log_time=self._ns(t))
        if t - self._last_flush >= self.flush_interval:
            self._last_flush = t
            self.writer.flush()

    def pose(self, t: float, bodies: list) -> None:
        """All bodies of one motion-capture reading (``mocap.BodyPose`` objects)."""
        self.write(
            "/losavoid/pose",
            t,
            {
                "bodies": [
                    {
                        "name": b.name,
                        "x": b.x,
                        "y": b.y,
                        "yaw": b.yaw,
                        "valid": bool(b.valid),
                        "capture_t": b.capture_time,
                    }
                    for b in bodies
                ]
            },
        )

    def measurement(self, t: float, m: dict) -> None:
        """One measurement (keys of the ``/losavoid/measurement`` schema); draws the scene."""
        self.write("/losavoid/measurement", t, {k: _clean(v) for k, v in m.items()})
        self._track.append((m["x"], m["y"]))
        if t - self._last_scene >= SCENE_PERIOD:
            self._last_scene = t
            self._draw(t, m)

    def event(self, t: float, kind: str, detail: str = "") -> None:
        """A run event: start, arm, estop, fault, stale, end."""
        self.write("/losavoid/event", t, {"kind": kind, "detail": detail})

    def _draw(self, t: float, m: dict) -> None:
        from foxglove.messages import SceneUpdate

        entities = [*self._static, *_moving_entities(self, t, m)]
        self.scene.log(SceneUpdate(entities=entities), log_time=self._ns(t))

    def close(self) -> None:
        """Finish the MCAP file and move it to its final name."""
        if self.closed:
            return
        self.closed = True
        self.writer.close()
        os.replace(self.partial, self.path)


def _clean(v):
    if isinstance(v, float | np.floating):
        return _finite(float(v))
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def _color(name: str, a: float = 1.0):
    from foxglove.messages import Color

    rgb = {
        "robot": (0.12, 0.47, 0.71),
        "obstacle": (0.84, 0.15, 0.16),
        "path": (0.4, 0.4, 0.4),
        "detect": (0.95, 0.6, 0.1),
    }[name]
    return Color(r=rgb[0], g=rgb[1], b=rgb[2], a=a)


def _yaw_pose(x: float, y: float, yaw: float = 0.0):
    from foxglove.messages import Pose, Quaternion, Vector3

    return Pose(
        position=Vector3(x=x, y=y, z=0.0),
        orientation=Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
    )


def _line(points, color, loop: bool = False, thickness: float = 0.03):
    from foxglove.messages import LinePrimitive, LinePrimitiveLineType, Point3

    kind = LinePrimitiveLineType.LineLoop if loop else LinePrimitiveLineType.LineStrip
    return LinePrimitive(
        type=kind,
        pose=_yaw_pose(0.0, 0.0),
        thickness=thickness,
        points=[Point3(x=float(px), y=float(py), z=0.0) for px, py in points],
        color=color,
    )


def _circle(cx: float, cy: float, r: float, n: int = 48) -> list[tuple[float, float]]:
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return list(zip(cx + r * np.cos(a), cy + r * np.sin(a), strict=True))


def _static_entities(supervisor) -> list:
    """The supervisor's reference path as a line in frame ``world``."""
    from foxglove.messages import SceneEntity

    from losavoid.paths import path_polyline

    sv = supervisor
    pts = path_polyline(sv.path_kind, sv.path_params, sv.wx, sv.wy, extent=15.0)
    if len(pts) < 2:
        return []
    return [SceneEntity(frame_id="world", id="path", lines=[_line(pts, _color("path", 0.8))])]


def _moving_entities(log: LogWriter, t: float, m: dict) -> list:
    from foxglove.messages import ArrowPrimitive, SceneEntity, SpherePrimitive, Vector3

    sc = log.scenario
    entities = [
        SceneEntity(
            frame_id="world",
            id="robot",
            arrows=[
                ArrowPrimitive(
                    pose=_yaw_pose(m["x"], m["y"], m["heading"]),
                    shaft_length=0.25,
                    shaft_diameter=0.08,
                    head_length=0.12,
                    head_diameter=0.16,
                    color=_color("robot"),
                )
            ],
            lines=[_line(log._track[::5] + log._track[-1:], _color("robot", 0.8), thickness=0.02)],
        )
    ]
    ox, oy = m.get("ox"), m.get("oy")
    if ox is not None and oy is not None and math.isfinite(ox) and math.isfinite(oy):
        radius = sc.obstacles[0].radius if sc is not None else 0.0
        detect = sc.avoidance.detection_radius + radius if sc is not None else 1.0
        safety = (sc.safety_distance + radius) if sc is not None else 0.3
        size = max(2 * radius, 0.15)
        entities.append(
            SceneEntity(
                frame_id="world",
                id="obstacle",
                spheres=[
                    SpherePrimitive(
                        pose=_yaw_pose(ox, oy),
                        size=Vector3(x=size, y=size, z=size),
                        color=_color("obstacle"),
                    )
                ],
                lines=[
                    _line(_circle(ox, oy, detect), _color("detect", 0.9), loop=True),
                    _line(_circle(ox, oy, safety), _color("obstacle", 0.9), loop=True),
                ],
            )
        )
    return entities


@dataclass
class RunLog:
    """A log read back: the records of each topic (dicts, oldest first) and the scenario."""

    poses: list[dict] = field(default_factory=list)
    measurements: list[dict] = field(default_factory=list)
    commands: list[dict] = field(default_factory=list)
    telem: list[dict] = field(default_factory=list)
    loop: list[dict] = field(default_factory=list)
    events: list[dict] = field(default_factory=list)
    scenario_json: str | None = None
    truncated: bool = False

    def scenario(self):
        """The scenario stored in the log, or None."""
        if self.scenario_json is None:
            return None
        from losavoid.scenario import Scenario

        return Scenario.model_validate_json(self.scenario_json)


_FIELDS = {
    "/losavoid/pose": "poses",
    "/losavoid/measurement": "measurements",
    "/losavoid/command": "commands",
    "/losavoid/telem": "telem",
    "/losavoid/loop": "loop",
    "/losavoid/event": "events",
}


def read_log(path: str | Path) -> RunLog:
    """Read a runtime log (a ``.partial`` or truncated one up to its last whole record)."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Metadata
    from mcap.stream_reader import StreamReader

    out = RunLog()
    channels: dict[int, str] = {}
    with open(path, "rb") as fh:
        try:
            for rec in StreamReader(fh, skip_magic=False).records:
                if isinstance(rec, Channel):
                    channels[rec.id] = rec.topic
                elif isinstance(rec, Message):
                    name = _FIELDS.get(channels.get(rec.channel_id, ""))
                    if name is not None:
                        getattr(out, name).append(json.loads(rec.data))
                elif isinstance(rec, Metadata) and rec.name == "scenario":
                    out.scenario_json = rec.metadata.get("json")
        except (McapError, EOFError, ValueError, OSError) as err:
            if isinstance(err, FileNotFoundError):
                raise
            out.truncated = True
    return out


def recover_partial(path: str | Path) -> Path | None:
    """After a killed runtime: move ``NAME.partial`` to ``NAME`` (its readable prefix is kept)."""
    path = Path(path)
    partial = path.with_name(path.name + ".partial")
    if partial.exists():
        with contextlib.suppress(OSError):
            os.replace(partial, path)
            return path
    return path if path.exists() else None
