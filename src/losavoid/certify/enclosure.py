"""One cell's one-step enclosure for the reachability certificate: a box plus support lines.

Model (SI units, radians, CCW positive), avoidance active while ``d <= R``::

    d'   = -Vr sin(eta) + w1
    eta' = omega + (-Vr cos(eta) + w2) / d
    omega in [sat(-k wrap(eta) - b) - dpsi, sat(-k wrap(eta) + b) + dpsi]

with ``|w| <= Vo`` (a disc: any obstacle heading), ``Vr in [Vr_min, Vr_max]`` (one speed in
both equations), ``sat`` the clip to ``+-turn_rate_limit`` and ``wrap`` to ``[-pi, pi)``: the law
jumps from ``-turn_rate_limit`` to ``+turn_rate_limit`` where ``eta`` crosses ``+-pi``.

The enclosure of every trajectory from a cell over one abstraction step is a convex polygon:
the intersection of half-planes ``n . (d, eta) <= h(n)``. Four are the box faces, moved by face
lifting (below); the others are *support lines* whose normals are chosen per cell:

* four diagonals ``n = (+-1, +-d_c)``, where ``d_c`` is the cell's centre: they cut the corners
  that a box adds to the obstacle's disc (in ``(d, d eta)`` the disc stays a disc, and the
  octagon around it loses a fraction 0.08 of its radius instead of the square's 0.41);
* two normals to the robot-speed direction ``(sin eta_c, cos eta_c / d_c)``: along them the
  speed's effect nearly cancels, so the polygon keeps ``Vr`` one variable in both equations
  instead of letting the adversary pick ``Vr_max`` for ``d`` and ``Vr_min`` for ``eta``.

Each support value moves with the largest rate of ``n . f`` over the sub-step's swept box and
all controls: exact over the disc (``Vo |(n_d, n_eta / d)|``), exact in ``Vr`` (the rate is
linear in it), interval bounds for ``sin``, ``cos`` and the law. Box faces use the sharper
face-lifting bounds, with the law's contraction kept by the exact solution of the linear
comparison system (see :func:`_eta_faces`). Every bound is monotone in ``Vo``.

The wrap guard. Where the swept ``eta`` range of a sub-step contains ``+-pi`` (mod 2 pi), the
law takes both branches, so ``omega`` is bounded by ``[sat(-k pi - b), sat(k pi + b)]`` and the
linear comparison is not used; elsewhere the range is shifted to the branch it lies on. So the
enclosures stay sound for slow-turning robots, where ``eta`` reaches ``pi`` at distances above
``dsf`` (the *crossing radius* ``(Vr_max + Vo) / (min(k pi - b, turn_rate_limit) - dpsi)``, see
:func:`crossing_radius`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

import losavoid.sim.jitcache  # noqa: F401  (numba cache stamped with all of losavoid's sources)

TWO_PI = 2.0 * math.pi
N_SUPPORT = 6  # support lines per cell besides the four box faces


class ReachModel(NamedTuple):
    """The model bounds the enclosure kernels read (SI units), defined once, passed as a record.

    gain: k (1/s); tracking: b (rad/s); turn_error: dpsi (rad/s); turn_limit: saturation
    (rad/s); speed_min, speed_max: Vr range (m/s); obstacle_speed: Vo (m/s); radius: R (m);
    d_floor: lowest d of the grid (m); substep: face-lifting sub-step (s); wrap_guard: model
    the law's jump at eta = +-pi (True) or bound it on unwrapped angles (False, unsound, kept
    only so that tests can show the difference).
    """

    gain: float
    tracking: float
    turn_error: float
    turn_limit: float
    speed_min: float
    speed_max: float
    obstacle_speed: float
    radius: float
    d_floor: float
    substep: float
    wrap_guard: bool


def crossing_radius(m: ReachModel) -> float:
    """Largest d (m) at which eta can increase through +-pi: ``(Vr_max + Vo)/(w_pi - dpsi)``.

    ``w_pi = -sat(-k pi + b) = min(k pi - b, turn_rate_limit)`` is the law's turn away at
    ``eta = pi`` against the follower's worst ``b``: the saturated ``turn_rate_limit`` when the
    gain is high enough, ``k pi - b`` when it is not (a low gain never saturates there). It
    must beat the geometric rate ``(Vr cos(pi) ... )/d <= (Vr_max + Vo)/d`` for eta to stay
    below ``pi`` (the solver's test, :func:`_branch`); eta cannot decrease through ``-pi`` while
    ``Vr_min > Vo`` (both terms push it up there). Infinite when ``w_pi <= dpsi``.
    """
    w_pi = -min(max(-m.gain * math.pi + m.tracking, -m.turn_limit), m.turn_limit)
    slack = w_pi - m.turn_error
    return math.inf if slack <= 0.0 else (m.speed_max + m.obstacle_speed) / slack


# ------------------------------------------------------------------ interval helpers


@numba.njit(cache=True, inline="always")
def _sin_range(a, b):
    """Exact (min, max) of sin over [a, b] (rad)."""
    if b - a >= TWO_PI:
        return -1.0, 1.0
    sa, sb = math.sin(a), math.sin(b)
    lo, hi = min(sa, sb), max(sa, sb)
    n = math.ceil((a - 0.5 * math.pi) / TWO_PI)
    if 0.5 * math.pi + TWO_PI * n <= b:
        hi = 1.0
    n = math.ceil((a + 0.5 * math.pi) / TWO_PI)
    if -0.5 * math.pi + TWO_PI * n <= b:
        lo = -1.0
    return lo, hi


@numba.njit(cache=True, inline="always")
def _cos_range(a, b):
    """Exact (min, max) of cos over [a, b] (rad)."""
    return _sin_range(a + 0.5 * math.pi, b + 0.5 * math.pi)


@numba.njit(cache=True, inline="always")
def _sat(x, lim):
    return min(max(x, -lim), lim)


@numba.njit(cache=True, inline="always")
def _max_prod(v_min, v_max, s_lo, s_hi):
    """max of v * s over v in [v_min, v_max] (v_min >= 0), s in [s_lo, s_hi]."""
    return v_max * s_hi if s_hi >= 0.0 else v_min * s_hi


@numba.njit(cache=True, inline="always")
def _min_prod(v_min, v_max, s_lo, s_hi):
    """min of v * s over v in [v_min, v_max] (v_min >= 0), s in [s_lo, s_hi]."""
    return v_min * s_lo if s_lo >= 0.0 else v_max * s_lo


@numba.njit(cache=True, inline="always")
def _q_over_d(q, d_lo, d_hi, lower):
    """Bound of q / d over d in [d_lo, d_hi] (d > 0): min if ``lower`` else max."""
    if lower:
        return q / d_lo if q < 0.0 else q / d_hi
    return q / d_lo if q > 0.0 else q / d_hi


@numba.njit(cache=True)
def _branch(el, eh, e_lo, e_hi, d_lo, d_hi, m):
    """Where the law's wrap leaves the swept eta range [e_lo, e_hi] of a sub-step.

    The box [el, eh] at the start of the sub-step lies on one branch of wrap, ``[s - pi,
    s + pi]`` (``s`` a multiple of 2 pi), unless an earlier crossing spread it. If the swept
    range reaches ``s + pi``, trajectories can cross there only if the largest rate of eta at
    ``eta -> (s + pi)-`` is >= 0, ``sat(-k pi + b) + dpsi + (Vr_max + Vo)/d_lo``; when it is
    negative the range is capped at ``s + pi`` (a barrier). Likewise at ``s - pi`` from above
    with the smallest rate ``sat(k pi - b) - dpsi + (Vr_min - Vo)/d``. Returns
    (s, lo, hi, crosses): the range trajectories can occupy and whether the law may jump in it.
    With ``wrap_guard`` off: unwrapped angles (s = 0, never crosses; unsound near +-pi).
    """
    if not m.wrap_guard:
        return 0.0, e_lo, e_hi, False
    k, b, dpsi, wmax = m.gain, m.tracking, m.turn_error, m.turn_limit
    shift = TWO_PI * math.floor((el + math.pi) / TWO_PI)
    if eh - shift > math.pi:
        return shift, e_lo, e_hi, True
    lo, hi = e_lo, e_hi
    if hi - shift >= math.pi:
        up = _sat(-k * math.pi + b, wmax) + dpsi + (m.speed_max + m.obstacle_speed) / d_lo
        if up >= 0.0:
            return shift, e_lo, e_hi, True
        hi = shift + math.pi
    if lo - shift < -math.pi:
        q = m.speed_min - m.obstacle_speed
        down = _sat(k * math.pi - b, wmax) - dpsi + (q / d_hi if q >= 0.0 else q / d_lo)
        if down <= 0.0:
            return shift, e_lo, e_hi, True
        lo = shift - math.pi
    return shift, lo, hi, False


@numba.njit(cache=True, inline="always")
def _omega_bounds(shift, lo, hi, crosses, m):
    """(min, max) of the law's turn rate, tracking term included, over a :func:`_branch` range."""
    k, b, wmax = m.gain, m.tracking, m.turn_limit
    if crosses:
        return _sat(-k * math.pi - b, wmax), _sat(k * math.pi + b, wmax)
    return _sat(-k * (hi - shift) - b, wmax), _sat(-k * (lo - shift) + b, wmax)


@numba.njit(cache=True)
def _eta_faces(el, eh, shift, e_lo, e_hi, crosses, d_lo, d_hi, dt, m):
    """New (el, eh) after ``dt`` given enclosures [e_lo, e_hi] x [d_lo, d_hi] of the sub-step.

    ``shift, e_lo, e_hi, crosses`` come from :func:`_branch` (the range is capped at a barrier,
    so the faces are too). Lower face: ``eta' >= omega_min + g_lo`` with ``g_lo = min (-Vr cos
    eta + w2)/d``. Two valid bounds, the larger kept: (i) on one branch of the wrap and where
    ``-k eta - b <= w_max``, ``sat(-k eta - b) >= -k eta - b`` and the linear comparison system
    integrates exactly, ``eta(t+dt) >= e^{-k dt} el + (1 - e^{-k dt}) (g_lo - b - dpsi) / k``
    (in the branch's coordinate ``eta - shift``); (ii) always, ``eta(t+dt) >= el + dt
    (omega_min - dpsi + g_lo)``. The upper face mirrors it.
    """
    k, b, dpsi, wmax = m.gain, m.tracking, m.turn_error, m.turn_limit
    vmin, vmax, vo = m.speed_min, m.speed_max, m.obstacle_speed
    c_lo, c_hi = _cos_range(e_lo, e_hi)
    g_lo = _q_over_d(-_max_prod(vmin, vmax, c_lo, c_hi) - vo, d_lo, d_hi, True)
    g_hi = _q_over_d(-_min_prod(vmin, vmax, c_lo, c_hi) + vo, d_lo, d_hi, False)
    om_lo, om_hi = _omega_bounds(shift, e_lo, e_hi, crosses, m)
    el_new = el + dt * (om_lo - dpsi + g_lo)
    eh_new = eh + dt * (om_hi + dpsi + g_hi)
    if not crosses:
        decay = math.exp(-k * dt)
        gain = (1.0 - decay) / k
        if -k * (e_lo - shift) - b <= wmax:
            el_new = max(el_new, shift + decay * (el - shift) + gain * (g_lo - b - dpsi))
        if -k * (e_hi - shift) + b >= -wmax:
            eh_new = min(eh_new, shift + decay * (eh - shift) + gain * (g_hi + b + dpsi))
        el_new = min(max(el_new, e_lo), e_hi)
        eh_new = min(max(eh_new, e_lo), e_hi)
    return el_new, eh_new


@numba.njit(cache=True)
def _support_rate(nd, ne, d_lo, d_hi, e_lo, e_hi, om_lo, om_hi, m):
    """Largest rate of ``nd d + ne eta`` over the box and every control (units of n . x per s).

    ``om_lo, om_hi`` bound the law's turn rate over the box (:func:`_omega_bounds`).
    """
    vmin, vmax, vo, dpsi = m.speed_min, m.speed_max, m.obstacle_speed, m.turn_error
    s_lo, s_hi = _sin_range(e_lo, e_hi)
    c_lo, c_hi = _cos_range(e_lo, e_hi)
    # g = nd sin(eta) + ne cos(eta)/d over the box (interval bound), then max of -Vr g
    a_lo, a_hi = (nd * s_lo, nd * s_hi) if nd >= 0.0 else (nd * s_hi, nd * s_lo)
    q_lo, q_hi = (ne * c_lo, ne * c_hi) if ne >= 0.0 else (ne * c_hi, ne * c_lo)
    g_lo = a_lo + _q_over_d(q_lo, d_lo, d_hi, True)
    g_hi = a_hi + _q_over_d(q_hi, d_lo, d_hi, False)
    r_speed = -_min_prod(vmin, vmax, g_lo, g_hi)
    r_obstacle = vo * math.sqrt(nd * nd + ne * ne / (d_lo * d_lo))
    r_turn = ne * (om_hi + dpsi) if ne >= 0.0 else ne * (om_lo - dpsi)
    return r_speed + r_obstacle + r_turn


@numba.njit(cache=True)
def _support_normals(dc, ec, out):
    """Fill ``out`` (N_SUPPORT x 2) with the cell's support normals (see the module doc)."""
    out[0, 0], out[0, 1] = 1.0, dc
    out[1, 0], out[1, 1] = 1.0, -dc
    out[2, 0], out[2, 1] = -1.0, dc
    out[3, 0], out[3, 1] = -1.0, -dc
    # normal to the speed direction (sin ec, cos ec / dc), scaled like the diagonals
    vx, vy = math.sin(ec), math.cos(ec) / dc
    nrm = math.hypot(vx, vy / dc) or 1.0
    out[4, 0], out[4, 1] = -vy / nrm, vx / nrm
    out[5, 0], out[5, 1] = vy / nrm, -vx / nrm


@numba.njit(cache=True)
def cell_enclosure(dl, dh, el, eh, m, horizons, normals, tube, box, h, status):
    """Enclose every trajectory from the box [dl, dh] x [el, eh] (m, rad) at each horizon (s).

    ``horizons`` (increasing, s); ``normals`` (N_SUPPORT x 2) the support normals. Fills, per
    horizon ``q``: ``tube[q]`` (lowest d over [0, horizon], m), ``box[q]`` (dl, dh, el, eh),
    ``h[q]`` (support values) and ``status[q]``: 0 polygon at the horizon, 1 every trajectory
    left (d > R) before it, 2 the box dipped below d_floor (tube 0).

    Each sub-step: (1) an a-priori enclosure from explicit speed bounds, (2) new eta faces from
    it, (3) the eta range swept during the sub-step, ``[min(el, el'), max(eh, eh')]`` (each face
    bound is monotone in time), (4) new d faces from that range, (5) the eta and d faces again
    with the tighter swept ranges, (6) the support values moved with their rates over the swept
    box.
    """
    vmin, vmax, vo = m.speed_min, m.speed_max, m.obstacle_speed
    ns = normals.shape[0]
    hv = np.empty(ns)
    for s in range(ns):
        nd, ne = normals[s, 0], normals[s, 1]
        hv[s] = max(nd * dl, nd * dh) + max(ne * el, ne * eh)
    tmin = dl
    t = 0.0
    md = vmax + vo
    st = 0
    q = 0
    nq = horizons.shape[0]
    while q < nq:
        if st == 0 and t < horizons[q] - 1e-12:
            dt = min(m.substep, horizons[q] - t)
            dlo_h = dl - dt * md
            dhi_h = dh + dt * md
            if dlo_h <= m.d_floor:
                st, tmin = 2, 0.0
                continue
            me = m.turn_limit + m.turn_error + md / dlo_h
            sh, e_lo, e_hi, cr = _branch(el, eh, el - dt * me, eh + dt * me, dlo_h, dhi_h, m)
            el1, eh1 = _eta_faces(el, eh, sh, e_lo, e_hi, cr, dlo_h, dhi_h, dt, m)
            e_lo, e_hi = min(el, el1), max(eh, eh1)
            s_lo, s_hi = _sin_range(e_lo, e_hi)
            dl1 = dl + dt * (-_max_prod(vmin, vmax, s_lo, s_hi) - vo)
            dh1 = dh + dt * (-_min_prod(vmin, vmax, s_lo, s_hi) + vo)
            d_lo, d_hi = min(dl, dl1), max(dh, dh1)
            sh, e_lo, e_hi, cr = _branch(el, eh, e_lo, e_hi, d_lo, d_hi, m)
            el2, eh2 = _eta_faces(el, eh, sh, e_lo, e_hi, cr, d_lo, d_hi, dt, m)
            el2, eh2 = max(el1, el2), min(eh1, eh2)
            e_lo, e_hi = min(el, el2), max(eh, eh2)
            s_lo, s_hi = _sin_range(e_lo, e_hi)
            dl2 = max(dl1, dl + dt * (-_max_prod(vmin, vmax, s_lo, s_hi) - vo))
            dh2 = min(dh1, dh + dt * (-_min_prod(vmin, vmax, s_lo, s_hi) + vo))
            d_lo, d_hi = min(dl, dl2), max(dh, dh2)
            sh, e_lo, e_hi, cr = _branch(el, eh, e_lo, e_hi, d_lo, d_hi, m)
            om_lo, om_hi = _omega_bounds(sh, e_lo, e_hi, cr, m)
            for s in range(ns):
                nd, ne = normals[s, 0], normals[s, 1]
                hv[s] += dt * _support_rate(nd, ne, d_lo, d_hi, e_lo, e_hi, om_lo, om_hi, m)
            dl, dh, el, eh = dl2, dh2, el2, eh2
            t += dt
            tmin = min(tmin, dl)
            if dl <= m.d_floor:
                st, tmin = 2, 0.0
            elif dl > m.radius:
                st = 1
            continue
        # horizon q reached (or the enclosure ended earlier): snapshot
        tube[q] = tmin
        status[q] = st
        box[q, 0], box[q, 1], box[q, 2], box[q, 3] = dl, dh, el, eh
        for s in range(ns):
            h[q, s] = hv[s]
        q += 1


@numba.njit(cache=True, inline="always")
def bisect_right(edges, x):
    """Number of ``edges`` (increasing) that are <= x."""
    lo, hi = 0, edges.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if edges[mid] <= x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@numba.njit(cache=True)
def column_of(eta_edges, y):
    """Unwrapped index ``k n + j`` of the column containing ``y`` (rad), the columns being
    ``[eta_edges[j], eta_edges[j+1]] + 2 pi k`` (``eta_edges`` increasing over one turn, any
    spacing, ``n = len(eta_edges) - 1``)."""
    n = eta_edges.shape[0] - 1
    k = math.floor((y - eta_edges[0]) / TWO_PI)
    j = bisect_right(eta_edges, y - k * TWO_PI) - 1
    return int(k) * n + min(max(j, 0), n - 1)


@numba.njit(cache=True, inline="always")
def locate_column(eta_edges, he, y):
    """:func:`column_of`, by index arithmetic when the columns are uniform of width ``he``
    (rad; 0 for any edges)."""
    if he > 0.0:
        return int(math.floor((y - eta_edges[0]) / he))
    return column_of(eta_edges, y)


@numba.njit(cache=True, inline="always")
def locate_row(d_edges, hd, x):
    """Index of the row containing ``x`` (m; -1 below, n_d above the grid), by index
    arithmetic when the rows are uniform of height ``hd`` (m; 0 for any edges)."""
    if hd > 0.0:
        return int(math.floor((x - d_edges[0]) / hd))
    return bisect_right(d_edges, x) - 1


@numba.njit(cache=True)
def row_columns(a, b, j_lo, j_hi, eta_edges, he, normals, h):
    """Columns [j0, j1] (unwrapped indices, see :func:`column_of`; j_lo..j_hi at most) of the
    row d in [a, b] whose cells may meet the polygon; j1 < j0 when none may.

    A cell is dropped only if one half-plane excludes it entirely (a sound over-approximation of
    "meets the polygon"); per half-plane the kept columns of a row are an interval. The columns
    may have any widths (``he = 0``: the bound of each half-plane is located among the edges)
    or be uniform of width ``he`` (rad: index arithmetic).
    """
    n = eta_edges.shape[0] - 1
    e0 = eta_edges[0]
    tol = 1e-9 * TWO_PI / n  # keeps a cell whose edge the bound only touches
    j0, j1 = j_lo, j_hi
    for s in range(normals.shape[0]):
        nd, ne = normals[s, 0], normals[s, 1]
        rest = h[s] - min(nd * a, nd * b)
        if ne > 0.0:  # need ne * (lower edge of the cell) <= rest
            if he > 0.0:
                j1 = min(j1, int(math.floor((rest / ne - e0) / he + 1e-9)))
            else:
                j1 = min(j1, column_of(eta_edges, rest / ne + tol))
        elif ne < 0.0:  # need ne * (upper edge of the cell) <= rest
            if he > 0.0:
                j0 = max(j0, int(math.ceil((rest / ne - e0) / he - 1.0 - 1e-9)))
            else:
                j0 = max(j0, column_of(eta_edges, rest / ne - tol))
        elif rest < 0.0:
            return j_lo, j_lo - 1
    return j0, j1


def support_normals(dc: float, ec: float) -> np.ndarray:
    """The support normals of the cell centred at (dc m, ec rad), as an (N_SUPPORT, 2) array."""
    out = np.empty((N_SUPPORT, 2))
    _support_normals(dc, ec, out)
    return out
