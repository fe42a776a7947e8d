"""``vo``'s pruned search of its fan chooses what scoring the whole fan chooses.

``vo.vo_command`` skips headings and candidates by bounds, scores the speed-0 velocity
once and returns early inside an obstacle's clearance; the choice must be numpy's
argmin over every candidate (the nominal velocity first, then the fan), scored one by
one with the same formula. Both run as plain Python (no kernel compiled).
"""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from losavoid.experiments.baselines.mapping import nominal_xy, unicycle_command
from losavoid.experiments.baselines.vo import VoParams, time_to_collision, vo_command

KH, VMAX, SAFETY = 1.5, 0.7, 0.3


def _full_fan(cp, fan, heading, v_nom, w_nom, obs):
    """Every candidate scored, numpy's argmin: ``(speed, turn rate, active)``."""
    horizon, margin, weight = cp[0], cp[1], cp[2]
    rho = SAFETY + margin

    def cost(ux, uy, nx, ny):
        ttc = math.inf
        for px, py, ox, oy, r in obs:
            t = time_to_collision(px, py, ux - ox, uy - oy, r + rho)
            if t <= horizon:
                ttc = min(ttc, t)
        return math.hypot(ux - nx, uy - ny) + weight / ttc if ttc > 0 else math.inf

    nx, ny = nominal_xy(heading, v_nom, w_nom, KH)
    us = [(nx, ny)] + [
        (
            VMAX * fan[0, c] * np.cos(heading + fan[1, c]),
            VMAX * fan[0, c] * np.sin(heading + fan[1, c]),
        )
        for c in range(fan.shape[1])
    ]
    with np.errstate(invalid="ignore"):
        best = int(np.argmin([cost(ux, uy, nx, ny) for ux, uy in us]))
    if best == 0:
        return v_nom, w_nom, False
    return (*unicycle_command(us[best][0], us[best][1], heading, KH), True)


@st.composite
def _obstacle(draw, spread=math.pi):
    """An obstacle 0.3-4 m away within ``spread`` (rad) of the x axis, mostly closing in:
    ``(x, y, vx, vy, radius)`` (m, m/s)."""
    dist, bearing = draw(st.floats(0.3, 4.0)), draw(st.floats(-spread, spread))
    speed, off = draw(st.floats(0.0, 1.0)), draw(st.floats(-1.0, 1.0))
    return (
        dist * math.cos(bearing),
        dist * math.sin(bearing),
        -speed * math.cos(bearing + off),
        -speed * math.sin(bearing + off),
        draw(st.sampled_from([0.2, 0.5])),
    )


@settings(max_examples=500, deadline=None)
@given(
    heading=st.floats(-math.pi, math.pi),
    v_nom=st.floats(0.05, VMAX),
    w_nom=st.floats(-1.0, 1.0),
    ahead=_obstacle(spread=0.6),
    others=st.lists(_obstacle(), max_size=2),
    n_headings=st.sampled_from([8, 15, 24]),
    weight=st.sampled_from([0.3, 1.0, 4.0]),
)
def test_the_pruned_fan_chooses_what_the_whole_fan_chooses(
    heading, v_nom, w_nom, ahead, others, n_headings, weight
):
    """Mostly threatened steps: the first obstacle lies near the nominal velocity's way."""
    aim = heading + w_nom / KH
    c, s = math.cos(aim), math.sin(aim)
    obs = [(c * x - s * y, s * x + c * y, c * vx - s * vy, s * vx + c * vy, r)
           for x, y, vx, vy, r in [ahead, *others]]  # fmt: skip
    cp, fan = VoParams(n_headings=n_headings, weight=weight).compiled()
    rx, ry, ovx, ovy, radius = (np.array(col, float) for col in zip(*obs, strict=True))
    with np.errstate(divide="ignore", invalid="ignore"):  # weight / 0 is inf, as compiled
        got = vo_command(cp, fan, heading, v_nom, w_nom, rx, ry, ovx, ovy, radius,
                         np.ones(len(obs), np.bool_), KH, VMAX, SAFETY)  # fmt: skip
    want = _full_fan(cp, fan, heading, v_nom, w_nom, obs)
    assert got[2] == want[2]
    np.testing.assert_allclose(got[:2], want[:2], rtol=0, atol=1e-12)


def test_inside_a_clearance_the_nominal_velocity_is_kept():
    """Every candidate's time to collision is 0 there: all costs inf, the argmin the first."""
    cp, fan = VoParams().compiled()
    one = np.ones(1)
    with np.errstate(divide="ignore"):
        got = vo_command(cp, fan, 0.3, 0.5, 0.2, 0.4 * one, 0.1 * one, -0.5 * one, 0.0 * one,
                         0.25 * one, np.ones(1, np.bool_), KH, VMAX, SAFETY)  # fmt: skip
    assert (
        got == (0.5, 0.2, False) == _full_fan(cp, fan, 0.3, 0.5, 0.2, [(0.4, 0.1, -0.5, 0.0, 0.25)])
    )
