"""Path errors: signs and distances, for every path kind."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from losavoid.paths import circle_errors, line_errors, waypoint_errors

c = st.floats(-10, 10)


@given(c, c, st.floats(-np.pi, np.pi), c, c)
def test_line_cross_track_is_signed_distance(x0, y0, th, x, y):
    _e_along, e_cross, heading, curv, ff = line_errors(
        np.array([x0, y0, th, 0.0, 0.0]), x, y, 0.0, 0.5
    )
    # distance from a point to a line
    n = np.array([-np.sin(th), np.cos(th)])
    assert np.isclose(e_cross, np.dot([x - x0, y - y0], n))
    assert heading == th and curv == 0.0 and ff == 0.5


def test_line_left_is_positive_and_along_error_lags():
    p = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    e_along, e_cross, *_ = line_errors(p, 1.0, 0.5, 4.0, 0.5)
    assert e_cross == 0.5  # left of a +x line
    assert e_along == 1.0  # desired point at 2 m, robot at 1 m


@given(st.floats(0.5, 5.0), st.floats(-np.pi, np.pi), st.floats(0.1, 8.0))
def test_circle_errors(r, phi, rho):
    for direction in (1.0, -1.0):
        p = np.array([0.0, 0.0, r, direction, phi])
        x, y = rho * np.cos(phi), rho * np.sin(phi)
        e_along, e_cross, heading, curv, _ = circle_errors(p, x, y, 0.0, 0.5)
        assert np.isclose(abs(e_cross), abs(r - rho))
        assert np.isclose(e_cross, direction * (r - rho))  # ccw: inside is left
        assert abs(e_along) < 1e-9
        assert np.isclose(curv, direction / r)
        assert np.isclose(np.cos(heading), -direction * np.sin(phi), atol=1e-9)


def test_waypoints_nearest_segment_and_end():
    wx, wy = np.array([0.0, 4.0, 4.0]), np.array([0.0, 0.0, 3.0])
    p = np.array([0.0, 7.0, 0, 0, 0])
    e_along, e_cross, heading, _, ff = waypoint_errors(p, wx, wy, 3, 4.5, 1.0, 0.0, 0.5)
    assert np.isclose(e_cross, -0.5)  # right of the upward segment
    assert np.isclose(heading, np.pi / 2)
    assert np.isclose(e_along, -5.0)
    # desired point at the end: feed-forward stops
    *_, ff = waypoint_errors(p, wx, wy, 3, 4.0, 3.0, 100.0, 0.5)
    assert ff == 0.0
