"""Adversarial falsification in the full simulator: obstacle motions that come closest.

Every encounter is one simulator scenario (``losavoid.sim.engine.simulate``): the robot at the
origin with heading 0 and the obstacle at range ``d`` (m) on the line-of-sight angle
``lambda = heading - eta + pi/2`` (rad), so the encounter starts at ``(d, eta)``. The robot
holds course at a constant speed ``Vr`` and turns only to avoid, except for the *tracking
attacks*, where a tiny circle path (radius 2 cm) makes the follower's turn rate sit at its bound
``+b_sim`` (ccw) or ``-b_sim`` (cw): an adversarial tracking term.

Attacks, each for ``Vr in {Vr_min, Vr_max}``, tracking term in {0, +b_sim, -b_sim} and a
constant actuator error ``+-dpsi`` (``tracking_error.kind: bias``):

* ``pursuit`` and ``intercept`` at ``Vo_max``;
* ``schedule``: a cross-entropy search over piecewise-constant obstacle headings at
  ``Vo_max`` (``n_segments`` segments of ``segment`` s), started from the best robot setting
  found by the two above.

Staying inside the certified model (so that a certified state can be tested honestly): the
engine holds each command for ``dt`` (zero-order hold). While ``d >= dsf`` the held command
differs from the continuous one by at most ``k M dt`` inside the saturation, with
``M = turn_rate_limit + dpsi + (Vr_max + Vo_max)/dsf`` bounding ``|eta'|``; the tracking
attacks therefore use ``b_sim = b - k M dt`` (skipped if <= 0), so every simulated trajectory
is a trajectory of the model of :mod:`losavoid.certify.reach` until it first goes below
``dsf``. Sampled minima can only over-estimate the continuous minimum; the engine's exact
unicycle/obstacle steps leave only rounding. A certified state must therefore give
``min_distance >= dsf`` (tests allow 1e-6 m).

The engine reports the minimum over the whole run. Re-entries after the encounter ends are new
encounters at ``d = R``; at an obstacle speed where every entry angle is certified they are
certified too, so whole-run minima are the right thing to compare there.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from losavoid.certify.spec import CertifySpec
from losavoid.scenario import Scenario
from losavoid.sim.engine import simulate

TINY_CIRCLE = 0.02  # m: radius of the circle path used as a saturated tracking term


@dataclass(frozen=True)
class RobotSetting:
    """The robot's share of an attack: speed (m/s), tracking sign (-1/0/+1), turn bias (rad/s)."""

    speed: float
    tracking: int
    turn_bias: float


@dataclass
class FalsifyResult:
    """Per-state outcome: the lowest simulated minimum separation (m) and what achieved it."""

    d: np.ndarray
    eta: np.ndarray
    min_distance: np.ndarray
    attack: list[str]
    obstacle_speed: float
    gain: float
    dt: float
    b_sim: float
    runs: int
    seconds: float
    details: dict = field(default_factory=dict)

    def violated(self, safety_distance: float) -> np.ndarray:
        return self.min_distance < safety_distance


def zoh_margin(spec: CertifySpec, gain: float, obstacle_speed: float, dt: float) -> float:
    """``k M dt`` (rad/s): the zero-order hold's worst turn-rate deviation while d >= dsf."""
    r = spec.robot
    m = (
        r.turn_rate_limit
        + r.turn_rate_error
        + (r.speed_max + obstacle_speed) / (spec.safety_distance)
    )
    return gain * m * dt


def robot_settings(spec: CertifySpec, b_sim: float) -> list[RobotSetting]:
    """Extreme robot settings inside the model (speed ends, tracking +-b_sim or 0, bias +-dpsi)."""
    r = spec.robot
    speeds = sorted({r.speed_min, r.speed_max})
    tracks = [0] + ([1, -1] if b_sim > 0 else [])
    biases = sorted({-r.turn_rate_error, r.turn_rate_error})
    return [RobotSetting(v, t, e) for v in speeds for t in tracks for e in biases]


def _scenario(
    spec: CertifySpec,
    gain: float,
    d: float,
    eta: float,
    setting: RobotSetting,
    obstacle: dict,
    b_sim: float,
    dt: float,
    duration: float,
) -> Scenario:
    r = spec.robot
    lam = 0.5 * math.pi - eta  # heading 0
    start = {"x": d * math.cos(lam), "y": d * math.sin(lam)}
    if setting.tracking == 0:
        path: dict = {"kind": "none"}
    else:
        path = {
            "kind": "circle",
            "center": {"x": 0.0, "y": setting.tracking * TINY_CIRCLE},
            "radius": TINY_CIRCLE,
            "direction": "ccw" if setting.tracking > 0 else "cw",
        }
    return Scenario.model_validate(
        {
            "name": "falsify",
            "duration": duration,
            "dt": dt,
            "robot": {
                "start": {"x": 0.0, "y": 0.0, "heading": 0.0},
                "speed": setting.speed,
                "speed_limits": [r.speed_min, r.speed_max],
                "turn_rate_limit": r.turn_rate_limit,
                "tracking_error": {"speed": 0.0, "turn_rate": setting.turn_bias, "kind": "bias"},
            },
            "path": path,
            "follower": {
                "speed_p": 0.0,
                "speed_i": 0.0,
                "cross_i": 0.0,
                "turn_rate_limit": max(b_sim, 1e-9),
            },
            "avoidance": {
                "gain": gain,
                "trigger": "range",
                "detection_radius": spec.detection_radius,
            },
            "safety_distance": spec.safety_distance,
            "obstacles": [{"start": start, "radius": 0.0, **obstacle}],
        }
    )


def _run(scenarios: list[Scenario]) -> np.ndarray:
    if not scenarios:
        return np.zeros(0)
    return np.asarray(simulate(scenarios, seeds=0, record=False).metrics["min_distance"], float)


def _schedule(d, eta, headings_rel, vo, segment):
    """Obstacle dict: piecewise-constant velocity, headings relative to 'towards the robot'."""
    lam = 0.5 * math.pi - eta
    towards = lam + math.pi
    n = len(headings_rel)
    th = towards + np.asarray(headings_rel)
    return {
        "kind": "schedule",
        "schedule_times": [segment * i for i in range(n)],
        "schedule_velocities": [[vo * math.cos(a), vo * math.sin(a)] for a in th],
    }


def falsify_states(
    spec: CertifySpec,
    d,
    eta,
    gain: float | None = None,
    obstacle_speed: float | None = None,
    dt: float = 0.005,
    duration: float = 30.0,
    ce_iterations: int = 3,
    ce_population: int = 16,
    n_segments: int = 8,
    segment: float = 2.0,
    seed: int = 0,
) -> FalsifyResult:
    """Attack every state (d_i m, eta_i rad); return the lowest simulated min separation each."""
    t0 = time.perf_counter()
    d = np.atleast_1d(np.asarray(d, float))
    eta = np.atleast_1d(np.asarray(eta, float))
    gain = spec.gain_or(gain)
    vo = spec.obstacle_speed_or(obstacle_speed)
    b_sim = spec.robot.tracking_turn_rate_bound - zoh_margin(spec, gain, vo, dt)
    settings = robot_settings(spec, b_sim)
    n = len(d)
    best = np.full(n, np.inf)
    best_name = [""] * n
    best_setting = [settings[0]] * n
    runs = 0
    if vo > 0:
        families = [
            ("pursuit", {"kind": "pursuit", "speed": vo}),
            ("intercept", {"kind": "intercept", "speed": vo}),
        ]
    else:
        families = [("static", {"kind": "constant"})]
    scen, tags = [], []
    for i in range(n):
        for s in settings:
            for name, obs in families:
                scen.append(_scenario(spec, gain, d[i], eta[i], s, obs, b_sim, dt, duration))
                tags.append((i, s, name))
    md = _run(scen)
    runs += len(scen)
    for (i, s, name), m in zip(tags, md, strict=True):
        if m < best[i]:
            best[i], best_name[i], best_setting[i] = m, f"{name} {s}", s
    # cross-entropy over piecewise-constant headings, per state, on its best robot setting
    if vo > 0 and ce_iterations > 0:
        rng = np.random.default_rng(seed)
        mu = np.zeros((n, n_segments))
        sig = np.full((n, n_segments), 1.0)
        n_elite = max(2, ce_population // 5)
        for _ in range(ce_iterations):
            u = mu[:, None, :] + sig[:, None, :] * rng.standard_normal(
                (n, ce_population, n_segments)
            )
            scen = [
                _scenario(
                    spec,
                    gain,
                    d[i],
                    eta[i],
                    best_setting[i],
                    _schedule(d[i], eta[i], u[i, j], vo, segment),
                    b_sim,
                    dt,
                    duration,
                )
                for i in range(n)
                for j in range(ce_population)
            ]
            md = _run(scen).reshape(n, ce_population)
            runs += len(scen)
            order = np.argsort(md, axis=1)[:, :n_elite]
            elite = np.take_along_axis(u, order[:, :, None], axis=1)
            mu = elite.mean(axis=1)
            sig = np.maximum(elite.std(axis=1), 0.05)
            jbest = order[:, 0]
            for i in range(n):
                if md[i, jbest[i]] < best[i]:
                    best[i] = md[i, jbest[i]]
                    best_name[i] = f"schedule {best_setting[i]}"
    return FalsifyResult(
        d=d,
        eta=eta,
        min_distance=best,
        attack=best_name,
        obstacle_speed=vo,
        gain=gain,
        dt=dt,
        b_sim=b_sim,
        runs=runs,
        seconds=time.perf_counter() - t0,
        details={
            "robot_settings": len(settings),
            "ce_iterations": ce_iterations,
            "ce_population": ce_population,
        },
    )


def falsify_entries(
    spec: CertifySpec,
    gain: float | None = None,
    obstacle_speed: float | None = None,
    n_angles: int = 36,
    **kwargs,
) -> FalsifyResult:
    """Attack entries at d = R (just inside) for ``n_angles`` entry angles over [-pi, pi)."""
    eta = -math.pi + (np.arange(n_angles) + 0.5) * (2.0 * math.pi / n_angles)
    d = np.full(n_angles, spec.detection_radius * (1.0 - 1e-6))
    return falsify_states(spec, d, eta, gain, obstacle_speed, **kwargs)


def falsification_threshold(
    spec: CertifySpec,
    gain: float,
    lo: float,
    hi: float,
    tol: float = 2e-3,
    n_angles: int = 24,
    **kwargs,
) -> dict:
    """Smallest obstacle speed (m/s) in [lo, hi] at which an entry violation is found.

    Bisection (assumes a violation found at one speed is found at larger ones); ``lo`` should be
    violation-free. Returns the bracket and the witnesses.
    """
    first = falsify_entries(spec, gain, lo, n_angles, **kwargs)
    if first.violated(spec.safety_distance).any():
        return {"violation_speed": lo, "clean_speed": None, "witness": _witness(first, spec)}
    top = falsify_entries(spec, gain, hi, n_angles, **kwargs)
    if not top.violated(spec.safety_distance).any():
        return {"violation_speed": None, "clean_speed": hi, "witness": None}
    witness = _witness(top, spec)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        res = falsify_entries(spec, gain, mid, n_angles, **kwargs)
        if res.violated(spec.safety_distance).any():
            hi, witness = mid, _witness(res, spec)
        else:
            lo = mid
    return {"violation_speed": hi, "clean_speed": lo, "witness": witness}


def _witness(res: FalsifyResult, spec: CertifySpec) -> dict:
    i = int(np.argmin(res.min_distance))
    return {
        "d0": float(res.d[i]),
        "eta0": float(res.eta[i]),
        "min_distance": float(res.min_distance[i]),
        "attack": res.attack[i],
        "obstacle_speed": res.obstacle_speed,
    }
