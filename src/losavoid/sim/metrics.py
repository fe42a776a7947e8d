"""Streaming run metrics: running minima and sums, no trajectory needed.

The engine keeps one :class:`Accumulators` record per trial and calls
``update_metrics`` every step; ``finish_metrics`` turns accumulators into the
reported metrics (all SI):

* ``min_distance`` (m): minimum over time and obstacles of the separation
  from the robot's centre to the obstacle's surface (``d - radius``);
* ``time_of_min_distance`` (s);
* ``collided``: ``min_distance < safety_distance``;
* ``avoidance_time`` (s): time with avoidance active;
* ``detection_time`` (s): first time avoidance was on (nan if never);
* ``max_path_deviation`` (m): largest distance from the path;
* ``final_path_deviation`` (m): distance from the path at the end;
* ``time_to_rejoin`` (s): from the last release of avoidance until the robot is
  back within ``rejoin_tolerance`` of the path for good; 0 if it never left,
  nan if it is not back by the end (or avoidance is still on).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable


class MetricParams(NamedTuple):
    """What the metrics are measured against (read with the accumulators by the engine)."""

    safety_distance: float  # dsf (m): collided when the minimum separation is below it
    rejoin_tolerance: float  # m: back on the path when within this


class Accumulators(NamedTuple):
    """One trial's running metrics (times use -1 for "never"); updated by :func:`update_metrics`.

    A tuple, not an array in memory, so the compiled kernel keeps it in registers;
    a batch stores one row per trial in a structured array of this record.
    """

    min_separation: float  # running minimum separation (m)
    time_of_min: float  # its time (s)
    avoidance_time: float  # time with avoidance on (s)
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
def update_metrics(acc, t, separation, active, deviation, dt, tolerance):
    """Fold one step at time t (s) into the accumulators; returns the new record.

    Scalar arguments (one trial's step). The branches are on values that
    rarely change, so a step costs a few well-predicted compares.
    """
    m_min, t_min, avoid, max_dev, detect, release, outside, _final, was_active = acc
    if separation < m_min:
        m_min, t_min = separation, t
    if active:
        avoid += dt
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


def finish_metrics(acc: np.ndarray, safety_distance, dt, tolerance) -> dict[str, np.ndarray]:
    """Metrics (dict of (B,) arrays) from a (B,) structured array of :class:`Accumulators`."""
    detect = np.where(acc["detection_time"] < 0, np.nan, acc["detection_time"])
    release = acc["release_time"]
    final_ok = (acc["final_deviation"] <= tolerance) & (acc["active"] < 0.5)
    rejoin = np.maximum(acc["outside_time"] + dt - release, 0.0)
    rejoin = np.where(np.isnan(detect), 0.0, rejoin)
    rejoin = np.where(final_ok, rejoin, np.nan)
    return {
        "min_distance": acc["min_separation"].copy(),
        "time_of_min_distance": acc["time_of_min"].copy(),
        "collided": acc["min_separation"] < safety_distance,
        "avoidance_time": acc["avoidance_time"].copy(),
        "detection_time": detect,
        "max_path_deviation": acc["max_deviation"].copy(),
        "final_path_deviation": acc["final_deviation"].copy(),
        "time_to_rejoin": rejoin,
    }
