"""The compiled loop of one world of N robots and M obstacles (the line-of-sight methods).

Each step ``k`` at ``t = k dt``, for every robot at once (all read the poses of
``t``, then all move):

1. each robot scans its neighbour list (``swarm.neighbours``: the bodies, robots
   then disc obstacles, and the walls near it, rebuilt through the uniform grid
   ``swarm.grid`` only when some body has moved more than half the lists' skin);
2. **sensing**: each other body within the method's reach (the gap between
   surfaces, m, as the unit's ``perceived_range`` takes it) is a candidate; the
   **selection rule** picks the one the law reacts to (``SELECT_NEAREST``: the
   smallest perceived range, the single-robot engine's rule; ``SELECT_LARGEST``:
   the largest apparent size; ``SELECT_TTC``: the smallest time to contact
   ``size / size'`` from the size's growth since the last step, and no reading
   at all when nothing is closing: a neighbour moving with the robot is no
   threat). That one reading (bearing with noise; the apparent
   size with the noise of its two edges) is the unit's ``Readings`` row, exactly
   what the one-robot engine hands it;
3. the follower (``laws.supervisor.track_path``, the robot's own path to its
   goal), the unit's ``sense`` and ``command`` (``laws.los_family``) and
   ``apply_limits``; a robot within ``goal_tolerance`` of its goal has arrived and
   parks (commands 0, still a body the others see);
4. the metrics fold in the true gaps (``RobotAcc``);
5. the world step: ``sim.world.step_worlds`` moves every robot (actuator errors,
   exact unicycle), ``sim.world.step_obstacles`` the obstacles.

A wall is a segment seen at its nearest point (bearing and range to it; its
apparent size the angle it subtends); it is on a robot's list when near, as a
body is. Gaps beyond the horizon (the larger of the reach and the safety
distance) are neither sensed nor folded into the metrics, for walls as for bodies.
"""

from __future__ import annotations

import importlib
from typing import NamedTuple

import numba
import numpy as np
from numba.extending import register_jitable

import losavoid.sim.jitcache  # noqa: F401  (numba cache stamped with all of losavoid's sources)
from losavoid.geometry import apparent_size
from losavoid.laws.records import load, store
from losavoid.laws.supervisor import apply_limits, track_path
from losavoid.methods import Own, Readings
from losavoid.paths import PathParams, segment_table
from losavoid.sim.kernel import _inlined, _unowned  # the engine's two tools against refcounts
from losavoid.sim.models import Actuator, unicycle_step
from losavoid.sim.noise import normal
from losavoid.sim.params import SIZE_SALT, SQRT2
from losavoid.sim.sensors import measured_bearing, range_to_surface
from losavoid.sim.world import actuate, step_obstacles
from losavoid.swarm.neighbours import neighbours_refresh, segment_nearest

# --- method unit: begin (replaced in a generated kernel) ---
_unit = importlib.import_module("losavoid.laws.los_family")
unit_record = _unit.LosRecord
unit_state = _unit.LosState
unit_command = _unit.los_command
unit_init = _unit.los_init
unit_perceived_range = _unit.los_perceived_range
unit_reach = _unit.los_reach
unit_sense = _unit.los_sense
unit_uses_size = _unit.los_uses_size
UNIT_QUIET_WHEN_BLIND = True
# --- method unit: end ---

unit_sense = _inlined(unit_sense)
unit_command = _inlined(unit_command)

SELECT_NEAREST = 0
SELECT_LARGEST = 1
SELECT_TTC = 2
SELECTIONS = {"nearest": SELECT_NEAREST, "largest": SELECT_LARGEST, "ttc": SELECT_TTC}
TTC_SLOTS = 16  # the sizes of this many candidates are remembered for the next step's rate


class Settings(NamedTuple):
    """A world's run settings (read by :func:`swarm_kernel`)."""

    dt: float  # s
    steps: int
    bearing_noise: float  # rad, std
    safety_distance: float  # m, between surfaces
    goal_tolerance: float  # m, centre to goal
    deadlock_after: float  # s without progress
    progress: float  # m: a gain of less than this towards the goal is no progress
    selection: int  # SELECT_*
    avoid: bool  # False: the method is `none` (follower only)
    cell: float  # m: grid cell side (>= reach + 2 * the largest radius)
    reach: float  # m: the method's reach (readings beyond it are ignored)
    skin: float  # m: the neighbour lists' skin (swarm.neighbours; changes no result)


class RobotAcc(NamedTuple):
    """One robot's metrics, folded step by step (units in the comments)."""

    rr_min: float = np.inf  # m: least gap to another robot's surface (inf: never near)
    ro_min: float = np.inf  # m: least gap to an obstacle's surface or a wall
    contact_events: int = 0  # times a contact (gap <= 0, robot or obstacle) began
    in_contact: bool = False
    violation_time: float = 0.0  # s with a gap below the safety distance
    active_time: float = 0.0  # s with avoidance on
    arrived: bool = False
    arrival_time: float = np.nan  # s
    path_length: float = 0.0  # m travelled
    best_goal: float = np.inf  # m: least distance to the goal so far (by `progress` steps)
    best_time: float = 0.0  # s: when it was reached
    stall_time: float = np.nan  # s: first time with no progress for deadlock_after


@register_jitable(inline="always")
def range_decided(gap, rj, ri, radii):
    """Whether every comparison of the range with the unit's three radii ``radii`` (m: R,
    release, reach) comes out the same for the scan's ``gap`` (``sqrt(dx^2 + dy^2) - rj -
    ri``, within a few ulp of the sensor's ``hypot``) as for the sensor's range.

    The unit reads the range only to compare it with those radii (the one-robot engine's
    lazy range rests on the same rule, ``sim.kernel``): where none lies within a slack
    far above the rounding around ``gap``, handing it ``gap`` changes no bit of the run.
    A wall's gap is the sensor's range already (``rj`` < 0: decided).
    """
    if rj < 0.0:
        return True
    slack = 1e-12 * (abs(gap) + rj + ri) + 1e-150
    lo, hi = gap - slack, gap + slack
    r0, r1, r2 = radii
    return (lo > r0 or hi < r0) and (lo > r1 or hi < r1) and (lo > r2 or hi < r2)


@register_jitable
def subtended(x, y, ax, ay, bx, by):
    """The angle (rad, in [0, pi]) segment ``a -> b`` subtends at ``(x, y)``."""
    ux, uy, vx, vy = ax - x, ay - y, bx - x, by - y
    return abs(np.arctan2(ux * vy - uy * vx, ux * vx + uy * vy))


class Robots(NamedTuple):
    """The robots' constants, (N,) per robot (read by :func:`swarm_sense`, :func:`swarm_move`)."""

    keys: np.ndarray  # uint64 noise keys
    act: np.ndarray  # sim.models.Actuator rows
    path: np.ndarray  # paths.PathParams rows
    wx: np.ndarray  # (N, P) m: the path polylines (start, waypoints, goal)
    wy: np.ndarray  # (N, P) m
    n_wp: np.ndarray  # int64
    goal: np.ndarray  # (N, 2) m (nan: none)
    radius: np.ndarray  # m
    segs: np.ndarray  # (N, P - 1, 4) the polylines' paths.segment_table (filled by swarm_start)


class Work(NamedTuple):
    """What changes while a world runs (allocated by ``swarm.world.new_work``)."""

    pose: np.ndarray  # (N, 5) x, y, heading, cos, sin (m, rad)
    prev_cmd: np.ndarray  # (N, 2) the rate-limited command (sim.world.actuate)
    cmd: np.ndarray  # (N, 2) this step's command (m/s, rad/s)
    achieved: np.ndarray  # (N, 2) the achieved speed and turn rate of the last step
    int_along: np.ndarray  # (N,) follower integrators
    int_cross: np.ndarray  # (N,)
    travelled: np.ndarray  # (N,) m
    active: np.ndarray  # (N,) bool: avoidance on at this step
    lstate: np.ndarray  # (N,) LosState rows
    acc: np.ndarray  # (N,) RobotAcc rows
    obs: np.ndarray  # (1, M, 2) obstacle positions (m)
    vel: np.ndarray  # (1, M, 2) their velocities over the last step (m/s)
    robot0: np.ndarray  # (1, 4) what sim.world.step_obstacles reads of "the robot"
    bx: np.ndarray  # (N + M,) body positions (m) and radii (m)
    by: np.ndarray
    br: np.ndarray
    cell_start: np.ndarray  # grid work arrays (swarm.grid)
    order: np.ndarray
    cursor: np.ndarray
    xyr: np.ndarray  # (N + M, 3) the bodies' x, y, radius in cell order (at the lists' build)
    nbr_start: np.ndarray  # (N + 1,) the neighbour lists' starts (swarm.neighbours)
    ref_x: np.ndarray  # (N + M,) the bodies' positions at the lists' build (nan: none yet)
    ref_y: np.ndarray
    nbr_ids: np.ndarray  # the lists' first storage (swarm_sense returns the one in use)
    ttc_id: np.ndarray  # (N, TTC_SLOTS) or (0, TTC_SLOTS): the ttc rule's memory
    ttc_size: np.ndarray
    rd_t: np.ndarray  # (1,) each: the reading handed to the unit
    rd_bearing: np.ndarray
    rd_size: np.ndarray
    rd_range: np.ndarray
    rd_valid: np.ndarray


@numba.njit(cache=True, error_model="numpy", fastmath=False, nogil=True)
def swarm_start(st, rec, robots, obstacles, work):
    """The state at ``t = 0``: method states, metric accumulators, commands, bodies' radii, the
    polylines' segment tables (the follower's per-segment constants, computed once)."""
    n = work.pose.shape[0]
    m = obstacles.n_obs[0]
    for i in range(n):
        store(work.lstate, i, unit_init(rec))
        store(work.acc, i, RobotAcc(np.inf, np.inf, 0, False, 0.0, 0.0, False, np.nan, 0.0,
                                    np.inf, 0.0, np.nan))  # fmt: skip
        work.prev_cmd[i, 0] = robots.path[i].cruise
        work.br[i] = robots.radius[i]
        k = robots.n_wp[i] - 1
        if k > 0:
            robots.segs[i, :k] = segment_table(robots.wx[i], robots.wy[i], robots.n_wp[i])
    for j in range(m):
        work.br[n + j] = obstacles.radius[0, j]


@numba.njit(cache=True, error_model="numpy", fastmath=False, nogil=True)
def swarm_sense(k, st, rec, limits, gains, robots, obstacles, walls, work, ids):
    """Step ``k``'s sensing, commands (into ``work.cmd``) and metrics, every robot at ``t = k dt``.

    ``ids`` the neighbour lists' storage (``work.nbr_ids`` at the first step); returns the
    storage in use afterwards (a larger one when the lists outgrew it), to pass next step.
    With ``st.avoid`` False the commands are the follower's (a baseline then
    replaces them for the robots it steers; an arrived robot's stay 0).
    """
    n = work.pose.shape[0]
    m = obstacles.n_obs[0]
    n_w = walls.shape[0]
    nb = n + m
    dt = st.dt
    t = k * dt
    pose, bx, by, br, acc = work.pose, work.bx, work.by, work.br, work.acc
    for i in range(n):
        bx[i], by[i] = pose[i, 0], pose[i, 1]
    for j in range(m):
        bx[n + j], by[n + j] = work.obs[0, j, 0], work.obs[0, j, 1]
    horizon = max(st.reach, st.safety_distance)  # gaps beyond it are neither sensed nor folded
    radii = unit_reach(rec)  # the only values the unit compares a range with
    ids = neighbours_refresh(n, nb, bx, by, br, walls, horizon, st.cell, st.skin, work.nbr_start,
                             ids, work.cell_start, work.order, work.cursor, work.xyr,
                             work.ref_x, work.ref_y)  # fmt: skip
    ttc = st.selection == SELECT_TTC
    by_size = unit_uses_size(rec) or st.selection != SELECT_NEAREST
    sigma = st.bearing_noise
    n_count = np.uint64(nb + n_w)
    # views that count no references (the arrays outlive the call): the loop below binds
    # and passes them per robot, which would otherwise pay atomic reference counts
    pose, bx, by, br, acc = _unowned(pose), _unowned(bx), _unowned(by), _unowned(br), _unowned(acc)
    nbr, ids_v = _unowned(work.nbr_start), _unowned(ids)
    radius, keys, goal = _unowned(robots.radius), _unowned(robots.keys), _unowned(robots.goal)
    paths, wx, wy, n_wp = (_unowned(robots.path), _unowned(robots.wx), _unowned(robots.wy),
                           _unowned(robots.n_wp))  # fmt: skip
    segs = _unowned(robots.segs)
    lstate, achieved, travelled = _unowned(work.lstate), _unowned(work.achieved), _unowned(
        work.travelled)  # fmt: skip
    int_along, int_cross = _unowned(work.int_along), _unowned(work.int_cross)
    cmd, active_out = _unowned(work.cmd), _unowned(work.active)
    ttc_id, ttc_size = _unowned(work.ttc_id), _unowned(work.ttc_size)
    rd_t, rd_bearing, rd_size = _unowned(work.rd_t), _unowned(work.rd_bearing), _unowned(
        work.rd_size)  # fmt: skip
    rd_range, rd_valid = _unowned(work.rd_range), _unowned(work.rd_valid)
    readings = Readings(rd_t, rd_bearing, rd_size, rd_range, rd_valid)
    for i in range(n):
        x, y, h = pose[i, 0], pose[i, 1], pose[i, 2]
        ri = radius[i]
        a = load(RobotAcc, acc, i)
        key = keys[i]
        # --- sensing: every body and wall near, the rule's pick
        rr_gap, ro_gap = np.inf, np.inf
        pick, pick_dx, pick_dy, pick_range, pick_size, pick_r = -1, 0.0, 0.0, np.inf, np.nan, 0.0
        best = np.inf
        w = 0
        q0, q1 = nbr[i], nbr[i + 1]
        for q in range(q0, q1):
            j = ids_v[q]
            if j < nb:
                dx, dy = bx[j] - x, by[j] - y
                rj = br[j]
                lim = horizon + ri + rj
                d2 = dx * dx + dy * dy
                if d2 > lim * lim:
                    continue
                gap = np.sqrt(d2) - rj - ri  # the picked one's range is recomputed exactly
                if j < n:
                    rr_gap = min(rr_gap, gap)
                else:
                    ro_gap = min(ro_gap, gap)
            else:
                w = j - nb
                px, py = segment_nearest(x, y, walls[w, 0], walls[w, 1], walls[w, 2], walls[w, 3])
                dx, dy = px - x, py - y
                gap = range_to_surface(dx, dy, 0.0) - ri
                if gap > horizon:
                    continue
                ro_gap = min(ro_gap, gap)
                rj = -1.0
            ident = j
            if not st.avoid or gap > st.reach:
                continue
            size = np.nan
            if by_size:
                if rj >= 0.0:
                    size = apparent_size(gap + ri, rj)
                else:
                    size = subtended(x, y, walls[w, 0], walls[w, 1], walls[w, 2], walls[w, 3])
                if sigma > 0.0:
                    c = np.uint64(k) * n_count + np.uint64(ident)
                    size += SQRT2 * sigma * normal(key ^ SIZE_SALT, c)
            perceived = unit_perceived_range(rec, gap, size)
            if not perceived <= st.reach:
                continue
            if st.selection == SELECT_NEAREST:
                score = perceived
            elif st.selection == SELECT_LARGEST:
                score = -size
            else:  # time to contact from the size's growth since the last step
                score = np.inf
                for s_ in range(TTC_SLOTS):
                    if ttc_id[i, s_] == ident:
                        grow = (size - ttc_size[i, s_]) / dt
                        if grow > 0.0:
                            score = size / grow
                        break
                if not score < np.inf:  # not closing (or first seen): not a threat, no reading
                    continue
            if pick < 0 or score < best:
                best, pick = score, ident
                pick_dx, pick_dy, pick_range, pick_size, pick_r = dx, dy, gap, size, rj
        if ttc and st.avoid:  # remember this step's candidates' sizes (a second pass)
            _ttc_remember(i, x, y, ri, key, k, n_count, sigma, ids_v, q0, q1, bx, by, br, walls,
                          nb, st, ttc_id, ttc_size, horizon)  # fmt: skip
        # --- the reading the unit gets (the one-robot engine's one row)
        rd_valid[0] = pick >= 0
        rd_t[0] = t
        if pick >= 0 and (by_size or not range_decided(pick_range, pick_r, ri, radii)):
            # the sensor's range as the one-robot engine takes it (np.hypot), where the scan's
            # cheaper one (pick_range) could fall on the other side of one of the unit's radii
            pick_range = range_to_surface(pick_dx, pick_dy, max(pick_r, 0.0)) - ri
            if by_size and pick_r >= 0.0 and sigma == 0.0:
                pick_size = apparent_size(pick_range + ri, pick_r)
        rd_size[0] = pick_size
        rd_range[0] = pick_range
        rd_bearing[0] = 0.0
        if pick >= 0:
            nz = 0.0
            if sigma > 0.0:
                nz = normal(key, np.uint64(k) * n_count + np.uint64(pick))
            rd_bearing[0] = measured_bearing(pick_dx, pick_dy, h, sigma, nz)
        own = Own(h, achieved[i, 0], achieved[i, 1], dt)
        # --- follower, method, limits
        p = load(PathParams, paths, i)
        state = load(unit_state, lstate, i)
        speed_tr, turn_tr, ia, ic, _dev = track_path(
            p, wx[i], wy[i], n_wp[i], x, y, h, t, int_along[i], int_cross[i], gains, limits, dt,
            state.active, segs[i],
        )  # fmt: skip
        int_along[i], int_cross[i] = ia, ic
        active = False
        if st.avoid:
            state = unit_sense(rec, state, readings, own)
            speed, turn, active, state = unit_command(rec, state, readings, own, speed_tr,
                                                      turn_tr)  # fmt: skip
            store(lstate, i, state)
        else:
            speed, turn = speed_tr, turn_tr
        speed, turn = apply_limits(speed, turn, limits)
        # --- metrics (the state at t)
        gx, gy = goal[i, 0], goal[i, 1]
        arrived, arrival_time = a.arrived, a.arrival_time
        best_goal, best_time, dead = a.best_goal, a.best_time, a.stall_time
        if np.isfinite(gx) and not arrived:
            dg = np.sqrt((gx - x) * (gx - x) + (gy - y) * (gy - y))
            if dg <= st.goal_tolerance:
                arrived, arrival_time = True, t
            elif dg < best_goal - st.progress or not np.isfinite(best_goal):
                best_goal, best_time = dg, t
            elif t - best_time >= st.deadlock_after and not np.isfinite(dead):
                dead = t
        if arrived:
            speed, turn = 0.0, 0.0
        gap_min = min(rr_gap, ro_gap)
        touching = gap_min <= 0.0
        running = k < st.steps
        a = RobotAcc(
            min(a.rr_min, rr_gap), min(a.ro_min, ro_gap),
            a.contact_events + (touching and not a.in_contact), touching,
            a.violation_time + (dt if (gap_min < st.safety_distance and running) else 0.0),
            a.active_time + (dt if (active and running) else 0.0),
            arrived, arrival_time, travelled[i], best_goal, best_time, dead,
        )  # fmt: skip
        store(acc, i, a)
        cmd[i, 0], cmd[i, 1] = speed, turn
        active_out[i] = active
    return ids


@numba.njit(cache=True, error_model="numpy", fastmath=False, nogil=True)
def swarm_move(k, st, robots, obstacles, work):
    """The world step from ``t = k dt``: the obstacles (``sim.world.step_obstacles``), then
    every robot (``sim.world.actuate`` and the exact unicycle, as ``step_worlds`` does)."""
    n = work.pose.shape[0]
    dt = st.dt
    pose, ach = work.pose, work.achieved
    act, keys, cmd = _unowned(robots.act), _unowned(robots.keys), _unowned(work.cmd)
    prev, travelled = _unowned(work.prev_cmd), _unowned(work.travelled)
    if n > 0:  # the only robot obstacle kinds may follow are refused by the world file
        r0 = work.robot0
        r0[0, 0], r0[0, 1] = pose[0, 0], pose[0, 1]
        r0[0, 2], r0[0, 3] = ach[0, 0] * pose[0, 3], ach[0, 0] * pose[0, 4]
    step_obstacles(k * dt, dt, work.obs, work.vel, obstacles, work.robot0)
    for i in range(n):
        v_act, w_act, sl, tl = actuate(
            load(Actuator, act, i), keys[i], k, cmd[i, 0], cmd[i, 1], prev[i, 0], prev[i, 1], dt,
        )  # fmt: skip
        prev[i, 0], prev[i, 1] = sl, tl
        ach[i, 0], ach[i, 1] = v_act, w_act
        pose[i, 0], pose[i, 1], pose[i, 2], pose[i, 3], pose[i, 4] = unicycle_step(
            pose[i, 0], pose[i, 1], pose[i, 2], pose[i, 3], pose[i, 4], v_act, w_act, dt
        )
        travelled[i] += v_act * dt


@numba.njit(cache=True, error_model="numpy", fastmath=False, nogil=True)
def record_row(work, traj, row):
    """Row ``row`` of a record (S, N, 4): every robot's ``x, y, heading, active``."""
    for i in range(work.pose.shape[0]):
        traj[row, i, 0], traj[row, i, 1] = work.pose[i, 0], work.pose[i, 1]
        traj[row, i, 2], traj[row, i, 3] = work.pose[i, 2], work.active[i]


@numba.njit(cache=True, error_model="numpy", fastmath=False, nogil=True)
def swarm_kernel(st, rec, limits, gains, robots, obstacles, walls, work, traj, every):
    """Run one world for ``st.steps`` steps with a line-of-sight method (or ``none``), in place.

    ``st`` a :class:`Settings`; ``rec``, ``limits``, ``gains`` the method's
    ``LosRecord``, the robots' ``Limits`` and ``FollowerGains`` (one for all);
    ``robots`` a :class:`Robots`; ``obstacles`` an ``sim.params.Obstacles`` of one
    world (leading dimension 1); ``walls`` (W, 4) segments ``x0, y0, x1, y1`` (m);
    ``work`` a :class:`Work` (its ``acc`` holds the metrics at the end); ``traj``
    (S, N, 4) receives ``x, y, heading, active`` every ``every`` steps (S = 0:
    nothing recorded).
    """
    swarm_start(st, rec, robots, obstacles, work)
    row = 0
    ids = work.nbr_ids
    for k in range(st.steps + 1):
        ids = swarm_sense(k, st, rec, limits, gains, robots, obstacles, walls, work, ids)
        if traj.shape[0] > row and k % every == 0:
            record_row(work, traj, row)
            row += 1
        if k < st.steps:
            swarm_move(k, st, robots, obstacles, work)


@register_jitable
def _ttc_remember(i, x, y, ri, key, k, n_count, sigma, ids, q0, q1, bx, by, br, walls, nb, st,
                  ttc_id, ttc_size, horizon):  # fmt: skip
    """Store robot ``i``'s candidates' apparent sizes of step ``k`` (the ``ttc`` rule's memory):
    the first ``TTC_SLOTS`` within reach of its list ``ids[q0:q1]`` (ascending index)."""
    slot = 0
    for s_ in range(TTC_SLOTS):
        ttc_id[i, s_] = -1
    for q in range(q0, q1):
        if slot >= TTC_SLOTS:
            break
        j = ids[q]
        if j < nb:
            dx, dy = bx[j] - x, by[j] - y
            lim = horizon + ri + br[j]
            d2 = dx * dx + dy * dy
            if d2 > lim * lim:
                continue
            gap = np.sqrt(d2) - br[j] - ri  # as the scan computes it
            size = apparent_size(gap + ri, br[j])
        else:
            w = j - nb
            px, py = segment_nearest(x, y, walls[w, 0], walls[w, 1], walls[w, 2], walls[w, 3])
            gap = range_to_surface(px - x, py - y, 0.0) - ri
            size = subtended(x, y, walls[w, 0], walls[w, 1], walls[w, 2], walls[w, 3])
        if gap > st.reach:
            continue
        if sigma > 0.0:
            c = np.uint64(k) * n_count + np.uint64(j)
            size += SQRT2 * sigma * normal(key ^ SIZE_SALT, c)
        ttc_id[i, slot] = j
        ttc_size[i, slot] = size
        slot += 1


__all__ = [
    "SELECTIONS",
    "SELECT_LARGEST",
    "SELECT_NEAREST",
    "SELECT_TTC",
    "RobotAcc",
    "Robots",
    "Settings",
    "Work",
    "record_row",
    "segment_nearest",
    "subtended",
    "swarm_kernel",
    "swarm_move",
    "swarm_sense",
    "swarm_start",
]
