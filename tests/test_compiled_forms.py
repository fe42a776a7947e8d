"""The engine's compiled forms of the law's helpers return exactly the numpy forms' bits.

``wrap_angle`` and ``orbit_side`` have branchy overloads for compiled scalars (the step's
critical path); the Python/numpy functions (the robot runtime, certification) keep the
arithmetic. A difference of one bit would make engine and runtime disagree.
"""

import math

import numba
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from losavoid.geometry import wrap_angle
from losavoid.laws.avoidance import SIDE_LEFT, SIDE_LOS_RATE, SIDE_NEAR, orbit_side


@numba.njit(cache=False)
def _wrap_compiled(a):
    return wrap_angle(a)


@numba.njit(cache=False)
def _side_compiled(mode, rising, side_prev, eta_left, lam_rate):
    return orbit_side(mode, rising, side_prev, eta_left, lam_rate)


def _bits(x: float) -> int:
    return int(np.float64(x).view(np.int64))


def _near(a: float, n: int = 40) -> list[float]:
    """a and the n floats on either side of it."""
    out, up, down = [a], a, a
    for _ in range(n):
        up, down = math.nextafter(up, math.inf), math.nextafter(down, -math.inf)
        out += [up, down]
    return out


EDGES = [
    x
    for c in (math.pi, -math.pi, 3 * math.pi, -3 * math.pi, math.pi - 1e-9, 0.0, -0.0)
    for x in _near(c)
]


def test_wrap_compiled_equals_numpy_at_the_edges():
    for a in [*EDGES, math.inf, -math.inf, math.nan, 1e300, -1e300, 5e-324]:
        with np.errstate(invalid="ignore"):
            want = wrap_angle(np.float64(a))
        got = _wrap_compiled(a)
        assert _bits(got) == _bits(want) or (np.isnan(got) and np.isnan(want)), a


@settings(max_examples=400, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6))
def test_wrap_compiled_equals_numpy(a):
    assert _bits(_wrap_compiled(a)) == _bits(wrap_angle(np.float64(a)))


def test_wrap_compiled_on_an_array_is_the_formula():
    a = np.linspace(-20.0, 20.0, 1001)
    np.testing.assert_array_equal(numba.njit(lambda v: wrap_angle(v))(a), wrap_angle(a))


@settings(max_examples=400, deadline=None)
@given(
    st.sampled_from([SIDE_LEFT, SIDE_LOS_RATE, SIDE_NEAR, 7]),
    st.booleans(),
    st.sampled_from([1.0, -1.0]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(allow_nan=True, allow_infinity=True),
)
def test_orbit_side_compiled_equals_numpy(mode, rising, side_prev, eta_left, lam_rate):
    want = orbit_side(mode, rising, side_prev, np.float64(eta_left), np.float64(lam_rate))
    got = _side_compiled(mode, rising, side_prev, eta_left, lam_rate)
    assert _bits(got) == _bits(want)
