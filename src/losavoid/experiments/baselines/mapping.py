"""From a holonomic velocity to unicycle commands, and back (shared by orca, vo, apf).

A velocity-space method returns a desired planar velocity ``u`` (m/s). The
unicycle follows it with a heading loop and a speed that vanishes when facing
away from ``u``::

    e   = wrap(atan2(u_y, u_x) - psi)            heading error, rad
    w   = k_h * e                                 turn rate, rad/s (k_h: follower heading gain)
    v   = |u| * max(cos e, 0)                     speed, m/s

then the harness clips both to the robot's limits. Conversely the follower's
commands ``(v_tr, w_tr)`` give the nominal (preferred) velocity
``v_tr * (cos, sin)(psi + w_tr / k_h)``: the direction the heading loop is
turning towards.

:func:`nominal_xy` and :func:`unicycle_command` are the formulas, for scalars
(compiled, in the harness's kernel) and numpy arrays alike; the other two
functions are their (B, 2) array forms.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

from losavoid.geometry import wrap_angle


@register_jitable(inline="always")
def nominal_xy(heading, speed_nominal, turn_nominal, heading_gain):
    """The follower's commands as a planar velocity ``(u_x, u_y)`` (m/s); broadcasts."""
    aim = heading + turn_nominal / np.maximum(heading_gain, 1e-9)
    return speed_nominal * np.cos(aim), speed_nominal * np.sin(aim)


@register_jitable(inline="always")
def unicycle_command(ux, uy, heading, heading_gain):
    """Speed (m/s) and turn rate (rad/s) that follow the planar velocity ``(ux, uy)``."""
    norm = np.hypot(ux, uy)
    e = wrap_angle(np.arctan2(uy, ux) - heading) * (norm > 1e-9)  # 0 for a null velocity
    return norm * np.maximum(np.cos(e), 0.0), heading_gain * e


def nominal_velocity(heading, speed_nominal, turn_nominal, heading_gain):
    """The follower's commands as a planar velocity (B, 2), m/s."""
    return np.stack(nominal_xy(heading, speed_nominal, turn_nominal, heading_gain), axis=-1)


def unicycle_commands(u, heading, heading_gain):
    """Speed (m/s) and turn rate (rad/s) that follow the planar velocity ``u`` (B, 2)."""
    return unicycle_command(u[..., 0], u[..., 1], heading, heading_gain)
