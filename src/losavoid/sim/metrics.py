"""Streaming run metrics: running minima and sums, no trajectory needed.

The engine keeps one accumulator tuple per trial (layout below) and calls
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

# accumulator tuple layout (times use -1 for "never")
A_MIN = 0  # running minimum separation (m)
A_T_MIN = 1  # its time (s)
A_AVOID = 2  # time with avoidance on (s)
A_MAX_DEV = 3  # largest path deviation (m)
A_DETECT = 4  # first time avoidance was on (s)
A_RELEASE = 5  # last time avoidance went off (s)
A_OUTSIDE = 6  # last time the deviation exceeded the tolerance (s)
A_FINAL_DEV = 7  # latest deviation (m)
A_ACTIVE = 8  # latest avoidance state (0/1)
N_ACC = 9


@register_jitable
def init_metrics():
    """Fresh accumulators (a tuple, layout ``A_*``)."""
    return (np.inf, 0.0, 0.0, 0.0, -1.0, -1.0, -1.0, 0.0, 0.0)


@register_jitable
def update_metrics(acc, t, separation, active, deviation, dt, tolerance):
    """Fold one step at time t (s) into the accumulators; returns the new tuple.

    Scalar arguments (one trial's step). A tuple, not an array in memory, so the
    compiled kernel keeps it in registers; the branches are on values that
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
    return (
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
    """Metrics (dict of (B,) arrays) from accumulators stored as rows of shape (B, N_ACC)."""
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
