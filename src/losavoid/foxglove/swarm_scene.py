"""Foxglove channels of one swarm world's run: every robot, the obstacles, walls and goals.

=====================  ========================  ==========================================
topic                  schema                    content
=====================  ========================  ==========================================
``/swarm/robots``      foxglove.SceneUpdate      one entity ``robots``: a disc per robot at
                                                 its radius (orange while avoiding) and a
                                                 heading arrow
``/swarm/obstacles``   foxglove.SceneUpdate      the obstacle discs where they are then
``/swarm/static``      foxglove.SceneUpdate      walls (segments) and goals (crosses), re-sent
                                                 every second of world time for late viewers
``/swarm/state``       JSON (schema given)       t (s), robots avoiding
=====================  ========================  ==========================================

Frame ``world``: the world file's plane (x, y in metres, z up), headings in radians CCW from
+x. One message per recorded row (``SwarmResult.traj``, every ``every`` steps), at log time
``time_origin_ns + t``. The file is written under a temporary name and renamed when done
(``losavoid.io.atomic``), so a reader never sees half a file under its name.
"""

from __future__ import annotations

import time
from pathlib import Path

import foxglove
import numpy as np
from foxglove.channels import SceneUpdateChannel
from foxglove.messages import (
    ArrowPrimitive,
    CylinderPrimitive,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    SceneEntity,
    SceneUpdate,
    Timestamp,
    Vector3,
)

from losavoid.foxglove.scene import DARK, GREY, ORANGE, WORLD, _color, _pose
from losavoid.io import atomic
from losavoid.swarm.tracks import obstacle_track

TOPIC_ROBOTS = "/swarm/robots"
TOPIC_OBSTACLES = "/swarm/obstacles"
TOPIC_STATIC = "/swarm/static"
TOPIC_STATE = "/swarm/state"
STATE_SCHEMA = {
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "world time, s"},
        "avoiding": {"type": "integer", "description": "robots with avoidance on"},
        "robots": {"type": "integer"},
    },
}
ROBOT = _color(0.15, 0.45, 0.9, 0.9)
GOAL = 0.15  # m, half the arm of a goal's cross


def _static_lines(wa) -> list[LinePrimitive]:
    """Walls (segments) and goal crosses, in frame ``world``."""
    lines = []
    if len(wa.walls):
        pts = [Point3(x=float(x), y=float(y), z=0.0) for x, y in wa.walls.reshape(-1, 2)]
        lines.append(LinePrimitive(type=LinePrimitiveLineType.LineList, thickness=0.06,
                                   color=DARK, points=pts))  # fmt: skip
    goals = []
    for gx, gy in wa.goal:
        for sx, sy in ((-1, -1), (1, 1), (-1, 1), (1, -1)):  # two strokes of a cross
            goals.append(Point3(x=float(gx + sx * GOAL), y=float(gy + sy * GOAL), z=0.0))
    if goals:
        lines.append(LinePrimitive(type=LinePrimitiveLineType.LineList, thickness=0.02,
                                   color=GREY, points=goals))  # fmt: skip
    return lines


def write_swarm_mcap(result, path: Path, time_origin_ns: int | None = None) -> Path:
    """Write the run of a recorded ``SwarmResult`` to ``path`` (MCAP) and return the path."""
    traj = result.traj
    if traj is None or len(traj) == 0:
        raise ValueError("mcap: the run recorded no poses (run_world(record_every=...))")
    wa = result.arrays
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    origin = time.time_ns() if time_origin_ns is None else int(time_origin_ns)
    obs = obstacle_track(result)
    m = obs.shape[1]
    radius = np.maximum(wa.radius, 0.02)
    o_radius = np.maximum(wa.obstacles.radius[0, :m], 0.02)
    dt = wa.settings.dt * result.every
    ctx = foxglove.Context()
    robots_ch = SceneUpdateChannel(TOPIC_ROBOTS, context=ctx)
    obstacles_ch = SceneUpdateChannel(TOPIC_OBSTACLES, context=ctx)
    static_ch = SceneUpdateChannel(TOPIC_STATIC, context=ctx)
    state_ch = foxglove.Channel(TOPIC_STATE, schema=STATE_SCHEMA, context=ctx)
    tmp = atomic.part_name(path)
    writer = foxglove.open_mcap(tmp, allow_overwrite=True, context=ctx)
    next_static = -np.inf
    static = _static_lines(wa)  # built once, re-sent with each stamp
    try:
        for s in range(len(traj)):
            t = s * dt
            ns = origin + round(t * 1e9)
            stamp = Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)
            x, y, heading, active = (traj[s, :, c] for c in range(4))
            discs = [
                CylinderPrimitive(pose=_pose(float(x[i]), float(y[i]), 0.0, 0.05),
                                  size=Vector3(x=2 * radius[i], y=2 * radius[i], z=0.1),
                                  bottom_scale=1.0, top_scale=1.0,
                                  color=ORANGE if active[i] > 0.5 else ROBOT)
                for i in range(wa.n)
            ]  # fmt: skip
            arrows = [
                ArrowPrimitive(pose=_pose(float(x[i]), float(y[i]), float(heading[i]), 0.12),
                               shaft_length=float(1.2 * radius[i] + 0.05),
                               shaft_diameter=0.02, head_length=0.05, head_diameter=0.05,
                               color=DARK)
                for i in range(wa.n)
            ]  # fmt: skip
            robots = SceneEntity(timestamp=stamp, frame_id=WORLD, id="robots",
                                 cylinders=discs, arrows=arrows)  # fmt: skip
            robots_ch.log(SceneUpdate(entities=[robots]), log_time=ns)
            if m:
                ox, oy = obs[s, :, 0], obs[s, :, 1]
                cyl = [
                    CylinderPrimitive(pose=_pose(float(ox[j]), float(oy[j]), 0.0, 0.1),
                                      size=Vector3(x=2 * o_radius[j], y=2 * o_radius[j], z=0.2),
                                      bottom_scale=1.0, top_scale=1.0, color=GREY)
                    for j in range(m)
                ]  # fmt: skip
                ent = SceneEntity(timestamp=stamp, frame_id=WORLD, id="obstacles", cylinders=cyl)
                obstacles_ch.log(SceneUpdate(entities=[ent]), log_time=ns)
            if t >= next_static:
                ent = SceneEntity(timestamp=stamp, frame_id=WORLD, id="static", lines=static)
                static_ch.log(SceneUpdate(entities=[ent]), log_time=ns)
                next_static = t + 1.0
            state_ch.log(
                {"t": t, "avoiding": int((active > 0.5).sum()), "robots": int(wa.n)}, log_time=ns
            )
        writer.close()
        writer = None
        atomic.commit(tmp, path)
    finally:
        if writer is not None:
            writer.close()
        tmp.unlink(missing_ok=True)
    return path


__all__ = ["TOPIC_OBSTACLES", "TOPIC_ROBOTS", "TOPIC_STATE", "TOPIC_STATIC", "write_swarm_mcap"]
