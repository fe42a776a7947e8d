"""Method ``vo``: a sampled velocity-obstacle method with the obstacles' velocities.

Senses each seen obstacle's relative position and velocity. Each step the
robot scores a fixed fan of candidate planar velocities (``n_speeds`` speeds
from 0 to its maximum times ``n_headings`` headings around the current one)
by ``|v - v_nom| + weight / time_to_collision(v)``, where ``v_nom`` is the
follower's nominal velocity and the time to collision is the first time the
robot moving at ``v`` would come within ``safety_distance + margin`` of an
obstacle's surface moving at its own velocity (``inf`` beyond
``time_horizon``; 0 when already inside). The best candidate is mapped to the
unicycle by ``baselines.mapping.unicycle_commands``. This is the sampling
form of RVO2's velocity obstacles without the reciprocal half: the obstacle
is assumed to keep its velocity.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from numba.extending import register_jitable
from pydantic import Field

from losavoid.experiments.baselines.mapping import nominal_xy, unicycle_command
from losavoid.methods import MethodParams, register_method


@register_method("vo", senses="position+velocity", runs_in="harness")
class VoParams(MethodParams):
    """Sampled velocity obstacles: the candidate nearest the nominal velocity, cost + w/ttc."""

    method: Literal["vo"] = "vo"
    time_horizon: Annotated[float, Field(gt=0.0, description="s")] = 5.0
    margin: Annotated[float, Field(ge=0.0, description="clearance beyond dsf, m")] = 0.1
    weight: Annotated[float, Field(ge=0.0, description="penalty weight, m")] = 1.0
    n_speeds: Annotated[int, Field(ge=2, le=20)] = 5
    n_headings: Annotated[int, Field(ge=4, le=72)] = 24

    def compiled(self) -> tuple[np.ndarray, np.ndarray]:
        """The compiled step's parameters: ``(time_horizon, margin, weight, n_headings)``, and
        the fan (4, C): speed fractions (0..1, ``n_speeds``) by heading offsets (rad,
        ``n_headings``), then the offsets' cosines and sines."""
        frac = np.linspace(0.0, 1.0, self.n_speeds)
        ang = np.linspace(-np.pi, np.pi, self.n_headings, endpoint=False)
        frac, ang = np.meshgrid(frac, ang, indexing="ij")
        cp = np.array([self.time_horizon, self.margin, self.weight, self.n_headings])
        ang = ang.ravel()
        return cp, np.ascontiguousarray(np.stack([frac.ravel(), ang, np.cos(ang), np.sin(ang)]))


@register_jitable(inline="always")
def time_to_collision(px, py, wx, wy, rho):
    """First t >= 0 with ``|p - w t| <= rho`` (s): ``p`` relative position (m), ``w`` relative
    velocity (m/s); ``inf`` if never, 0 if inside. Scalars."""
    a = wx * wx + wy * wy
    bq = px * wx + py * wy
    c = px * px + py * py - rho * rho
    if c <= 0.0:
        return 0.0
    disc = bq * bq - a * c
    if disc >= 0.0 and a > 1e-12:
        t = (bq - np.sqrt(disc)) / a
        if t >= 0.0:
            return t
    return np.inf


@register_jitable
def _fan_ttc(ux, uy, rx, ry, ovx, ovy, radius, visible, rho, horizon):
    """The earliest collision (s) of velocity ``(ux, uy)`` with a seen obstacle within the
    horizon (``inf`` if none); ``rho`` the clearance beyond each obstacle's radius (m)."""
    ttc = np.inf
    for j in range(visible.shape[0]):
        if visible[j]:
            t = time_to_collision(rx[j], ry[j], ux - ovx[j], uy - ovy[j], radius[j] + rho)
            if t <= horizon and t < ttc:
                ttc = t
    return ttc


@register_jitable
def _better(cost, index, best_cost, best):
    """Whether candidate ``index`` of cost ``cost`` replaces the best so far, as numpy's
    argmin chooses: the first nan if any, else the first lowest (ties to the lower index)."""
    if np.isnan(cost):
        return not np.isnan(best_cost) or index < best
    return not np.isnan(best_cost) and (cost < best_cost or (cost == best_cost and index < best))


@register_jitable
def vo_command(cp, fan, heading, v_nom, w_nom, rx, ry, ovx, ovy, radius, visible, kh, vmax,
               safety):  # fmt: skip
    """One robot's ``(speed, turn rate, active)`` (m/s, rad/s); the harness's compiled step.

    ``cp`` and ``fan`` as :meth:`VoParams.compiled` gives them; ``rx, ry,
    ovx, ovy, radius, visible`` (M,) each obstacle's relative position (m), velocity (m/s),
    radius (m) and whether it is seen; ``kh`` the follower's heading gain (1/s), ``vmax``
    the top speed (m/s), ``safety`` dsf (m). Unseen: the follower's commands, off.
    """
    m = visible.shape[0]
    seen = False
    for j in range(m):
        seen = seen or visible[j]
    if not seen:
        return v_nom, w_nom, False
    horizon, margin, weight, n_h = cp[0], cp[1], cp[2], int(cp[3])
    n_c = fan.shape[1]
    rho = safety + margin
    nx, ny = nominal_xy(heading, v_nom, w_nom, kh)
    best, best_x, best_y = 0, nx, ny
    best_cost = weight / _fan_ttc(nx, ny, rx, ry, ovx, ovy, radius, visible, rho, horizon)
    # Pruning (only with weight > 0, when no cost is nan): a candidate's cost is at least its
    # distance to the nominal velocity, so one whose distance cannot beat the best cost so
    # far is skipped before its time to collision (and its heading's sine and cosine) is
    # computed. The argmin is numpy's, whatever the order of the visits: the first lowest
    # cost (ties to the lower index), or the first nan.
    prune = weight > 0.0
    if prune and best_cost <= 0.0:
        return v_nom, w_nom, False  # the nominal velocity is safe: nothing is lower
    if prune and np.isinf(best_cost) and np.isfinite(nx + ny + heading + vmax):
        # Inside an obstacle's clearance (the nominal velocity's time to collision is 0): so
        # is every candidate's, every cost is inf, and the argmin keeps the first, the
        # nominal velocity. (The fan would score all of them for nothing.)
        for j in range(m):
            if visible[j]:
                r = radius[j] + rho
                if rx[j] * rx[j] + ry[j] * ry[j] - r * r <= 0.0:  # time_to_collision's c
                    return v_nom, w_nom, False
    n2 = nx * nx + ny * ny
    ch, sh = np.cos(heading), np.sin(heading)
    px, py = (
        nx * ch + ny * sh,
        ny * ch - nx * sh,
    )  # the nominal velocity in the body frame
    n_s = n_c // n_h
    # Speed 0 (the fan's first row, ``VoParams.compiled``) is one velocity under every
    # heading: the same cost, so only the first, candidate 1 (heading 0), can win. It is
    # scored once, here, and the rows below start at speed 1.
    zero_row = 1 if fan[0, 0] == 0.0 else 0
    if zero_row:
        ttc0 = _fan_ttc(0.0, 0.0, rx, ry, ovx, ovy, radius, visible, rho, horizon)
        cost = np.sqrt(nx * nx + ny * ny) + weight / ttc0
        if _better(cost, 1, best_cost, best):
            head = heading + fan[1, 0]
            best, best_cost = 1, cost
            best_x, best_y = vmax * fan[0, 0] * np.cos(head), vmax * fan[0, 0] * np.sin(head)
    # With pruning, the fan's headings are visited outwards from the one nearest the nominal
    # velocity's, on both sides. The distance from the nominal velocity of any speed along
    # heading d is at least n sin(angle) (n if the angle is beyond 90 degrees), which grows
    # along each side: once it cannot beat the best cost, that side's remaining headings
    # are skipped. Without pruning every candidate in turn. Each heading is visited once
    # (its sine and cosine computed on its first candidate past the bound).
    col = 0
    if prune:
        col = int(np.rint((np.arctan2(py, px) + np.pi) * n_h / (2.0 * np.pi))) % n_h
    open_plus, open_minus = True, True
    for it in range(n_h):
        if prune:
            delta = (it + 1) // 2  # 0, 1, 1, 2, 2, ...: col, col + 1, col - 1, ...
            side = it % 2  # 1: the + side, 0: the - side (delta 0 on side 0)
            if not (open_plus if side == 1 else open_minus):
                continue
            d = (col + delta) % n_h if side == 1 else (col - delta) % n_h
            cr = fan[2, d] * px + fan[3, d] * py  # n cos(angle)
            col_b2 = n2 - cr * cr if cr > 0.0 else n2
            bound = best_cost + 1e-9
            if col_b2 > bound * bound + 1e-10:
                if side == 1 or delta == 0:
                    open_plus = False
                if side == 0:
                    open_minus = False
                continue
        else:
            d = it
        known, cos_d, sin_d = False, 0.0, 0.0
        for row in range(zero_row, n_s):
            c = row * n_h + d  # fan candidate c is candidate c + 1 of the argmin
            spd = vmax * fan[0, c]
            if prune:
                # |u - u_nom|^2 from the fan's angle table, with a margin above its rounding
                lb2 = spd * spd + n2 - 2.0 * spd * (fan[2, d] * px + fan[3, d] * py)
                bound = best_cost + 1e-9
                if lb2 > bound * bound + 1e-10:
                    continue
            if not known:
                head = heading + fan[1, d]
                cos_d, sin_d, known = np.cos(head), np.sin(head), True
            ux, uy = spd * cos_d, spd * sin_d
            ex, ey = ux - nx, uy - ny
            dist = np.sqrt(ex * ex + ey * ey)
            if prune and (dist > best_cost or (dist == best_cost and c + 1 > best)):
                continue
            cost = dist + weight / _fan_ttc(ux, uy, rx, ry, ovx, ovy, radius, visible, rho, horizon)
            if _better(cost, c + 1, best_cost, best):
                best, best_cost, best_x, best_y = c + 1, cost, ux, uy
    if best == 0:
        return v_nom, w_nom, False
    v, w = unicycle_command(best_x, best_y, heading, kh)
    return v, w, True
