"""The measuring stick for bench_engine.py: the standard encounter as one minimal fused kernel.

This is NOT part of losavoid and must not be imported by it (docs/architecture.md,
principle 2: the library has one code path). It is the fastest simple code of
exactly the closed loop the engine runs for the standard encounter, written
once, here, so that the engine's speed can be reported as a fraction of what
this machine can do:

* unicycle at constant commanded speed on ``path: none`` (hold course), exact
  zero-order-hold step (chord of the arc, as the engine), the heading carried
  as a unit vector too, so that a step without avoidance is a few flops;
* one obstacle at constant velocity;
* ``range`` trigger: avoidance on while ``d <= R``;
* ``psi' = clip(-k * eta, -limit, limit)`` with
  ``eta = wrap(psi - (lambda_noisy - pi/2))``;
* Gaussian bearing noise from a counter-based generator (SplitMix64 of
  key + counter, Box-Muller, both draws of each pair used);
* running minimum of the distance.

Struct of arrays in, one float per trial out; ``numba.prange`` over trials,
the time loop inside, everything in registers.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_INV53 = 1.0 / 9007199254740992.0


@numba.njit(inline="always")
def _u01(key, counter):
    z = key + (counter + np.uint64(1)) * _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    z = z ^ (z >> np.uint64(31))
    return (float(z >> np.uint64(11)) + 0.5) * _INV53


@numba.njit(parallel=True, cache=True, fastmath=False)
def roof_kernel(
    x0, y0, psi0, speed, gain, limit, radius, ox0, oy0, ovx, ovy, sigma, dt, steps, keys
):
    """Minimum robot-obstacle distance (m) of each trial over ``steps`` steps of ``dt`` s."""
    n = x0.shape[0]
    out = np.empty(n)
    two_pi = 2.0 * math.pi
    for i in numba.prange(n):
        x, y, psi = x0[i], y0[i], psi0[i]
        ox, oy = ox0[i], oy0[i]
        v, k, lim, r2, sig, key = speed[i], gain[i], limit[i], radius[i] ** 2, sigma[i], keys[i]
        vdt = v * dt
        c, sn = math.cos(psi), math.sin(psi)  # heading kept as a unit vector too
        dvx, dvy = ovx[i] * dt, ovy[i] * dt
        dmin2 = np.inf
        pair_at = -1  # Box-Muller pair cached: both draws of a pair are used
        z0 = z1 = 0.0
        for s in range(steps + 1):
            dx, dy = ox - x, oy - y
            d2 = dx * dx + dy * dy
            dmin2 = min(dmin2, d2)
            if s == steps:
                break
            if d2 <= r2:  # the law reads the (noisy) bearing only while avoiding
                pair = s >> 1
                if pair != pair_at:
                    cnt = np.uint64(2 * pair)
                    u1 = _u01(key, cnt)
                    u2 = _u01(key, cnt + np.uint64(1))
                    rad = math.sqrt(-2.0 * math.log(u1))
                    z0, z1 = rad * math.cos(two_pi * u2), rad * math.sin(two_pi * u2)
                    pair_at = pair
                nz = z1 if s & 1 else z0
                lam = math.atan2(dy, dx) + sig * nz
                eta = psi - lam + 0.5 * math.pi
                while eta >= math.pi:
                    eta -= two_pi
                while eta < -math.pi:
                    eta += two_pi
                w = min(max(-k * eta, -lim), lim)
                # exact arc: chord V dt sin(h)/h along psi + h, h = w dt / 2, by rotations
                half = 0.5 * w * dt
                ch, sh = math.cos(half), math.sin(half)
                sinc = sh / half if half != 0.0 else 1.0
                cm, sm = c * ch - sn * sh, sn * ch + c * sh  # heading + half
                x += vdt * sinc * cm
                y += vdt * sinc * sm
                c, sn = cm * ch - sm * sh, sm * ch + cm * sh  # heading + 2 half
                psi += w * dt
            else:  # straight on
                x += vdt * c
                y += vdt * sn
            ox += dvx
            oy += dvy
        out[i] = math.sqrt(dmin2)
    return out


def roof_inputs(scenario_dict: dict, n: int) -> tuple:
    """The kernel's arrays for ``n`` copies of a standard-encounter scenario mapping."""
    r, a, o = scenario_dict["robot"], scenario_dict["avoidance"], scenario_dict["obstacles"][0]

    def full(v):
        return np.full(n, float(v))

    dt = float(scenario_dict["dt"])
    steps = round(scenario_dict["duration"] / dt)
    return (
        full(r["start"]["x"]),
        full(r["start"]["y"]),
        full(r["start"]["heading"]),
        full(r["speed"]),
        full(a["gain"]),
        full(r["turn_rate_limit"]),
        full(a["detection_radius"]),
        full(o["start"]["x"]),
        full(o["start"]["y"]),
        full(o["velocity"]["x"]),
        full(o["velocity"]["y"]),
        full(scenario_dict["sensor"]["bearing_noise"]),
        dt,
        steps,
        np.arange(n, dtype=np.uint64),
    )
