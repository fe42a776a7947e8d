"""A time-varying adversary for the certified model: a minimax-DP policy, then schedule search.

The robot (a unicycle) starts at the origin with heading 0, the obstacle at range ``d0`` (m) on
the line-of-sight angle ``lambda = pi/2 - eta0`` (rad), so the encounter starts at
``(d0, eta0)``. Every control is chosen by the adversary and held piecewise constant on
segments of ``segment`` s (SI units, CCW positive):

* robot speed ``Vr in [Vr_min, Vr_max]`` (m/s);
* tracking term ``|beta| <= b`` inside the saturation and turn error ``|e| <= dpsi`` outside:
  ``psi' = sat(-k wrap(eta) + beta) + e`` (rad/s), ``wrap`` to ``[-pi, pi)``;
* obstacle velocity ``Vo_max`` at the heading ``rel`` (rad) from "straight at the robot",
  measured CCW, relative to the current line of sight.

This is exactly the model the certificate bounds (:mod:`losavoid.certify.reach`), written in
the plane, so a trajectory found here is a counterexample to any certificate above its minimum.
Integration: classic RK4 with ``dt`` (s) inside each segment; :func:`replay` re-integrates a
saved attack with ``scipy.integrate.solve_ivp`` (rtol 1e-10) segment by segment, so a reported
violation is checked by an independent integrator.

Search, per obstacle speed: (1) a greedy minimax policy on the non-sound value estimate
:func:`losavoid.certify.reach.estimate` (at each decision the extreme robot controls and
``n_headings`` obstacle headings are tried with one Euler step, the lowest estimated value
wins) from every entry angle; (2) a cross-entropy search over the piecewise-constant schedules
of all four controls, started from the policy's schedules of the worst entries. The encounter
ends when ``d > R``; the reported minimum is over ``[0, t_exit]``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numba
import numpy as np

import losavoid.sim.jitcache  # noqa: F401  (numba cache stamped with all of losavoid's sources)
from losavoid.certify.enclosure import ReachModel
from losavoid.certify.reach import _interp, estimate, model_record
from losavoid.certify.spec import CertifySpec

TWO_PI = 2.0 * math.pi
N_CONTROLS = 4  # speed (m/s), tracking (rad/s), turn error (rad/s), obstacle heading (rad)


@dataclass
class Attack:
    """One attack: start state, piecewise-constant controls and the outcome.

    ``controls[n]`` = (speed m/s, tracking rad/s, turn error rad/s, obstacle heading rad) held
    on ``[n segment, (n+1) segment)``; the last row is held to the end. ``min_distance`` (m)
    at ``t_min`` (s); ``t_exit`` (s) when d first exceeds R (inf if it never did).
    """

    d0: float
    eta0: float
    obstacle_speed: float
    gain: float
    segment: float
    dt: float
    controls: np.ndarray
    min_distance: float
    t_min: float
    t_exit: float
    source: str = ""

    def to_dict(self) -> dict:
        """JSON-ready (replayable with :func:`replay`)."""
        return {
            "d0": self.d0,
            "eta0": self.eta0,
            "obstacle_speed": self.obstacle_speed,
            "gain": self.gain,
            "segment": self.segment,
            "dt": self.dt,
            "controls": self.controls.tolist(),
            "controls_columns": ["speed", "tracking", "turn_error", "obstacle_heading"],
            "min_distance": self.min_distance,
            "t_min": self.t_min,
            "t_exit": self.t_exit if math.isfinite(self.t_exit) else None,
            "source": self.source,
        }

    @classmethod
    def from_dict(cls, data: dict) -> Attack:
        t_exit = data.get("t_exit")
        return cls(
            d0=float(data["d0"]),
            eta0=float(data["eta0"]),
            obstacle_speed=float(data["obstacle_speed"]),
            gain=float(data["gain"]),
            segment=float(data["segment"]),
            dt=float(data["dt"]),
            controls=np.asarray(data["controls"], float),
            min_distance=float(data["min_distance"]),
            t_min=float(data["t_min"]),
            t_exit=math.inf if t_exit is None else float(t_exit),
            source=str(data.get("source", "")),
        )


# ------------------------------------------------------------------ dynamics


@numba.njit(cache=True, inline="always")
def _wrap(a):
    return a - TWO_PI * math.floor((a + math.pi) / TWO_PI)


@numba.njit(cache=True, inline="always")
def _rates(s, u, m):
    """Plane rates of (xr, yr, psi, xo, yo) under controls u (see the module doc)."""
    xr, yr, psi, xo, yo = s[0], s[1], s[2], s[3], s[4]
    vr, beta, err, rel = u[0], u[1], u[2], u[3]
    lam = math.atan2(yo - yr, xo - xr)
    eta = _wrap(psi - lam + 0.5 * math.pi)
    om = min(max(-m.gain * eta + beta, -m.turn_limit), m.turn_limit) + err
    th = lam + math.pi + rel
    return (
        vr * math.cos(psi),
        vr * math.sin(psi),
        om,
        m.obstacle_speed * math.cos(th),
        m.obstacle_speed * math.sin(th),
    )


@numba.njit(cache=True)
def _rk4(s, u, m, dt):
    k1 = _rates(s, u, m)
    s2 = np.empty(5)
    for i in range(5):
        s2[i] = s[i] + 0.5 * dt * k1[i]
    k2 = _rates(s2, u, m)
    for i in range(5):
        s2[i] = s[i] + 0.5 * dt * k2[i]
    k3 = _rates(s2, u, m)
    for i in range(5):
        s2[i] = s[i] + dt * k3[i]
    k4 = _rates(s2, u, m)
    for i in range(5):
        s[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@numba.njit(cache=True, inline="always")
def _start(d0, eta0):
    lam = 0.5 * math.pi - eta0
    s = np.empty(5)
    s[0], s[1], s[2] = 0.0, 0.0, 0.0
    s[3], s[4] = d0 * math.cos(lam), d0 * math.sin(lam)
    return s


@numba.njit(cache=True, inline="always")
def _d_eta(s):
    dx, dy = s[3] - s[0], s[4] - s[1]
    lam = math.atan2(dy, dx)
    return math.hypot(dx, dy), _wrap(s[2] - lam + 0.5 * math.pi)


@numba.njit(cache=True)
def _simulate(d0, eta0, controls, m, segment, dt, duration):
    """(min distance m, its time s, exit time s or inf) of one schedule."""
    s = _start(d0, eta0)
    n_seg = controls.shape[0]
    per = max(1, int(round(segment / dt)))
    steps = int(math.ceil(duration / dt))
    dmin, tmin = d0, 0.0
    for n in range(steps):
        q = min(n // per, n_seg - 1)
        _rk4(s, controls[q], m, dt)
        d, _ = _d_eta(s)
        if d < dmin:
            dmin, tmin = d, (n + 1) * dt
        if d > m.radius:
            return dmin, tmin, (n + 1) * dt
    return dmin, tmin, np.inf


@numba.njit(cache=True, parallel=True)
def _simulate_many(d0, eta0, controls, m, segment, dt, duration):
    n = controls.shape[0]
    out = np.empty((n, 3))
    for i in numba.prange(n):
        a, b, c = _simulate(d0[i], eta0[i], controls[i], m, segment, dt, duration)
        out[i, 0], out[i, 1], out[i, 2] = a, b, c
    return out


@numba.njit(cache=True)
def _policy_schedule(d0, eta0, V, d_nodes, m, segment, dt, duration, n_headings, lookahead):
    """The greedy minimax policy on the value estimate V, recorded as a schedule."""
    ne = V.shape[1]
    hd = d_nodes[1] - d_nodes[0]
    he = TWO_PI / ne
    n_seg = int(math.ceil(duration / segment))
    controls = np.empty((n_seg, 4))
    s = _start(d0, eta0)
    per = max(1, int(round(segment / dt)))
    u = np.empty(4)
    for q in range(n_seg):
        d, eta = _d_eta(s)
        if d > m.radius:
            for r in range(q, n_seg):
                controls[r] = controls[q - 1] if q > 0 else controls[0]
            break
        best, bu0, bu1, bu2, bu3 = np.inf, m.speed_min, 0.0, 0.0, 0.0
        for vr in (m.speed_min, m.speed_max):
            for beta in (-m.tracking, m.tracking):
                for err in (-m.turn_error, m.turn_error):
                    om = min(max(-m.gain * eta + beta, -m.turn_limit), m.turn_limit) + err
                    for h in range(n_headings):
                        rel = -math.pi + TWO_PI * h / n_headings
                        w1 = -m.obstacle_speed * math.cos(rel)
                        w2 = m.obstacle_speed * math.sin(rel)
                        dn = d + lookahead * (-vr * math.sin(eta) + w1)
                        en = eta + lookahead * (om + (-vr * math.cos(eta) + w2) / d)
                        if dn > m.radius:
                            val = min(d, dn) + 10.0
                        else:
                            val = _interp(V, d_nodes[0], hd, he, dn, en)
                        if val < best:
                            best, bu0, bu1, bu2, bu3 = val, vr, beta, err, rel
        controls[q, 0], controls[q, 1], controls[q, 2], controls[q, 3] = bu0, bu1, bu2, bu3
        u[0], u[1], u[2], u[3] = bu0, bu1, bu2, bu3
        for _ in range(per):
            _rk4(s, u, m, dt)
    return controls


# ------------------------------------------------------------------ search


@dataclass
class AttackResult:
    """The worst attack found at one obstacle speed, with what it cost."""

    obstacle_speed: float
    best: Attack
    entry_minima: np.ndarray
    entry_angles: np.ndarray
    runs: int
    seconds: float
    details: dict = field(default_factory=dict)

    def violated(self, safety_distance: float) -> bool:
        return self.best.min_distance < safety_distance


N_PHASES = 3  # phases of a structured schedule (see :func:`phase_schedule`)


def phase_schedule(p: np.ndarray, m: ReachModel, n_seg: int, segment: float) -> np.ndarray:
    """Schedule (n_seg x 4) of a phase vector ``p`` = (t1, t2, then per phase: speed fraction,
    tracking fraction, turn-error fraction, obstacle heading rad).

    Phase boundaries at ``t1 <= t1 + t2`` (s); fractions in [-1, 1] scale ``b`` and ``dpsi``;
    the speed fraction in [0, 1] maps to ``[Vr_min, Vr_max]``. The shape of the worst attacks
    found: fast while the law turns the robot through head-on, then slow, tracking and turn
    error pushing eta up, the obstacle closing.
    """
    t = (np.arange(n_seg) + 0.5) * segment
    b1, b2 = p[0], p[0] + p[1]
    phase = np.where(t < b1, 0, np.where(t < b2, 1, 2))
    q = p[2:].reshape(N_PHASES, 4)[phase]
    out = np.empty((n_seg, N_CONTROLS))
    out[:, 0] = m.speed_min + np.clip(q[:, 0], 0.0, 1.0) * (m.speed_max - m.speed_min)
    out[:, 1] = np.clip(q[:, 1], -1.0, 1.0) * m.tracking
    out[:, 2] = np.clip(q[:, 2], -1.0, 1.0) * m.turn_error
    out[:, 3] = (q[:, 3] + math.pi) % TWO_PI - math.pi
    return out


def _phase_start(eta0: float) -> np.ndarray:
    """Initial mean of the phase search for an entry angle: (eta0, t1, t2, 3 x 4 controls)."""
    return np.array([eta0, 2.0, 8.0, 1.0, 1.0, 1.0, 0.3, 0.0, 1.0, 1.0, 0.5, 0.0, 1.0, 1.0, 0.5])


_PHASE_SIGMA = np.array(
    [0.08, 1.0, 4.0, 0.4, 0.5, 0.5, 0.4, 0.4, 0.5, 0.5, 0.4, 0.4, 0.5, 0.5, 0.4]
)


def attack_states(
    spec: CertifySpec,
    d0,
    eta0,
    gain: float,
    obstacle_speed: float,
    *,
    segment: float = 0.25,
    dt: float = 0.025,
    duration: float = 120.0,
    estimate_grid: tuple[int, int] = (100, 180),
    n_headings: int = 16,
    lookahead: float = 0.1,
    ce_starts: int = 4,
    ce_iterations: int = 8,
    ce_population: int = 64,
    free_entry: bool = True,
    prefer=(),
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
) -> AttackResult:
    """Attack each start state (d0_i m, eta0_i rad): the DP policy, then a schedule search.

    (1) The greedy minimax policy on the value estimate from every state. (2) Cross-entropy over
    :func:`phase_schedule` vectors from the ``ce_starts`` worst states (by the policy, plus the
    angles in ``prefer``, e.g. the certificate's and the estimate's worst entries); with
    ``free_entry`` the entry angle is searched too (the start range stays ``d0``). Returns the
    lowest-minimum attack; ``entry_minima[i]`` is the lowest minimum found from state i (the
    policy's, and without ``free_entry`` the search's from that state).
    ``progress(n)`` is called with finished units (one per state, one per search iteration).
    """
    t0 = time.perf_counter()
    d0 = np.atleast_1d(np.asarray(d0, float))
    eta0 = np.atleast_1d(np.asarray(eta0, float))
    dt = segment / max(1, round(segment / dt))  # whole steps per segment (replay agrees)
    m = model_record(spec, gain, obstacle_speed)
    est = estimate(spec, gain, obstacle_speed, *estimate_grid)
    d_nodes = np.linspace(est.d_edges[0], spec.detection_radius, estimate_grid[0])
    n = len(d0)
    n_seg = int(math.ceil(duration / segment))
    scheds = np.empty((n, n_seg, N_CONTROLS))
    for i in range(n):
        scheds[i] = _policy_schedule(
            d0[i], eta0[i], est.value, d_nodes, m, segment, dt, duration, n_headings, lookahead
        )
        if progress is not None:
            progress(1)
    res = _simulate_many(d0, eta0, scheds, m, segment, dt, duration)
    runs = n
    minima = res[:, 0].copy()
    bi = int(np.argmin(minima))
    best = (minima[bi], scheds[bi].copy(), float(d0[bi]), float(eta0[bi]), "minimax policy")
    # schedule search from the worst starts
    starts = [int(i) for i in np.argsort(minima)[: max(0, ce_starts)]]
    centres = [(float(d0[i]), float(eta0[i])) for i in starts]
    centres += [(float(d0[0]), float(e)) for e in prefer]
    rng = np.random.default_rng(seed)
    n_elite = max(2, ce_population // 8)
    mus = [_phase_start(e) for _, e in centres]
    sig = [_PHASE_SIGMA.copy() for _ in centres]
    for _ in range(ce_iterations if centres else 0):
        pops, dd, ee = [], [], []
        for c, (dc, _ec) in enumerate(centres):
            pop = mus[c][None] + sig[c][None] * rng.standard_normal((ce_population, len(mus[c])))
            pop[0] = mus[c]
            if not free_entry:
                pop[:, 0] = mus[c][0]
            pop[:, 1:3] = np.abs(pop[:, 1:3])
            pops.append(pop)
            dd.append(np.full(ce_population, dc))
            ee.append(pop[:, 0])
        P = np.concatenate(pops)
        U = np.stack([phase_schedule(p[1:], m, n_seg, segment) for p in P])
        out = _simulate_many(np.concatenate(dd), np.concatenate(ee), U, m, segment, dt, duration)
        runs += len(P)
        for c in range(len(centres)):
            blk = out[c * ce_population : (c + 1) * ce_population, 0]
            order = np.argsort(blk)
            elite = pops[c][order[:n_elite]]
            mus[c] = elite.mean(axis=0)
            sig[c] = np.maximum(elite.std(axis=0), 0.02 * _PHASE_SIGMA)
            k = c * ce_population + int(order[0])
            if not free_entry and c < len(starts):
                minima[starts[c]] = min(minima[starts[c]], out[k, 0])
            if out[k, 0] < best[0]:
                best = (out[k, 0], U[k].copy(), float(dd[c][0]), float(P[k, 0]), "schedule search")
        if progress is not None:
            progress(1)
    dmin, tmin, texit = _simulate(best[2], best[3], best[1], m, segment, dt, duration)
    attack = Attack(
        d0=best[2],
        eta0=(best[3] + math.pi) % TWO_PI - math.pi,
        obstacle_speed=float(obstacle_speed),
        gain=float(gain),
        segment=segment,
        dt=dt,
        controls=_trim(best[1], max(texit if math.isfinite(texit) else 0.0, tmin), segment),
        min_distance=float(dmin),
        t_min=float(tmin),
        t_exit=float(texit),
        source=best[4],
    )
    return AttackResult(
        obstacle_speed=float(obstacle_speed),
        best=attack,
        entry_minima=minima,
        entry_angles=eta0,
        runs=runs,
        seconds=time.perf_counter() - t0,
        details={"estimate_seconds": est.seconds, "segment": segment, "dt": dt},
    )


def _trim(controls: np.ndarray, t_exit: float, segment: float) -> np.ndarray:
    """Drop the segments after the exit (they change nothing)."""
    if not math.isfinite(t_exit):
        return controls.copy()
    keep = min(len(controls), int(math.ceil(t_exit / segment)) + 1)
    return controls[:keep].copy()


def entry_angles(n_angles: int) -> np.ndarray:
    """``n_angles`` entry angles (rad), cell centres of a uniform partition of [-pi, pi)."""
    return -math.pi + (np.arange(n_angles) + 0.5) * (TWO_PI / n_angles)


def attack_entries(
    spec: CertifySpec,
    gain: float,
    obstacle_speed: float,
    n_angles: int = 48,
    extra_angles=(),
    **kwargs,
) -> AttackResult:
    """Attack entries at d = R (just inside): ``n_angles`` uniform angles plus ``extra_angles``."""
    eta = np.concatenate([entry_angles(n_angles), np.asarray(extra_angles, float)])
    d = np.full(len(eta), spec.detection_radius * (1.0 - 1e-6))
    return attack_states(spec, d, eta, gain, obstacle_speed, **kwargs)


def first_violation_speed(
    spec: CertifySpec,
    gain: float,
    lo: float,
    hi: float,
    tol: float = 1e-3,
    progress: Callable[[str, int, int], None] | None = None,
    **kwargs,
) -> dict:
    """Smallest obstacle speed (m/s, within ``tol``) in [lo, hi] at which an attack violates dsf.

    Bisection (a violation found at one speed is assumed found at larger ones; the witness is
    a real trajectory either way). Returns ``first_violation_speed`` (None if none up to
    ``hi``), ``clean_speed`` (the largest speed tried without a violation) and the witness
    :class:`Attack` at the first violation speed.
    """
    dsf = spec.safety_distance
    n_steps = 2 + max(0, math.ceil(math.log2(max(hi - lo, tol) / tol)))
    done = [0]

    def run(vo: float) -> AttackResult:
        r = attack_entries(spec, gain, vo, **kwargs)
        done[0] += 1
        if progress is not None:
            progress(f"falsify Vo = {vo:.4f} m/s", done[0], n_steps)
        return r

    top = run(hi)
    if not top.violated(dsf):
        return {
            "first_violation_speed": None,
            "clean_speed": hi,
            "witness": top.best,
            "runs": top.runs,
        }
    witness, runs = top.best, top.runs
    bottom = run(lo)
    runs += bottom.runs
    if bottom.violated(dsf):
        return {
            "first_violation_speed": lo,
            "clean_speed": None,
            "witness": bottom.best,
            "runs": runs,
        }
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        r = run(mid)
        runs += r.runs
        if r.violated(dsf):
            hi, witness = mid, r.best
        else:
            lo = mid
    return {"first_violation_speed": hi, "clean_speed": lo, "witness": witness, "runs": runs}


# ------------------------------------------------------------------ replay


def replay(spec: CertifySpec, attack: Attack, rtol: float = 1e-10, samples: int = 20) -> dict:
    """Re-integrate ``attack`` with ``solve_ivp`` (DOP853) segment by segment.

    Returns ``min_distance`` (m), ``t_min`` (s), ``t_exit`` (s or inf) and the sampled plane
    trajectory ``t, robot (x, y, heading), obstacle (x, y)`` (m, rad) until the exit.
    """
    from scipy.integrate import solve_ivp

    m = model_record(spec, attack.gain, attack.obstacle_speed)
    R = spec.detection_radius
    s = np.asarray(_start(attack.d0, attack.eta0))
    ts, ys = [np.array([0.0])], [s[:, None]]
    dmin, tmin, texit = attack.d0, 0.0, math.inf
    n_seg = len(attack.controls)
    horizon = max(attack.t_exit if math.isfinite(attack.t_exit) else 0.0, attack.t_min) + 1.0
    n_total = max(n_seg, int(math.ceil(horizon / attack.segment)))
    for q in range(n_total):
        u = attack.controls[min(q, n_seg - 1)]
        t0, t1 = q * attack.segment, (q + 1) * attack.segment

        def f(t, y, u=u):
            return np.array(_rates(y, u, m))

        def leave(t, y):
            return math.hypot(y[3] - y[0], y[4] - y[1]) - R

        leave.terminal, leave.direction = True, 1
        sol = solve_ivp(
            f,
            (t0, t1),
            s,
            method="DOP853",
            rtol=rtol,
            atol=1e-12,
            events=leave,
            dense_output=True,
        )
        tt = np.linspace(t0, sol.t[-1], samples)
        yy = sol.sol(tt)
        dd = np.hypot(yy[3] - yy[0], yy[4] - yy[1])
        # refine the minimum on the dense output
        k = int(np.argmin(dd))
        if dd[k] < dmin:
            from scipy.optimize import minimize_scalar

            a, b = tt[max(k - 1, 0)], tt[min(k + 1, len(tt) - 1)]
            if b > a:
                r = minimize_scalar(
                    lambda t, sol=sol: float(np.hypot(*(sol.sol(t)[3:5] - sol.sol(t)[0:2]))),
                    bounds=(a, b),
                    method="bounded",
                    options={"xatol": 1e-9},
                )
                dmin, tmin = min(dd[k], float(r.fun)), float(r.x if r.fun < dd[k] else tt[k])
            else:
                dmin, tmin = float(dd[k]), float(tt[k])
        ts.append(tt[1:])
        ys.append(yy[:, 1:])
        s = sol.y[:, -1]
        if sol.status == 1:
            texit = float(sol.t[-1])
            break
    t = np.concatenate(ts)
    y = np.concatenate(ys, axis=1)
    return {
        "min_distance": float(dmin),
        "t_min": float(tmin),
        "t_exit": texit,
        "t": t,
        "robot": y[0:3].T,
        "obstacle": y[3:5].T,
    }
