"""Geometry conventions (docs/theory.md) and relative kinematics against finite differences."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from losavoid.geometry import (
    HALF_PI,
    bearing_from_los,
    distance,
    eta_from_bearing,
    eta_from_los,
    eta_rate,
    los_angle,
    los_rate,
    range_rate,
    wrap_angle,
)

angles = st.floats(-50.0, 50.0, allow_nan=False)
coords = st.floats(-20.0, 20.0, allow_nan=False)


@given(angles)
def test_wrap_angle_range_and_congruence(a):
    w = wrap_angle(a)
    assert -np.pi <= w < np.pi
    assert np.isclose(np.cos(w), np.cos(a), atol=1e-9) and np.isclose(
        np.sin(w), np.sin(a), atol=1e-9
    )


def test_wrap_angle_broadcasts_and_keeps_minus_pi():
    out = wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi, 0.1]))
    np.testing.assert_allclose(out, [-np.pi, -np.pi, -np.pi, 0.1])


def test_eta_conventions():
    # heading straight at the obstacle: eta = +pi/2
    assert np.isclose(eta_from_los(0.3, 0.3), HALF_PI)
    # obstacle abeam on the LEFT (lambda = psi + pi/2): eta = 0
    assert np.isclose(eta_from_los(0.3, 0.3 + HALF_PI), 0.0)
    # obstacle abeam on the right: eta = -pi... wrapped to [-pi, pi)
    assert np.isclose(abs(eta_from_los(0.0, -HALF_PI)), np.pi)
    # inertial LOS angle: obstacle north of the robot is +pi/2
    assert np.isclose(los_angle(1.0, 1.0, 1.0, 3.0), HALF_PI)


@given(angles, angles)
def test_eta_from_bearing_equals_eta_from_los(heading, los):
    a = eta_from_los(heading, los)
    b = eta_from_bearing(bearing_from_los(heading, los))
    assert np.isclose(np.cos(a), np.cos(b), atol=1e-9) and np.isclose(
        np.sin(a), np.sin(b), atol=1e-9
    )


@settings(max_examples=200)
@given(
    coords,
    coords,
    angles,
    st.floats(0.0, 2.0),
    st.floats(-2.0, 2.0),
    coords,
    coords,
    angles,
    st.floats(0.0, 2.0),
)
def test_relative_kinematics_match_finite_differences(xr, yr, psi_r, vr, wr, xo, yo, psi_o, vo):
    d0 = distance(xr, yr, xo, yo)
    if d0 < 0.5:
        return
    h = 1e-6

    def state(t):
        # robot on its arc (constant speed, turn rate), obstacle on a straight line
        psi = psi_r + wr * t
        if abs(wr) > 1e-3:
            x = xr + vr / wr * (np.sin(psi) - np.sin(psi_r))
            y = yr - vr / wr * (np.cos(psi) - np.cos(psi_r))
        else:
            x, y = xr + vr * t * np.cos(psi_r), yr + vr * t * np.sin(psi_r)
        ox, oy = xo + vo * t * np.cos(psi_o), yo + vo * t * np.sin(psi_o)
        lam = los_angle(x, y, ox, oy)
        return distance(x, y, ox, oy), lam, eta_from_los(psi, lam)

    (d_m, l_m, e_m), (d_p, l_p, e_p) = state(-h), state(h)
    eta0 = eta_from_los(psi_r, los_angle(xr, yr, xo, yo))
    assert np.isclose((d_p - d_m) / (2 * h), range_rate(vr, eta0, vo, psi_o, psi_r), atol=1e-5)
    assert np.isclose(
        wrap_angle(l_p - l_m) / (2 * h), los_rate(d0, vr, eta0, vo, psi_o, psi_r), atol=1e-4
    )
    assert np.isclose(
        wrap_angle(e_p - e_m) / (2 * h), eta_rate(d0, vr, wr, eta0, vo, psi_o, psi_r), atol=1e-4
    )


def test_eta_rate_obstacle_term_sign_is_plus():
    # robot at rest, obstacle moving: eta' = + Vo cos(eta + psi_o - psi_r) / d (docs/theory.md fix)
    val = eta_rate(2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
    assert np.isclose(val, 0.5)
