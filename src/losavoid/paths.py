"""Reference paths and the tracking errors a path follower needs.

A path is given to the hot path as a :class:`PathParams` record (kind code,
cruise speed and the kind's geometry, by name) plus a padded polyline for
``waypoints``, so that the same functions serve one robot
in real time and a batch in the compiled engine. Every error function returns

    (e_along, e_cross, path_heading, curvature, feedforward_speed)

* ``e_along`` (m): desired arc length at time t minus the robot's; positive
  means the robot lags the desired point. The desired point starts at the
  projection of the robot's start and moves at the cruise speed.
* ``e_cross`` (m): signed distance from the path, positive when the robot is
  to the LEFT of the direction of travel.
* ``path_heading`` (rad): direction of travel at the closest point.
* ``curvature`` (1/m): signed, counter-clockwise positive.
* ``feedforward_speed`` (m/s): cruise speed, 0 once the desired point has
  reached the end of a finite path.

``abs(e_cross)`` is the deviation from the path used by the metrics.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable

from losavoid.geometry import HALF_PI, wrap_angle

PATH_NONE = 0
PATH_LINE = 1
PATH_CIRCLE = 2
PATH_WAYPOINTS = 3
PATH_KINDS = {
    "none": PATH_NONE,
    "line": PATH_LINE,
    "circle": PATH_CIRCLE,
    "waypoints": PATH_WAYPOINTS,
}


class PathParams(NamedTuple):
    """A path for the follower (read by :func:`path_errors`); fields a kind does not use are 0.

    * ``line``: through ``(x0, y0)`` with direction ``heading``; the desired
      point starts at arc ``s0`` (the projection of the robot's start);
    * ``circle``: centre ``(x0, y0)``, ``radius``, ``direction`` (+1 ccw, -1
      cw), entered at angle ``phase0``;
    * ``waypoints``: arc ``s0`` at t = 0 and total ``length`` of the polyline
      (the points themselves travel beside the record, as ``wx, wy, n_points``).
    """

    kind: int  # PATH_* code
    cruise: float  # m/s: speed of the desired point
    x0: float = 0.0  # m: line start or circle centre
    y0: float = 0.0  # m
    heading: float = 0.0  # rad: line direction
    s0: float = 0.0  # m: arc of the desired point at t = 0
    radius: float = 0.0  # m
    direction: float = 0.0  # +1 ccw, -1 cw
    phase0: float = 0.0  # rad
    length: float = 0.0  # m


@register_jitable
def line_errors(params, x, y, t, cruise):
    """Errors for an infinite line through (x0, y0) with direction ``heading`` (rad)."""
    x0, y0, th, s0 = params.x0, params.y0, params.heading, params.s0
    c, s = np.cos(th), np.sin(th)
    dx, dy = x - x0, y - y0
    along = dx * c + dy * s
    cross = -dx * s + dy * c
    e_along = s0 + cruise * t - along
    return e_along, cross, th + 0.0 * x, 0.0 * x, cruise + 0.0 * x


@register_jitable
def circle_errors(params, x, y, t, cruise):
    """Errors for a circle (centre, radius m, direction +1 ccw / -1 cw) entered at ``phase0``."""
    cx, cy, r = params.x0, params.y0, params.radius
    direction, phase0 = params.direction, params.phase0
    dx, dy = x - cx, y - cy
    rho = np.hypot(dx, dy)
    phi = np.arctan2(dy, dx)
    phi_d = phase0 + direction * cruise * t / r
    e_along = r * direction * wrap_angle(phi_d - phi)
    e_cross = direction * (r - rho)
    heading = phi + direction * HALF_PI
    return e_along, e_cross, heading, direction / r + 0.0 * x, cruise + 0.0 * x


@register_jitable(inline="always")
def _segment(wx, wy, j):
    """Segment ``j`` of a polyline: its length (m) and unit direction."""
    sx, sy = wx[j + 1] - wx[j], wy[j + 1] - wy[j]
    seg = np.sqrt(sx * sx + sy * sy)  # metres: no overflow, so no hypot
    return seg, sx / seg, sy / seg


@register_jitable
def segment_table(wx, wy, n_points):
    """(n_points - 1, 4) per segment of the polyline: length (m), unit direction ``ux, uy``,
    heading (rad): what :func:`waypoint_errors` computes each step, computed once (the same
    operations, so the same bits). Pass it as ``segs`` when the polyline stays fixed."""
    out = np.zeros((max(n_points - 1, 0), 4))
    for j in range(n_points - 1):
        seg, ux, uy = _segment(wx, wy, j)
        out[j, 0], out[j, 1], out[j, 2], out[j, 3] = seg, ux, uy, np.arctan2(uy, ux)
    return out


@register_jitable
def waypoint_errors(params, wx, wy, n_points, x, y, t, cruise, segs=None):
    """Errors for the polyline ``wx[:n_points], wy[:n_points]`` (m), scalar robot state.

    The closest segment wins; past the last point the along-track error keeps
    counting so the robot stops at the end. Outside a corner both segments are
    closest at their shared point; such ties (to 1e-12, relative) go to the
    earlier segment, so rounding (numpy here, compiled code in the engine) never
    decides which segment the robot follows. ``segs`` the polyline's
    :func:`segment_table` (None: computed here; the same result either way).
    """
    s0, length = params.s0, params.length
    best = np.inf
    arc = 0.0
    e_cross = 0.0
    best_ux, best_uy = 1.0, 0.0
    best_j = -1
    seg_start = 0.0
    last = n_points - 2
    for j in range(n_points - 1):
        ax, ay = wx[j], wy[j]
        if segs is None:
            seg, ux, uy = _segment(wx, wy, j)
        else:
            seg, ux, uy = segs[j, 0], segs[j, 1], segs[j, 2]
        dx, dy = x - ax, y - ay
        a = dx * ux + dy * uy
        a_clamped = min(max(a, 0.0), seg)
        if j == last:
            a_clamped = max(a, 0.0)  # beyond the end: keep the overshoot
        px, py = dx - a_clamped * ux, dy - a_clamped * uy
        dist2 = px * px + py * py  # squared: the same order, no square root
        if dist2 < best * (1.0 - 1e-12) - 1e-24:  # strictly closer, beyond rounding
            best = dist2
            arc = seg_start + a_clamped
            e_cross = -dx * uy + dy * ux
            best_ux, best_uy = ux, uy
            best_j = j
        seg_start += seg
    if segs is None or best_j < 0:  # noqa: SIM108 (numba prunes this branch on None)
        heading = np.arctan2(best_uy, best_ux)  # of the closest segment only
    else:
        heading = segs[best_j, 3]
    s_d = min(s0 + cruise * t, length)
    ff = cruise if s0 + cruise * t < length else 0.0
    return s_d - arc, e_cross, heading, 0.0, ff


@register_jitable
def hold_course_errors(heading, cruise):
    """``path: none``: no tracking error; the follower commands cruise speed, zero turn rate."""
    z = 0.0 * heading
    return z, z, heading, z, cruise + z


@register_jitable(inline="always")
def path_errors(path, wx, wy, n_points, x, y, heading, t, segs=None):
    """Dispatch on ``path.kind`` (a :class:`PathParams`); see the module docstring for outputs.

    ``segs``: the polyline's :func:`segment_table` for ``waypoints`` (None: computed each call)."""
    kind, cruise = path.kind, path.cruise
    if kind == PATH_LINE:
        return line_errors(path, x, y, t, cruise)
    if kind == PATH_CIRCLE:
        return circle_errors(path, x, y, t, cruise)
    if kind == PATH_WAYPOINTS:
        return waypoint_errors(path, wx, wy, n_points, x, y, t, cruise, segs)
    return hold_course_errors(heading, cruise)


def path_polyline(
    path: PathParams, wx: np.ndarray, wy: np.ndarray, extent: float = 20.0
) -> np.ndarray:
    """Points (N, 2) to draw a path (m); lines are drawn ``extent`` metres past their start."""
    if path.kind == PATH_LINE:
        s = np.linspace(-0.1 * extent, extent, 2)
        return np.column_stack(
            [path.x0 + s * np.cos(path.heading), path.y0 + s * np.sin(path.heading)]
        )
    if path.kind == PATH_CIRCLE:
        a = np.linspace(0.0, 2.0 * np.pi, 361)
        return np.column_stack(
            [path.x0 + path.radius * np.cos(a), path.y0 + path.radius * np.sin(a)]
        )
    if path.kind == PATH_WAYPOINTS:
        return np.column_stack([wx, wy])
    return np.empty((0, 2))
