"""Counter-based noise: distribution, independence of keys and counters, seed handling."""

import numba
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from losavoid.sim.noise import normal, trial_keys, uniform


@numba.njit
def _compiled_uniform(key, counter):
    return uniform(key, counter)


def _draws(fn, key, n):
    with np.errstate(over="ignore"):  # uint64 wrap-around is the point of the mixer
        return np.array([fn(np.uint64(key), np.uint64(c)) for c in range(n)])


def test_uniform_and_normal_moments():
    u = _draws(uniform, 12345, 20000)
    assert u.min() > 0 and u.max() < 1
    assert abs(u.mean() - 0.5) < 0.01 and abs(u.var() - 1 / 12) < 0.003
    z = _draws(normal, 12345, 20000)
    assert abs(z.mean()) < 0.03 and abs(z.std() - 1) < 0.03
    assert abs(np.corrcoef(z[:-1], z[1:])[0, 1]) < 0.03


@given(st.integers(0, 2**64 - 1), st.integers(0, 2**40))
def test_draws_are_pure_functions_of_key_and_counter(key, counter):
    with np.errstate(over="ignore"):
        a = uniform(np.uint64(key), np.uint64(counter))
    assert a == _compiled_uniform(np.uint64(key), np.uint64(counter))  # engine's = Python's
    assert 0.0 < a < 1.0


def test_trial_keys():
    k = trial_keys(7, 4)
    assert k.dtype == np.uint64 and len(set(k.tolist())) == 4
    np.testing.assert_array_equal(k, trial_keys(7, 4))
    children = np.random.SeedSequence(7).spawn(4)
    np.testing.assert_array_equal(k, trial_keys(children, 4))
    raw = np.arange(3, dtype=np.uint64)
    assert trial_keys(raw, 3) is raw
    with pytest.raises(ValueError, match="expected 3 seeds"):
        trial_keys([1, 2], 3)
