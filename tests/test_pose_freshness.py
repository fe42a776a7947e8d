"""Pose freshness: capture stamps that do not advance in step with arrivals are refused."""

import itertools
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from losavoid.robot.freshness import BodyFreshness, FreshnessRules, frame_advances
from losavoid.robot.mocap import BodyPose, PoseSource


def _stream(n=50, dt=0.01, t0=100.0, r0=5.0, delay=0.003):
    return [(t0 + i * dt, r0 + i * dt + delay) for i in range(n)]


def test_a_steady_stream_is_all_fresh_with_jitter():
    f = BodyFreshness()
    for i, (c, r) in enumerate(_stream(500)):
        jitter = 0.02 * ((i * 7919) % 5) / 5  # up to 20 ms of arrival jitter
        assert f.admit(c, r + jitter, i % 65536)


def test_a_repeated_datagram_is_refused_and_named():
    f = BodyFreshness()
    assert f.admit(1.0, 10.0, 7)
    for k in range(5):  # a relay sending the same datagram again and again
        assert not f.admit(1.0, 10.01 + 0.01 * k, 7)
    assert f.cause().startswith("5 repeated since the last fresh pose")
    assert "did not advance" in f.cause()


def test_reordered_and_backwards_stamps_are_refused():
    f = BodyFreshness()
    assert f.admit(2.0, 10.0)
    assert not f.admit(1.99, 10.01)
    assert "reordered" in f.cause()
    assert f.admit(2.01, 10.02)  # the stream goes on
    assert f.cause() == ""


def test_poses_delivered_a_second_late_are_refused():
    f = BodyFreshness()
    for c, r in _stream(20):
        assert f.admit(c, r)
    c, r = _stream(21)[-1]
    assert not f.admit(c, r + 1.0)  # the next pose, held back 1 s by a relay
    assert "delayed: 0.99" in f.cause()  # (less the drift allowance)


def test_a_slowly_growing_delay_is_caught_once_it_passes_max_lag():
    f = BodyFreshness(FreshnessRules(max_lag=0.1, clock_tolerance=1e-3))
    ok = []
    for i in range(400):  # 10 ms frames; the relay adds 1 ms more delay to each
        ok.append(f.admit(i * 0.01, i * 0.01 + 0.001 * i))
    first_refused = ok.index(False)
    assert 90 <= first_refused <= 105  # ~0.1 s of extra delay (plus the drift allowance)


def test_a_stamp_jumping_ahead_is_refused_and_the_genuine_stream_continues():
    f = BodyFreshness()
    for c, r in _stream(10):
        f.admit(c, r)
    c, r = _stream(11)[-1]
    assert not f.admit(c + 50.0, r)
    assert "jumps ahead" in f.cause()
    assert f.admit(c, r)


def test_lsmc_frame_numbers_wrap_at_65536():
    assert frame_advances(0, 65535) and frame_advances(3, 65530)
    assert not frame_advances(65530, 3) and not frame_advances(5, 5)
    f = BodyFreshness()
    for i in range(65530, 65545):  # across the wrap
        assert f.admit(i * 0.01, i * 0.01 + 0.002, i % 65536)
    # a fresh capture time with the frame number of an old datagram: refused
    assert not f.admit(65545 * 0.01, 65545 * 0.01 + 0.002, 65540 % 65536)


@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(0, 1e3)), max_size=40))
def test_kept_stamps_strictly_increase_whatever_arrives(samples):
    f = BodyFreshness()
    kept = [c for c, r in sorted(samples, key=lambda s: s[1]) if f.admit(c, r)]
    assert all(b > a for a, b in itertools.pairwise(kept))


@pytest.mark.parametrize("bad", [{"max_lag": math.nan}, {"max_lag": 0}, {"clock_tolerance": -1}])
def test_rules_refuse_bad_thresholds(bad):
    with pytest.raises(ValueError):
        FreshnessRules(**bad)


def test_every_source_stores_only_fresh_poses_and_names_the_cause():
    """The base class does it: LSMC, NatNet, motioncapture, ROS 2 and replay all go through
    ``PoseSource._store``. A frozen pose is never re-stored, so it ages out."""
    src = PoseSource("test://")
    p = BodyPose("robot", 1.0, 2.0, 0.0, 0.0, True, 5.0, 100.0)
    src._store([p])
    src._store([BodyPose("robot", 1.0, 2.0, 0.0, 0.0, True, 5.0, 100.5)])  # repeated
    assert src.latest("robot").receive_time == 100.0
    assert "1 repeated" in src.stale_cause("robot")
    bad = BodyPose("robot", math.nan, 2.0, 0.0, 0.0, False, 5.0, 100.6)
    src._store([bad])  # an invalid pose is always stored: the runtime stops on it
    assert src.latest("robot") is bad


def test_a_replayed_log_with_a_frozen_pose_ages_out(monkeypatch):
    """replay:// pose sources go through the same check: a log whose robot pose froze (its
    capture stamp repeated) plays back as a pose that stops being refreshed."""
    import time

    from losavoid.robot import log as log_mod
    from losavoid.robot.mocap import ReplayPoseSource

    def body(t):
        return {"name": "robot", "x": t, "y": 0.0, "yaw": 0.0, "valid": True, "capture_t": t}

    records = [{"t": 0.01 * k, "bodies": [body(min(0.01 * k, 0.1))]} for k in range(30)]

    class Log:
        poses = records

    monkeypatch.setattr(log_mod, "read_log", lambda path: Log)
    src = ReplayPoseSource("x.mcap", speed=1.0)
    try:
        time.sleep(0.5)
        p = src.latest("robot")
        assert p.capture_time == pytest.approx(0.1)
        assert time.monotonic() - p.receive_time > 0.15  # not refreshed by the repeats
        assert "repeated" in src.stale_cause("robot")
    finally:
        src.close()
