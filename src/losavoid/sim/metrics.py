"""Streaming run metrics: running minima and sums, no trajectory needed.

The engine keeps one :class:`Accumulators` record per trial and calls
``update_metrics`` every step; ``finish_metrics`` turns accumulators into the
reported metrics (all SI):

* ``min_distance`` (m): minimum over time and obstacles of the separation
  from the robot's centre to the obstacle's surface (``d - radius``);
* ``time_of_min_distance`` (s);
* ``safety_violation``: ``min_distance < safety_distance`` (closer than dsf);
* ``contact``: ``min_distance <= 0`` (the robot's centre reached the obstacle's surface);
* ``avoidance_time`` (s): time with avoidance active: the steps ``[t_k, t_k + dt)`` that start
  with avoidance on, times dt. The last sample (``t = duration``) starts no step and is not
  counted, so ``avoidance_time <= duration``;
* ``detection_time`` (s): first time avoidance was on (nan if never);
* ``max_path_deviation`` (m): largest distance from the path;
* ``final_path_deviation`` (m): distance from the path at the end;
* ``time_to_rejoin`` (s): from the last release of avoidance until the robot is
  back within ``rejoin_tolerance`` of the path for good; 0 if it never left,
  nan if it is not back by the end (or avoidance is still on).

Every time is a whole number of steps k times dt, computed from k as
:func:`steps_to_seconds` does (``k / (1/dt)`` when ``1/dt`` is a whole number), so
``avoidance_time`` is ``3.68``, not a running sum such as ``3.6799999999999655``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable

from losavoid.sim.sensors import range_to_surface


class MetricParams(NamedTuple):
    """What the metrics are measured against (read with the accumulators by the engine)."""

    safety_distance: float  # dsf (m): a safety violation when the minimum separation is below it
    rejoin_tolerance: float  # m: back on the path when within this


class Accumulators(NamedTuple):
    """One trial's running metrics (times use -1 for "never"); updated by :func:`update_metrics`.

    A tuple, not an array in memory, so the compiled kernel keeps it in registers;
    a batch stores one row per trial in a structured array of this record.
    """

    min_separation: float  # running minimum separation (m)
    time_of_min: float  # its time (s)
    avoidance_steps: float  # number of steps with avoidance on
    max_deviation: float  # largest path deviation (m)
    detection_time: float  # first time avoidance was on (s)
    release_time: float  # last time avoidance went off (s)
    outside_time: float  # last time the deviation exceeded the tolerance (s)
    final_deviation: float  # latest deviation (m)
    active: float  # latest avoidance state (0/1)


@register_jitable
def init_metrics():
    """Fresh :class:`Accumulators`."""
    return Accumulators(np.inf, 0.0, 0.0, 0.0, -1.0, -1.0, -1.0, 0.0, 0.0)


@register_jitable
def update_metrics(acc, t, separation, active, deviation, tolerance):
    """Fold one step at time t (s) into the accumulators; returns the new record.

    Scalar arguments (one trial's step). The branches are on values that
    rarely change, so a step costs a few well-predicted compares.
    """
    m_min, t_min, avoid, max_dev, detect, release, outside, _final, was_active = acc
    if separation < m_min:
        m_min, t_min = separation, t
    if active:
        avoid += 1.0
        if detect < 0.0:
            detect = t
    elif was_active > 0.5:
        release = t
    if deviation > max_dev:
        max_dev = deviation
    if deviation > tolerance:
        outside = t
    return Accumulators(
        m_min,
        t_min,
        avoid,
        max_dev,
        detect,
        release,
        outside,
        deviation,
        1.0 if active else 0.0,
    )


@register_jitable
def fold_separation(acc, t, separation):
    """Fold only a separation (m) at time t (s) into the running minimum; returns the new record.

    ``update_metrics`` does the same to its ``separation`` (a strict ``<``: the earlier
    time wins a tie). The engine calls it for a step whose separation it evaluated late
    (``update_metrics`` of that step then got ``inf``, which changes no minimum).
    """
    if separation < acc.min_separation:
        return Accumulators(
            separation,
            t,
            acc.avoidance_steps,
            acc.max_deviation,
            acc.detection_time,
            acc.release_time,
            acc.outside_time,
            acc.final_deviation,
            acc.active,
        )
    return acc


@register_jitable(inline="always")
def fold_pending(acc, pending, lo, hi, dx, dy, t, radius):
    """One step's separation, known only to lie in ``[lo, hi]`` (m), folded in lazily.

    ``pending`` is ``(has, lo, hi, dx, dy, t)``: the step held back because it may be a
    new minimum, with its offset to the obstacle's centre (m) and time (s). A step that
    cannot be below the minimum so far, nor below the pending one, is dropped; one surely
    below the pending one replaces it; when the two cannot be told apart, both are
    evaluated exactly (``range_to_surface``, the obstacle's ``radius`` in m) and folded in time
    order. The engine folds a still-pending step in before any exactly evaluated one and
    at the end, so the minimum and its time are bit for bit those of folding every step.
    Returns ``(acc, pending)``.
    """
    has, p_lo, p_hi, p_dx, p_dy, p_t = pending
    if lo >= acc.min_separation or (has and lo >= p_hi):
        return acc, pending  # not below the minimum so far: its value is never needed
    if not has or hi < p_lo:  # surely below the pending one: replaces it
        return acc, (True, lo, hi, dx, dy, t)
    acc = fold_separation(acc, p_t, range_to_surface(p_dx, p_dy, radius))  # too close to tell
    acc = fold_separation(acc, t, range_to_surface(dx, dy, radius))
    return acc, (False, lo, hi, dx, dy, t)


def steps_to_seconds(steps, dt):
    """``steps`` whole steps of ``dt`` seconds, in seconds, as close to the decimal as floats go.

    When ``1/dt`` is a whole number n (dt = 0.01, 0.02, 0.05, ...), ``steps / n`` is the
    float nearest to the exact time; otherwise ``steps * dt``. Broadcasts.
    """
    steps, dt = np.asarray(steps, float), np.asarray(dt, float)
    n = np.rint(1.0 / dt)
    whole = np.abs(n * dt - 1.0) <= 1e-12
    return np.where(whole, steps / np.where(whole, n, 1.0), steps * dt)


def _steps(t, dt):
    """Step index of a time t = k dt (s) taken in the engine (-1 stays -1: "never")."""
    return np.where(t < 0, -1.0, np.rint(t / dt))


_BLOCK = 1 << 16  # trials per block of finish_metrics: its temporaries stay small


def _part(x, s: slice):
    return x[s] if np.ndim(x) else x


def finish_metrics(acc: np.ndarray, safety_distance, dt, tolerance) -> dict[str, np.ndarray]:
    """Metrics (dict of (B,) arrays) from a (B,) structured array of :class:`Accumulators`.

    ``safety_distance``, ``dt``, ``tolerance``: floats or (B,) arrays. A large
    batch is finished block by block into the output arrays, so the temporaries
    of the step-to-seconds arithmetic never hold B floats each.
    """
    b = len(acc)
    if b > _BLOCK:
        out: dict[str, np.ndarray] = {}
        for a in range(0, b, _BLOCK):
            s = slice(a, a + _BLOCK)
            part = _finish_block(
                acc[s], _part(safety_distance, s), _part(dt, s), _part(tolerance, s)
            )
            if not out:
                out = {k: np.empty(b, v.dtype) for k, v in part.items() if k not in _VIEWS}
            for name, values in out.items():
                values[s] = part[name]
        out.update({name: acc[field] for name, field in _VIEWS.items()})
        return {name: out[name] for name in part}  # the same order as one block's
    return _finish_block(acc, safety_distance, dt, tolerance)


_VIEWS = {
    "min_distance": "min_separation",
    "max_path_deviation": "max_deviation",
    "final_path_deviation": "final_deviation",
}


def _finish_block(acc: np.ndarray, safety_distance, dt, tolerance) -> dict[str, np.ndarray]:
    k_detect = _steps(acc["detection_time"], dt)
    k_release = _steps(acc["release_time"], dt)
    k_outside = _steps(acc["outside_time"], dt)
    detect = np.where(k_detect < 0, np.nan, steps_to_seconds(k_detect, dt))
    final_ok = (acc["final_deviation"] <= tolerance) & (acc["active"] < 0.5)
    rejoin = steps_to_seconds(np.maximum(k_outside + 1.0 - k_release, 0.0), dt)
    rejoin = np.where(np.isnan(detect), 0.0, rejoin)
    rejoin = np.where(final_ok, rejoin, np.nan)
    separation = acc["min_separation"]
    return {  # views of the accumulator columns where a metric is one: no copies of B floats
        "min_distance": separation,
        "time_of_min_distance": steps_to_seconds(_steps(acc["time_of_min"], dt), dt),
        "safety_violation": separation < safety_distance,
        "contact": separation <= 0.0,
        # the last sample starts no step: an avoidance still on at the end is not counted twice
        "avoidance_time": steps_to_seconds(
            np.maximum(acc["avoidance_steps"] - (acc["active"] > 0.5), 0.0), dt
        ),
        "detection_time": detect,
        "max_path_deviation": acc["max_deviation"],
        "final_path_deviation": acc["final_deviation"],
        "time_to_rejoin": rejoin,
    }
