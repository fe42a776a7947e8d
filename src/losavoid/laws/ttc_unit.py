"""``los-ttc`` as a compiled method unit: the tracker and the law in scalar, jitable form.

The law :mod:`losavoid.laws.los_ttc` describes (trigger on the predicted miss
of the follower's velocity, side latched, the candidate velocity nearest the
nominal one whose predicted miss clears) on the tracker of
:mod:`losavoid.laws.camera_track` (``track_one``), with the track and the latch
in the unit's state, so the engine's kernel compiles it and a robot's
``Supervisor`` calls the very same functions with Python floats.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable

from losavoid.geometry import wrap_angle
from losavoid.laws.camera_track import track_one
from losavoid.methods import MethodUnit

SIDE_BEHIND, SIDE_LOS_RATE = 0, 1


class TtcRecord(NamedTuple):
    """``los-ttc``'s parameters (SI units) and the robot's limits it plans with."""

    detection_radius: float
    r0: float  # m: the size prior's radius
    sigma: float  # rad: the bearing noise the tracker assumes
    accel_noise: float
    init_speed_sigma: float
    lost_after: float
    max_range: float
    clearance: float
    release_clearance: float
    horizon: float
    side_band: float
    crossing_speed: float
    side_memory: float
    side_rule: int
    linger_weight: float
    heading_gain: float
    min_readings: int
    n_headings: int
    n_speeds: int
    speed_max: float  # m/s
    turn_limit: float  # rad/s
    follower_heading_gain: float  # 1/s: maps the follower's turn rate to a direction
    velocity_margin: float  # standard deviations of the obstacle's velocity a command must clear
    switch_weight: float  # cost of a change from the last step's chosen velocity, per (m/s)^2


class TtcState(NamedTuple):
    """The tracker (relative position, obstacle velocity, covariance) and the latch, per robot."""

    px: float = 0.0
    py: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    p00: float = 1.0
    p01: float = 0.0
    p02: float = 0.0
    p03: float = 0.0
    p11: float = 1.0
    p12: float = 0.0
    p13: float = 0.0
    p22: float = 1.0
    p23: float = 0.0
    p33: float = 1.0
    alive: bool = False
    age: float = 0.0
    readings: int = 0
    ux: float = 0.0  # m/s: the robot's own velocity at the last step
    uy: float = 0.0
    v_cmd: float = 0.0  # m/s: the last commanded speed (own speed when odometry gives none)
    active: bool = False
    side: float = 1.0
    off_time: float = np.inf  # s since avoidance was last on
    eta: float = 0.0
    t_last: float = -np.inf  # s: the time of the last step's readings
    chosen_x: float = 0.0  # m/s: the velocity the law chose at the last step (world frame)
    chosen_y: float = 0.0


@register_jitable
def _cov(s):
    P = np.empty((4, 4))
    P[0, 0], P[0, 1], P[0, 2], P[0, 3] = s.p00, s.p01, s.p02, s.p03
    P[1, 1], P[1, 2], P[1, 3] = s.p11, s.p12, s.p13
    P[2, 2], P[2, 3], P[3, 3] = s.p22, s.p23, s.p33
    for i in range(4):
        for j in range(i):
            P[i, j] = P[j, i]
    return P


@register_jitable
def _with(s, x0, x1, x2, x3, P, alive, age, readings, ux, uy, t_last):
    return TtcState(
        x0, x1, x2, x3, P[0, 0], P[0, 1], P[0, 2], P[0, 3], P[1, 1], P[1, 2], P[1, 3], P[2, 2],
        P[2, 3], P[3, 3], alive, age, readings, ux, uy, s.v_cmd, s.active, s.side, s.off_time,
        s.eta, t_last, s.chosen_x, s.chosen_y,
    )  # fmt: skip


@register_jitable
def ttc_init(rec):
    return TtcState(
        0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0, False, 0.0, 0,
        0.0, 0.0, 0.0, False, 1.0, np.inf, 0.0, -np.inf, 0.0, 0.0,
    )  # fmt: skip


@register_jitable
def ttc_reach(rec):
    return rec.detection_radius, rec.detection_radius, rec.detection_radius


@register_jitable
def ttc_perceived_range(rec, rng, size):
    return rng  # the camera sees an obstacle within the sensing range (the harness's rule)


@register_jitable
def ttc_uses_size(rec):
    return True


@register_jitable
def ttc_track(rec, s, seen, lam, size, dt):
    """One step of the tracker (``camera_track.track_one``) on the state's track."""
    x = np.array([s.px, s.py, s.vx, s.vy])
    return track_one(
        rec.r0, rec.sigma, rec.accel_noise, rec.init_speed_sigma, rec.lost_after,
        rec.max_range, x, _cov(s), s.alive, s.age, s.readings, s.ux, s.uy, seen, lam, size, dt,
    )  # fmt: skip


@register_jitable
def _pick(readings):
    """The valid reading with a finite bearing and size that looks largest (-1: none)."""
    pick, best = -1, -np.inf
    for j in range(len(readings.valid)):
        ok = readings.valid[j] and np.isfinite(readings.bearing[j])
        if ok and np.isfinite(readings.size[j]) and readings.size[j] > best:
            pick, best = j, readings.size[j]
    return pick


@register_jitable
def _own_speed(state, own):
    return own.speed if np.isfinite(own.speed) else state.v_cmd


@register_jitable
def ttc_sense(rec, state, readings, own):
    """The tracker folds in this step's reading (lambda = heading + bearing)."""
    j = _pick(readings)
    seen = j >= 0
    lam = own.heading + (readings.bearing[j] if seen else 0.0)
    size = readings.size[j] if seen else 0.0
    # the time since the last step from the readings' stamps (a robot's loop may run at
    # another rate than the scenario's dt), else the control period
    t_now = readings.t[0] if len(readings.t) > 0 else np.nan
    dt = own.dt
    if np.isfinite(t_now) and np.isfinite(state.t_last) and 0.0 < t_now - state.t_last < 1.0:
        dt = t_now - state.t_last
    x, P, alive, age, n = ttc_track(rec, state, seen, lam, size, dt)
    v = _own_speed(state, own)
    ux, uy = v * np.cos(own.heading), v * np.sin(own.heading)
    return _with(state, x[0], x[1], x[2], x[3], P, alive, age, n, ux, uy, t_now)


@register_jitable
def miss_after_turn(px, py, wnx, wny, wx, wy, t_turn, horizon):
    """(closest distance, side) within ``horizon``: ``w_now`` for ``t_turn`` s, then ``w``."""
    t_turn = min(t_turn, horizon)
    ww = wnx * wnx + wny * wny
    t1 = min(max(-(px * wnx + py * wny) / max(ww, 1e-12), 0.0), t_turn)
    d1 = np.hypot(px + wnx * t1, py + wny * t1)
    qx, qy = px + wnx * t_turn, py + wny * t_turn
    h2 = horizon - t_turn
    ww2 = wx * wx + wy * wy
    t2 = min(max(-(qx * wx + qy * wy) / max(ww2, 1e-12), 0.0), h2)
    d2 = np.hypot(qx + wx * t2, qy + wy * t2)
    side = 1.0 if qx * wy - qy * wx >= 0.0 else -1.0
    return min(d1, d2), side


@register_jitable
def velocity_hypotheses(vx, vy, p22, p23, p33, k):
    """(5, 2): the obstacle velocity estimate and it moved ``k`` standard deviations both ways
    along each principal axis of its covariance ``[[p22, p23], [p23, p33]]`` ((m/s)^2)."""
    out = np.empty((5, 2))
    out[0, 0], out[0, 1] = vx, vy
    tr, det = p22 + p33, p22 * p33 - p23 * p23
    disc = np.sqrt(max(0.25 * tr * tr - det, 0.0))
    l1, l2 = max(0.5 * tr + disc, 0.0), max(0.5 * tr - disc, 0.0)
    if abs(p23) > 1e-12:
        ex, ey = l1 - p33, p23
    elif p22 >= p33:
        ex, ey = 1.0, 0.0
    else:
        ex, ey = 0.0, 1.0
    n = max(np.hypot(ex, ey), 1e-12)
    ex, ey = ex / n, ey / n
    a, b = k * np.sqrt(l1), k * np.sqrt(l2)
    out[1, 0], out[1, 1] = vx + a * ex, vy + a * ey
    out[2, 0], out[2, 1] = vx - a * ex, vy - a * ey
    out[3, 0], out[3, 1] = vx - b * ey, vy + b * ex
    out[4, 0], out[4, 1] = vx + b * ey, vy - b * ex
    return out


@register_jitable
def _miss(px, py, wx, wy, horizon):
    ww = wx * wx + wy * wy
    t = min(max(-(px * wx + py * wy) / max(ww, 1e-12), 0.0), horizon)
    side = 1.0 if px * wy - py * wx >= 0.0 else -1.0
    return np.hypot(px + wx * t, py + wy * t), side


@register_jitable
def ttc_command(rec, state, readings, own, speed_tr, turn_tr):
    """The law of ``laws.los_ttc`` (its module docstring) on this step's track."""
    psi = own.heading
    v_own = _own_speed(state, own)
    valid = state.alive and state.readings >= rec.min_readings
    px, py, vox, voy = state.px, state.py, state.vx, state.vy
    aim = psi + turn_tr / max(rec.follower_heading_gain, 1e-9)
    unx, uny = speed_tr * np.cos(aim), speed_tr * np.sin(aim)
    uox, uoy = v_own * np.cos(psi), v_own * np.sin(psi)
    hyp = velocity_hypotheses(vox, voy, state.p22, state.p23, state.p33, rec.velocity_margin)
    n_h = 5 if rec.velocity_margin > 0.0 else 1
    d_nom = np.inf  # the nominal command's miss, for every likely obstacle velocity
    for h in range(n_h):
        d_h, _s = _miss(px, py, hyp[h, 0] - unx, hyp[h, 1] - uny, rec.horizon)
        d_nom = min(d_nom, d_h)
    d_now, side_now = _miss(px, py, vox - uox, voy - uoy, rec.horizon)
    m_signed = side_now * d_now
    active = valid and (d_nom < rec.clearance or (state.active and d_nom < rec.release_clearance))
    starting = active and not state.active
    big = 1e9
    n_c = 1 + rec.n_speeds * rec.n_headings
    cost_l, cost_r = big, big
    reach_l, reach_r = 0.0, 0.0  # the largest miss of a command on each side
    best_u = (unx, uny)
    # pass 1: every candidate's miss, side and cost (for the side by cost), pass 2: the pick
    cand = np.empty((n_c, 5))  # ux, uy, dmin, side, cost
    for c in range(n_c):
        if c == 0:
            cx, cy = unx, uny
        else:
            i_s, i_a = (c - 1) // rec.n_headings, (c - 1) % rec.n_headings
            frac = i_s / (rec.n_speeds - 1)
            ang = -np.pi + 2.0 * np.pi * i_a / rec.n_headings
            spd = rec.speed_max * frac
            cx, cy = spd * np.cos(psi + ang), spd * np.sin(psi + ang)
        turn = abs(wrap_angle(np.arctan2(cy, cx) - psi))
        moving = np.hypot(cx, cy) > 1e-9
        t_turn = turn / rec.turn_limit + 0.5 / rec.heading_gain if moving else 0.0
        dmin, side_c = miss_after_turn(
            px, py, vox - uox, voy - uoy, vox - cx, voy - cy, t_turn, rec.horizon
        )
        for h in range(1, n_h):  # the command must clear every likely obstacle velocity
            hx, hy = hyp[h, 0], hyp[h, 1]
            d_h, _sh = miss_after_turn(px, py, hx - uox, hy - uoy, hx - cx, hy - cy, t_turn,
                                       rec.horizon)  # fmt: skip
            dmin = min(dmin, d_h)
        dxn, dyn = cx - unx, cy - uny
        linger = rec.linger_weight / max(np.hypot(vox - cx, voy - cy), 1e-3)
        cost = dxn * dxn + dyn * dyn + linger
        if state.active:  # keep to the last step's choice: a noisy track must not flip it
            sx, sy = cx - state.chosen_x, cy - state.chosen_y
            cost += rec.switch_weight * (sx * sx + sy * sy)
        cand[c, 0], cand[c, 1], cand[c, 2], cand[c, 3], cand[c, 4] = cx, cy, dmin, side_c, cost
        if side_c > 0:
            reach_l = max(reach_l, dmin)
        else:
            reach_r = max(reach_r, dmin)
        if dmin >= rec.clearance:
            if side_c > 0 and cost < cost_l:
                cost_l = cost
            if side_c < 0 and cost < cost_r:
                cost_r = cost
    if cost_l < big or cost_r < big:
        by_cost = 1.0 if cost_l <= cost_r else -1.0
    else:  # no command clears yet: the side where the largest miss is within reach
        by_cost = 1.0 if reach_l >= reach_r else -1.0
    by_rate = 1.0 if m_signed >= 0.0 else -1.0
    sn, cs = np.sin(psi), np.cos(psi)
    lateral = -vox * sn + voy * cs
    lateral_sd = np.sqrt(max(state.p22 * sn * sn - 2.0 * state.p23 * sn * cs + state.p33 * cs * cs,
                             0.0))  # fmt: skip
    behind = -1.0 if lateral < 0.0 else 1.0
    # crossing: across the course faster than crossing_speed by velocity_margin sd (a head-on
    # obstacle's early, noisy velocity is no crossing)
    crossing = abs(lateral) > rec.crossing_speed + rec.velocity_margin * lateral_sd
    collision = abs(m_signed) < rec.side_band
    # the LOS-rate side is known only when every likely obstacle velocity gives the same one;
    # else the obstacle passes on the side it is seen on (the least turn for a slow one)
    sure = True
    for h in range(1, n_h):
        _d, side_h = _miss(px, py, hyp[h, 0] - uox, hyp[h, 1] - uoy, rec.horizon)
        sure = sure and side_h == side_now
    # the side it is seen on, in the candidates' sign: one behind approaches moving forward,
    # so it stays on the side it is seen on with the other sign (sin 2 beta: both at once)
    bearing = wrap_angle(np.arctan2(py, px) - psi)
    by_bearing = 1.0 if np.sin(2.0 * bearing) >= 0.0 else -1.0
    by_rate = by_rate if sure else by_bearing
    if rec.side_rule == SIDE_BEHIND:
        pick_side = behind if crossing else (by_cost if (collision and sure) else by_rate)
    else:
        pick_side = by_rate if not collision else (behind if crossing else by_cost)
    side = pick_side if (starting and state.off_time > rec.side_memory) else state.side
    best_score, j = np.inf, 0
    for c in range(n_c):
        ok = cand[c, 2] >= rec.clearance and cand[c, 3] == side
        # none clears: the largest miss, on the latched side first (a side kept, not flipped)
        other = 0.0 if cand[c, 3] == side else big
        score = cand[c, 4] if ok else big + other + 1e3 * (rec.clearance - cand[c, 2])
        if score < best_score:
            best_score, j = score, c
    best_u = (cand[j, 0], cand[j, 1])
    if active:
        norm = np.hypot(best_u[0], best_u[1])
        e = wrap_angle(np.arctan2(best_u[1], best_u[0]) - psi) if norm > 1e-9 else 0.0
        speed, turn_rate = norm * max(np.cos(e), 0.0), rec.heading_gain * e
    else:
        speed, turn_rate = speed_tr, turn_tr
    off_time = 0.0 if active else state.off_time + own.dt
    new = TtcState(
        state.px, state.py, state.vx, state.vy, state.p00, state.p01, state.p02, state.p03,
        state.p11, state.p12, state.p13, state.p22, state.p23, state.p33, state.alive, state.age,
        state.readings, state.ux, state.uy, speed, active, side, off_time, 0.0, state.t_last,
        best_u[0], best_u[1],
    )  # fmt: skip
    return speed, turn_rate, active, new


TTC_UNIT = MethodUnit(
    name="los-ttc",
    record=TtcRecord,
    state=TtcState,
    init_state=ttc_init,
    sense=ttc_sense,
    command=ttc_command,
    reach=ttc_reach,
    perceived_range=ttc_perceived_range,
    uses_size=ttc_uses_size,
    quiet_when_blind=False,
)

__all__ = [
    "TTC_UNIT",
    "TtcRecord",
    "TtcState",
    "miss_after_turn",
    "ttc_command",
    "ttc_sense",
    "velocity_hypotheses",
]
