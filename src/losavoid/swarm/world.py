"""One world of many robots: its arrays from a world file and a seed, one run, its metrics.

:func:`world_arrays` lays the world out (``swarm.layout``) and packs it in the
engine's records (``PathParams`` per robot, one ``LosRecord``, ``Limits``,
``FollowerGains``, ``Actuator`` rows, the engine's ``Obstacles`` arrays);
:func:`run_world` runs it with the world's method: the line-of-sight methods and
``none`` in the compiled loop (``swarm.kernel``), ``orca`` (pyrvo, all robots in
one simulator) and ``cbf`` (one centralized barrier QP) on the same world step
and metrics (``swarm.orca``, ``swarm.barrier``). What each method may sense is in
docs/swarm.md.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd

from losavoid.laws.los_family import LOS_UNIT
from losavoid.laws.records import record_array, record_dtype
from losavoid.methods import MethodUnit, get_method
from losavoid.paths import PATH_WAYPOINTS, PathParams
from losavoid.scenario_records import follower_gains, limits
from losavoid.sim.models import Actuator
from losavoid.sim.noise import trial_keys
from losavoid.sim.params import Obstacles
from losavoid.swarm.kernel import (
    SELECTIONS,
    TTC_SLOTS,
    RobotAcc,
    Robots,
    Settings,
    Work,
    swarm_kernel,
)
from losavoid.swarm.layout import Layout, layout
from losavoid.swarm.neighbours import SKIN
from losavoid.swarm.spec import World

LOS_METHODS = ("los", "los-ahead", "los-side", "los-near", "los-size", "los-ttc")
MAX_RECORD = 4_000_000  # recorded robot poses of one run (x, y, heading, active: 128 MB)


@dataclass
class WorldArrays:
    """Everything the compiled loop (or a baseline's loop) takes, for one trial."""

    settings: Settings
    rec: tuple  # the unit's record (laws.los_family.LosRecord for the line-of-sight methods)
    limits: tuple
    gains: tuple
    robots: Robots
    pose: np.ndarray  # (N, 5) at the start
    obstacles: Obstacles
    walls: np.ndarray
    straight: np.ndarray  # (N,) m: each robot's reference polyline length
    layout: Layout
    unit: MethodUnit  # the compiled method unit the loop runs

    @property
    def n(self) -> int:
        return self.pose.shape[0]

    @property
    def goal(self) -> np.ndarray:
        return self.robots.goal

    @property
    def radius(self) -> np.ndarray:
        return self.robots.radius


def _obstacles(world: World) -> Obstacles:
    """The world's disc obstacles as the engine's ``Obstacles`` of one world."""
    m = len(world.obstacles)
    if m == 0:
        z = np.zeros
        return Obstacles(np.zeros(1, np.int64), z((1, 0, 2)), z((1, 0)), z((1, 0), np.int64),
                         z((1, 0, 2)), z((1, 0)), z((1, 0, 1)), z((1, 0, 1, 2)),
                         z((1, 0), np.int64))  # fmt: skip
    from losavoid.sim.engine import _obstacle_arrays  # the engine's one packing of obstacles

    f = _obstacle_arrays([world], m)
    return Obstacles(
        np.array([m], np.int64), f["obs0"], f["obs_radius"], f["obs_kind"], f["obs_vel"],
        f["obs_speed"], f["sched_t"], f["sched_v"], f["n_sched"],
    )  # fmt: skip


def method_unit(world: World) -> MethodUnit:
    """The compiled method unit the world's loop runs (the line-of-sight unit for the baselines
    and ``none``, which use only its follower and the sensing for the metrics)."""
    unit = get_method(world.avoidance.method).unit
    return unit if unit is not None else LOS_UNIT


def method_record(world: World) -> tuple[tuple, bool]:
    """The unit's record the compiled loop runs, and whether avoidance is on at all."""
    m = world.avoidance
    if get_method(m.method).unit is not None:
        shim = SimpleNamespace(follower=world.follower, robot=world.robots)  # what to_record reads
        return m.to_record(shim), True
    from losavoid.laws.los import LosParams

    return LosParams(detection_radius=m.detection_radius).to_record(None), False


def swarm_kernel_for(unit: MethodUnit):
    """The compiled world loop (``swarm.kernel.swarm_kernel``'s signature) of a method unit:
    ``swarm/kernel.py`` itself for the line-of-sight unit, else its copy generated for the unit
    (``sim.kernels.unit_module``, cached on disk as the engine's kernels are)."""
    if unit is LOS_UNIT:
        return swarm_kernel
    from losavoid.sim.kernels import unit_module
    from losavoid.swarm import kernel

    return unit_module(unit, Path(kernel.__file__), "losavoid_swarm_kernel").swarm_kernel


def world_arrays(world: World, seed: int = 0, skin: float = SKIN) -> WorldArrays:
    """Trial ``seed`` of ``world``: the layout's draws and the noise keys from one seed.

    ``skin`` (m) the neighbour lists' (``swarm.neighbours``): it changes the cost, no result.
    """
    root = np.random.SeedSequence(int(seed))
    lay_ss, noise_ss = root.spawn(2)
    lay = layout(world, lay_ss)
    n = lay.n
    r = world.robots
    polys = [np.vstack([lay.start[i, :2], lay.waypoints[i], lay.goal[i]]) for i in range(n)]
    p_max = max(len(q) for q in polys)
    wx, wy = np.zeros((n, p_max)), np.zeros((n, p_max))
    straight = np.zeros(n)
    for i, q in enumerate(polys):
        wx[i, : len(q)], wy[i, : len(q)] = q[:, 0], q[:, 1]
        straight[i] = float(np.hypot(*np.diff(q, axis=0).T).sum())
    path = record_array(PathParams, [PathParams(PATH_WAYPOINTS, r.speed, length=s)
                                     for s in straight])  # fmt: skip
    e = r.tracking_error
    act = record_array(Actuator, [(e.speed, e.turn_rate, e.kind == "bias", 0.0, 0.0)] * n)
    shim = SimpleNamespace(follower=world.follower, robot=r)  # what the record builders read
    rec, avoid = method_record(world)
    unit = method_unit(world)
    obstacles = _obstacles(world)
    radius = np.full(n, r.radius)
    rmax = max(r.radius, float(obstacles.radius.max()) if obstacles.radius.size else 0.0)
    reach = unit.reach(rec)[2]
    settings = Settings(
        world.dt, int(round(world.duration / world.dt)), world.sensor.bearing_noise,
        world.safety_distance, world.goal_tolerance, world.deadlock.after,
        world.deadlock.progress, SELECTIONS[world.selection], avoid,
        max(reach, world.safety_distance) + 2.0 * rmax + 1e-9, reach, skin,
    )  # fmt: skip
    h = lay.start[:, 2]
    pose = np.column_stack([lay.start[:, :2], h, np.cos(h), np.sin(h)])
    robots = Robots(
        trial_keys(noise_ss, n),
        act,
        path,
        wx,
        wy,
        np.array([len(q) for q in polys], np.int64),
        lay.goal.copy(),
        radius,
        np.zeros((n, max(p_max - 1, 1), 4)),
    )
    return WorldArrays(settings, rec, limits(shim), follower_gains(shim), robots, pose, obstacles,
                       np.ascontiguousarray(lay.walls, float), straight, lay, unit)  # fmt: skip


def new_work(wa: WorldArrays) -> Work:
    """The mutable arrays of one run of ``wa`` (poses copied, everything else fresh)."""
    n, m = wa.n, int(wa.obstacles.n_obs[0])
    nb = n + m
    cells = 4 * nb + 64
    ttc = wa.settings.selection == SELECTIONS["ttc"]
    z = np.zeros
    return Work(
        wa.pose.copy(), z((n, 2)), z((n, 2)), z((n, 2)), z(n), z(n), z(n), z(n, np.bool_),
        np.zeros(n, record_dtype(wa.unit.state)), np.zeros(n, record_dtype(RobotAcc)),
        np.ascontiguousarray(wa.obstacles.start, float).copy(), z(wa.obstacles.start.shape),
        z((1, 4)), z(nb), z(nb), z(nb), z(cells + 1, np.int64), z(max(nb, 1), np.int64),
        z(cells + 1, np.int64), z((max(nb, 1), 3)),
        z(n + 1, np.int64), np.full(nb, np.nan), np.full(nb, np.nan), z(8 * n + 64, np.int64),
        np.full((n if ttc else 0, TTC_SLOTS), -1, np.int64), z((n if ttc else 0, TTC_SLOTS)),
        z(1), z(1), np.full(1, np.nan), np.full(1, np.inf), z(1, np.bool_),
    )  # fmt: skip


@dataclass
class SwarmResult:
    """One trial of one world: per-robot metrics, the world's summary, an optional record."""

    world: World
    seed: int
    robots: pd.DataFrame
    summary: dict
    traj: np.ndarray | None = None  # (S, N, 4) x, y, heading, active every `every` steps
    every: int = 1
    arrays: WorldArrays | None = field(default=None, repr=False)
    final_pose: np.ndarray | None = field(default=None, repr=False)  # (N, 5) at the end


def run_world(world: World, seed: int = 0, record_every: int = 0, skin: float = SKIN
              ) -> SwarmResult:  # fmt: skip
    """Run trial ``seed`` of ``world`` with its ``avoidance.method``.

    ``skin`` (m): the neighbour lists' skin (``swarm.neighbours``; a cost, not a result).

    ``record_every`` > 0 records every robot's pose every that many steps (more, so that
    at most ``MAX_RECORD`` poses are kept; the result's ``every`` says which).
    """
    wa = world_arrays(world, seed, skin)
    st = wa.settings
    every = max(int(record_every), 1)
    if record_every > 0:  # at most MAX_RECORD poses in memory: thinner in time if need be
        every = max(every, math.ceil((st.steps + 1) * wa.n / MAX_RECORD))
    rows = st.steps // every + 1 if record_every > 0 else 0
    traj = np.zeros((rows, wa.n, 4))
    work = new_work(wa)
    t0 = time.perf_counter()
    method = world.avoidance.method
    if method in ("orca", "cbf"):
        from losavoid.swarm.baselines import run_baseline

        run_baseline(world, wa, work, traj, every)
    else:
        swarm_kernel_for(wa.unit)(st, wa.rec, wa.limits, wa.gains, wa.robots, wa.obstacles,
                                  wa.walls, work, traj, every)  # fmt: skip
    wall = time.perf_counter() - t0
    robots = robot_table(work.acc, wa, senses_active=method not in ("orca", "cbf"))
    summary = world_summary(robots, world, seed, wall)
    return SwarmResult(world, int(seed), robots, summary, traj if rows else None, every, wa,
                       work.pose.copy())  # fmt: skip


def robot_table(acc: np.ndarray, wa: WorldArrays, senses_active: bool = True) -> pd.DataFrame:
    """One row per robot: its metrics (m, s) from the folded ``RobotAcc`` rows.

    ``deadlock``: not arrived, and no ``deadlock.progress`` m of progress towards the
    goal in the last ``deadlock.after`` s of the run (stuck at the end); ``stalled``:
    at some time ``deadlock.after`` s without that progress (``stall_time`` the first).

    ``active_time`` is nan for a baseline that steers every step (no trigger).
    """
    st = wa.settings
    tol = st.goal_tolerance
    t_end = st.steps * st.dt
    arrived = acc["arrived"].astype(bool)
    length = acc["path_length"]
    eff = np.where(arrived & (length > 0), np.maximum(wa.straight - tol, 0.0) / np.where(
        length > 0, length, 1.0), np.nan)  # fmt: skip
    return pd.DataFrame({
        "robot": np.arange(wa.n),
        "group": wa.layout.group,
        "arrived": arrived,
        "arrival_time": acc["arrival_time"],
        "rr_min": acc["rr_min"],
        "ro_min": acc["ro_min"],
        "rr_violation": acc["rr_min"] < st.safety_distance,
        "ro_violation": acc["ro_min"] < st.safety_distance,
        "rr_contact": acc["rr_min"] <= 0.0,
        "ro_contact": acc["ro_min"] <= 0.0,
        "contact_events": acc["contact_events"],
        "violation_time": acc["violation_time"],
        "active_time": acc["active_time"] if senses_active else np.nan,
        "deadlock": ~arrived & (t_end - acc["best_time"] >= wa.settings.deadlock_after),
        "stalled": np.isfinite(acc["stall_time"]),
        "stall_time": acc["stall_time"],
        "path_length": length,
        "efficiency": eff,
    })  # fmt: skip


def world_summary(robots: pd.DataFrame, world: World, seed: int, wall: float) -> dict:
    """The world's outcome of one trial (counts of robots, times in s, gaps in m)."""
    n = len(robots)
    all_in = bool(robots["arrived"].all())
    arrivals = int(robots["arrived"].sum())
    return {
        "world": world.name,
        "method": world.avoidance.method,
        "selection": world.selection,
        "label": (
            f"{world.avoidance.method}@{world.selection}"
            if world.avoidance.method in LOS_METHODS
            else world.avoidance.method
        ),
        "seed": int(seed),
        "robots": n,
        "arrived": arrivals,
        "all_arrived": all_in,
        "time_all": float(robots["arrival_time"].max()) if all_in else float("nan"),
        "rr_violation_robots": int(robots["rr_violation"].sum()),
        "ro_violation_robots": int(robots["ro_violation"].sum()),
        "contact_robots": int((robots["rr_contact"] | robots["ro_contact"]).sum()),
        "contact_events": int(robots["contact_events"].sum()),
        "deadlocked_robots": int(robots["deadlock"].sum()),
        "stalled_robots": int(robots["stalled"].sum()),
        "rr_min": float(robots["rr_min"].min()),
        "ro_min": float(robots["ro_min"].min()),
        "efficiency": float(robots["efficiency"].mean()) if arrivals else float("nan"),
        "throughput": arrivals / world.duration,
        "wall_s": wall,
    }


__all__ = [
    "LOS_METHODS",
    "SwarmResult",
    "WorldArrays",
    "new_work",
    "run_world",
    "world_arrays",
]
