"""Streaming run metrics: running minima and sums, no trajectory needed.

The engine keeps one accumulator row per trial (layout below) and calls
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

import numpy as np
from numba.extending import register_jitable

A_MIN = 0
A_T_MIN = 1
A_AVOID = 2
A_MAX_DEV = 3
A_DETECT = 4
A_RELEASE = 5
A_OUTSIDE = 6
A_FINAL_DEV = 7
A_ACTIVE = 8
N_ACC = 9

METRIC_NAMES = (
    "min_distance",
    "time_of_min_distance",
    "collided",
    "avoidance_time",
    "detection_time",
    "max_path_deviation",
    "final_path_deviation",
    "time_to_rejoin",
)


@register_jitable
def init_metrics(acc):
    """Reset one accumulator row (or a (N_ACC, B) block). Times use -1 for "never"."""
    acc[A_MIN] = np.inf
    acc[A_T_MIN] = 0.0
    acc[A_AVOID] = 0.0
    acc[A_MAX_DEV] = 0.0
    acc[A_DETECT] = -1.0
    acc[A_RELEASE] = -1.0
    acc[A_OUTSIDE] = -1.0
    acc[A_FINAL_DEV] = 0.0
    acc[A_ACTIVE] = 0.0


@register_jitable
def update_metrics(acc, t, separation, active, deviation, dt, tolerance):
    """Fold one step at time t (s) into the accumulators (branch-free, broadcasts)."""
    closer = separation < acc[A_MIN]
    acc[A_T_MIN] = closer * t + (1 - closer) * acc[A_T_MIN]
    acc[A_MIN] = np.minimum(acc[A_MIN], separation)
    acc[A_AVOID] = acc[A_AVOID] + active * dt
    acc[A_MAX_DEV] = np.maximum(acc[A_MAX_DEV], deviation)
    first = active & (acc[A_DETECT] < 0.0)
    acc[A_DETECT] = first * t + (1 - first) * acc[A_DETECT]
    released = (acc[A_ACTIVE] > 0.5) & np.logical_not(active)
    acc[A_RELEASE] = released * t + (1 - released) * acc[A_RELEASE]
    outside = deviation > tolerance
    acc[A_OUTSIDE] = outside * t + (1 - outside) * acc[A_OUTSIDE]
    acc[A_FINAL_DEV] = deviation + 0.0 * acc[A_FINAL_DEV]
    acc[A_ACTIVE] = active + 0.0 * acc[A_ACTIVE]


def finish_metrics(acc: np.ndarray, safety_distance, dt, tolerance) -> dict[str, np.ndarray]:
    """Metrics (dict of (B,) arrays) from accumulators of shape (B, N_ACC)."""
    detect = np.where(acc[:, A_DETECT] < 0, np.nan, acc[:, A_DETECT])
    release = acc[:, A_RELEASE]
    final_ok = (acc[:, A_FINAL_DEV] <= tolerance) & (acc[:, A_ACTIVE] < 0.5)
    rejoin = np.maximum(acc[:, A_OUTSIDE] + dt - release, 0.0)
    rejoin = np.where(np.isnan(detect), 0.0, rejoin)
    rejoin = np.where(final_ok, rejoin, np.nan)
    return {
        "min_distance": acc[:, A_MIN].copy(),
        "time_of_min_distance": acc[:, A_T_MIN].copy(),
        "collided": acc[:, A_MIN] < safety_distance,
        "avoidance_time": acc[:, A_AVOID].copy(),
        "detection_time": detect,
        "max_path_deviation": acc[:, A_MAX_DEV].copy(),
        "final_path_deviation": acc[:, A_FINAL_DEV].copy(),
        "time_to_rejoin": rejoin,
    }
