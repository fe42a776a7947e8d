"""Path errors: signs and distances, for every path kind."""

import numba
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from losavoid.paths import (
    PATH_CIRCLE,
    PATH_LINE,
    PATH_WAYPOINTS,
    PathParams,
    circle_errors,
    line_errors,
    segment_table,
    waypoint_errors,
)

c = st.floats(-10, 10)


@given(c, c, st.floats(-np.pi, np.pi), c, c)
def test_line_cross_track_is_signed_distance(x0, y0, th, x, y):
    _e_along, e_cross, heading, curv, ff = line_errors(
        PathParams(PATH_LINE, 0.5, x0=x0, y0=y0, heading=th), x, y, 0.0, 0.5
    )
    # distance from a point to a line
    n = np.array([-np.sin(th), np.cos(th)])
    assert np.isclose(e_cross, np.dot([x - x0, y - y0], n))
    assert heading == th and curv == 0.0 and ff == 0.5


def test_line_left_is_positive_and_along_error_lags():
    p = PathParams(PATH_LINE, 0.5)
    e_along, e_cross, *_ = line_errors(p, 1.0, 0.5, 4.0, 0.5)
    assert e_cross == 0.5  # left of a +x line
    assert e_along == 1.0  # desired point at 2 m, robot at 1 m


@given(st.floats(0.5, 5.0), st.floats(-np.pi, np.pi), st.floats(0.1, 8.0))
def test_circle_errors(r, phi, rho):
    for direction in (1.0, -1.0):
        p = PathParams(PATH_CIRCLE, 0.5, radius=r, direction=direction, phase0=phi)
        x, y = rho * np.cos(phi), rho * np.sin(phi)
        e_along, e_cross, heading, curv, _ = circle_errors(p, x, y, 0.0, 0.5)
        assert np.isclose(abs(e_cross), abs(r - rho))
        assert np.isclose(e_cross, direction * (r - rho))  # ccw: inside is left
        assert abs(e_along) < 1e-9
        assert np.isclose(curv, direction / r)
        assert np.isclose(np.cos(heading), -direction * np.sin(phi), atol=1e-9)


def test_waypoints_nearest_segment_and_end():
    wx, wy = np.array([0.0, 4.0, 4.0]), np.array([0.0, 0.0, 3.0])
    p = PathParams(PATH_WAYPOINTS, 0.5, s0=0.0, length=7.0)
    e_along, e_cross, heading, _, ff = waypoint_errors(p, wx, wy, 3, 4.5, 1.0, 0.0, 0.5)
    assert np.isclose(e_cross, -0.5)  # right of the upward segment
    assert np.isclose(heading, np.pi / 2)
    assert np.isclose(e_along, -5.0)
    # desired point at the end: feed-forward stops
    *_, ff = waypoint_errors(p, wx, wy, 3, 4.0, 3.0, 100.0, 0.5)
    assert ff == 0.0


_FASTMATH = False  # the engine kernel's flags: strict IEEE arithmetic
_CORNERS = np.array([[0.0, 0.0], [5.0, 5.0], [10.0, 5.0], [10.0, 0.0]])


@numba.njit(fastmath=_FASTMATH, error_model="numpy")
def _compiled_waypoint_errors(params, wx, wy, n, x, y, t, cruise, tabled=False):
    if tabled:  # the polyline's segment table, computed once (as the swarm loop does)
        return waypoint_errors(params, wx, wy, n, x, y, t, cruise, segment_table(wx, wy, n))
    return waypoint_errors(params, wx, wy, n, x, y, t, cruise)


@given(
    st.lists(st.tuples(c, c), min_size=2, max_size=5, unique=True),
    c,
    c,
    st.floats(0.0, 30.0),
)
def test_a_segment_table_gives_the_same_errors_bit_for_bit(points, x, y, t):
    """``segs`` (each segment's length, direction and heading computed once) changes no bit
    of the errors, in compiled code (the swarm loop) and in numpy."""
    pts = np.array(points, float)
    wx, wy = pts[:, 0].copy(), pts[:, 1].copy()
    n = len(pts)
    length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    p = PathParams(PATH_WAYPOINTS, 0.5, s0=0.3, length=length)
    want = _compiled_waypoint_errors(p, wx, wy, n, x, y, t, 0.5)
    assert _compiled_waypoint_errors(p, wx, wy, n, x, y, t, 0.5, True) == want
    in_numpy = _compiled_waypoint_errors.py_func
    assert in_numpy(p, wx, wy, n, x, y, t, 0.5, True) == in_numpy(p, wx, wy, n, x, y, t, 0.5)


@given(
    st.integers(1, 2),  # which corner
    st.floats(0.0, 1.0),  # where in the outer wedge
    st.floats(0.01, 1.0),  # how far out (m)
)
def test_outer_corner_ties_go_to_the_earlier_segment_in_numpy_and_compiled_code(corner, u, r):
    """Outside a corner both segments are closest at the corner: rounding must not pick one."""
    wx, wy = _CORNERS[:, 0].copy(), _CORNERS[:, 1].copy()
    length = np.hypot(*np.diff(_CORNERS, axis=0).T).sum()
    p = PathParams(PATH_WAYPOINTS, 0.5, length=length)
    a, b, c = _CORNERS[corner - 1], _CORNERS[corner], _CORNERS[corner + 1]
    n_in = np.array([-(b - a)[1], (b - a)[0]]) / np.hypot(*(b - a))  # left normals
    n_out = np.array([-(c - b)[1], (c - b)[0]]) / np.hypot(*(c - b))
    if n_in @ (c - b) > 0:  # left turn: the outer side is the right
        n_in, n_out = -n_in, -n_out
    d = (1 - u) * n_in + u * n_out  # between the two outer normals: a tie
    x, y = b + r * d / np.hypot(*d)
    want = np.arctan2(*(b - a)[::-1])  # the incoming segment's heading
    for f in (waypoint_errors, _compiled_waypoint_errors):
        _, e_cross, heading, _, _ = f(p, wx, wy, 4, x, y, 0.0, 0.5)
        assert heading == pytest.approx(want, abs=1e-12), f
        assert abs(e_cross) == pytest.approx(r * abs(np.dot(d / np.hypot(*d), n_in)), abs=1e-9)
