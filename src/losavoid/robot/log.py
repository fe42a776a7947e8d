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
``/losavoid/scenario`` the scenario's JSON (once, at t = 0), so a log replays on its own
=====================  ==============================================================

The 3D view (robot, obstacle, path, detection circle, line of sight: frame
``world``), transforms and a ``/losavoid/state`` plot channel are the shared
``losavoid.foxglove.scene`` channels, so a simulated run and a robot run
look alike in Foxglove. The file is written under a temporary name and
renamed when closed; it is flushed every ``flush_interval`` s so a killed
runtime leaves a readable prefix (``recover_partial`` moves it into place;
``read_log`` reads a truncated file up to its last whole record).
"""

from __future__ import annotations

import contextlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from losavoid.io import atomic

TOPICS = (
    "/losavoid/pose",
    "/losavoid/measurement",
    "/losavoid/command",
    "/losavoid/telem",
    "/losavoid/loop",
    "/losavoid/event",
)
SCENARIO_TOPIC = "/losavoid/scenario"  # the scenario's JSON, once at t = 0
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
        {
            k: _NUM
            for k in ("ts", "bearing", "range", "d", "lambda", "eta", "x", "y", "heading", "size")
        }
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
        | {
            "state": {"type": "string"},
            "fault": {"type": "string"},
            "rejected": {"type": "object"},
        },
    ),
    "/losavoid/loop": _schema("losavoid.Loop", {"period": _NUM, "overrun": {"type": "boolean"}}),
    "/losavoid/event": _schema(
        "losavoid.Event", {"kind": {"type": "string"}, "detail": {"type": "string"}}
    ),
}


SCENARIO_SCHEMA = {
    "title": "losavoid.Scenario",
    "type": "object",
    "properties": {"json": {"type": "string", "description": "the scenario file as JSON"}},
}
FAULT_EVENTS = ("estop", "fault")  # events marked on the 3D view (/scene/fault)


def _finite(x: float) -> float | None:
    """JSON has no inf/nan: None stands for 'nothing seen'."""
    return float(x) if math.isfinite(x) else None


class LogWriter:
    """Writes a run's MCAP log (module docstring); ``close()`` finishes and renames it.

    The 3D scene, transforms and the ``/losavoid/state`` plot channel come from
    the shared ``losavoid.foxglove.scene.SceneLog`` (drawn every
    ``SCENE_PERIOD`` s); the runtime's own records go on the JSON topics above.
    """

    def __init__(
        self,
        path: str | Path | None,
        scenario,
        flush_interval: float = 1.0,
        live_port: int | None = None,
    ):
        from losavoid.foxglove.scene import SceneLog

        self.path = None if path is None else Path(path)
        # the runtime's topics with their JSON schemas, in the scene log (one file, one server)
        self.scene = SceneLog(
            scenario,
            mcap_path=self.path,
            live_port=live_port,
            json_topics={**{t: SCHEMAS[t] for t in TOPICS}, SCENARIO_TOPIC: SCENARIO_SCHEMA},
        )
        self.flush_interval = flush_interval
        self._last_flush = 0.0
        self._last_scene = -math.inf
        self._last_xy: tuple[float, float] | None = None  # the robot's last measured place
        self.scene.log_json(SCENARIO_TOPIC, 0.0, {"json": scenario.model_dump_json()})
        self.closed = False

    def write(self, topic: str, t: float, record: dict) -> None:
        """Log ``record`` (a JSON object; ``t`` is added) on ``topic`` at runtime time ``t`` s."""
        if self.closed:
            return
        if topic not in SCHEMAS:
            raise ValueError(f"topic: {topic!r} is not one of {TOPICS}")
        self.scene.log_json(topic, t, {"t": t, **{k: _clean(v) for k, v in record.items()}})
        if t - self._last_flush >= self.flush_interval:
            self._last_flush = t
            self._flush()

    def _flush(self) -> None:
        with contextlib.suppress(Exception):
            self.scene.flush()

    def pose(self, t: float, bodies: list) -> None:
        """All new bodies of one motion-capture reading (``mocap.BodyPose`` objects)."""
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
        robot = next((b for b in bodies if b.name == "robot" and b.valid), None)
        if robot is not None:
            self._last_xy = (float(robot.x), float(robot.y))

    def measurement(self, t: float, m: dict, command=None) -> None:
        """One measurement (``/losavoid/measurement`` keys); draws the scene every SCENE_PERIOD."""
        self.write("/losavoid/measurement", t, m)
        self._last_xy = (float(m["x"]), float(m["y"]))
        if t - self._last_scene >= SCENE_PERIOD and math.isfinite(m.get("d", math.inf)):
            self._last_scene = t
            speed, turn = (command.speed, command.turn_rate) if command is not None else (0, 0)
            self.scene.log_step(
                t,
                (m["x"], m["y"], m["heading"]),
                [(m["ox"], m["oy"])],
                m["range"],
                m.get("eta", 0.0),
                bool(m.get("active", False)),
                speed,
                turn,
                los=m["lambda"],
            )

    def event(self, t: float, kind: str, detail: str = "") -> None:
        """A run event: start, ready, arm, estop, end; an e-stop is also marked in the 3D
        view where the robot was last seen."""
        self.write("/losavoid/event", t, {"kind": kind, "detail": detail})
        if kind in FAULT_EVENTS and self._last_xy is not None and not self.closed:
            self.scene.log_fault(t, *self._last_xy, f"{kind.upper()}: {detail}")

    def close(self) -> None:
        """Finish the MCAP file and move it to its final name."""
        if not self.closed:
            self.closed = True
            self.scene.close()


def _clean(v):
    if isinstance(v, float | np.floating):
        return _finite(float(v))
    if isinstance(v, np.bool_):
        return bool(v)
    return v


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
    from mcap.records import Channel, Message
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
                    elif channels.get(rec.channel_id) == SCENARIO_TOPIC:
                        out.scenario_json = json.loads(rec.data)["json"]
        except (McapError, EOFError, ValueError, OSError) as err:
            if isinstance(err, FileNotFoundError):
                raise
            out.truncated = True
    return out


def recover_partial(path: str | Path) -> Path | None:
    """After a killed runtime: move its temporary file to ``path`` (the readable prefix)."""
    path = Path(path)
    parts = atomic.part_files(path)
    if parts:
        with contextlib.suppress(OSError):
            atomic.commit(parts[-1], path)
    return path if path.exists() else None
