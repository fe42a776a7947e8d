"""The rig end to end: virtual robot and runtime as processes over a pty and loopback UDP.

Faults are injected by the rig's proxy; every figure asserted here is measured by the rig
(wheel speeds from the firmware's TELEM, time-stamped on this machine).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from losavoid.rig.faults import parse_fault
from losavoid.rig.sil import ramp_down_time, run_sil

HERE = Path(__file__).parent
# LOSAVOID_RIG_FAKE=1 runs the PC side against the tests' fake robot instead (debugging).
ROBOT = (
    [sys.executable, str(HERE / "fake_virtual_robot.py")]
    if os.environ.get("LOSAVOID_RIG_FAKE")
    else None
)
RATE, TTL = 50.0, 0.2
PERIOD = 1.0 / RATE


def _sil(tmp_path, faults, duration=3.0, seed=0, scenario="thesis-2", start_delay=0.5):
    return run_sil(
        scenario,
        tmp_path,
        [parse_fault(f) for f in faults],
        rate=RATE,
        start_delay=start_delay,
        ttl=TTL,
        duration=duration,
        seed=seed,
        robot_command=ROBOT,
        plots=False,
    )


def _setpoint_bound(f) -> float:
    """The firmware's own stop: its wheel setpoint must be zero within ttl + one control period
    + its ramp-down from the speed at the fault (deceleration limit), to within the TELEM
    interval that resolves it."""
    return TTL + PERIOD + ramp_down_time(f) + f["resolution"]


def _wheel_lag(f) -> float:
    """How long the measured wheels may trail a zero setpoint: the motors' settling time, five
    mechanical time constants of the virtual robot's motors (a first-order lag within 1%)."""
    from losavoid.rig.virtual import PlantParams

    return 5.0 * PlantParams().tau


@pytest.mark.parametrize("trial", range(3))
def test_link_cut_stops_the_wheels_within_ttl_and_a_period(tmp_path, trial):
    s = _sil(tmp_path, ["link-cut@1.0"], duration=2.5, seed=trial)
    (f,) = s["faults"]
    assert f["stop_latency"] is not None, "the wheels never stopped"
    assert f["setpoint_zero_latency"] <= _setpoint_bound(f), f
    assert f["stop_latency"] <= f["setpoint_zero_latency"] + _wheel_lag(f) + f["resolution"], f
    assert s["runtime"]["status"] == "estop"  # it saw the telemetry go silent


def test_drops_and_corruption_never_act_on_a_bad_frame_and_the_run_completes(tmp_path):
    s = _sil(tmp_path, ["drop:0.2@0", "corrupt:0.2@0", "forge@1.0", "replay@1.5"], duration=3.0)
    assert s["runtime"]["status"] == "completed", s["runtime"]
    link = s["link"]["to_robot"]
    assert link["dropped"] > 10 and link["corrupted"] > 10
    rej = s["firmware_rejected"]
    # every corrupted frame was rejected by its framing or CRC (a flip that makes a 0x00 splits
    # a frame in two, each rejected): none got through to be acted on
    assert rej["crc"] + rej["sync"] + rej["length"] + rej["decode"] >= link["corrupted"]
    assert rej["tag"] == 1  # the forged frame, and nothing else
    assert rej["seq"] == 1  # the replayed frame
    pc = s["runtime"]["pc_rejected"]
    corrupted_to_pc = s["link"]["corrupted_to_runtime_while_read"]
    assert pc["crc"] + pc["sync"] + pc["length"] + pc["decode"] >= corrupted_to_pc > 10
    forge = next(f for f in s["faults"] if f["kind"] == "forge")
    assert forge["rejected_at_robot"]["tag"] == 1


def test_mocap_stop_stops_the_robot(tmp_path):
    s = _sil(tmp_path, ["mocap-stop@1.0"], duration=3.0)
    (f,) = s["faults"]
    r = s["runtime"]
    assert r["status"] == "estop" and "old" in r["reason"]
    # the runtime's e-stop, not the firmware's ttl: the e-stop came after the pose went stale
    assert r["t_end"] - r["t_arm"] >= 1.0 + r["max_pose_age"] - PERIOD
    # and the robot stopped: setpoint zero, then the wheels at rest. (The chain - detection at
    # a tick, ESTOP through the link, the virtual robot's own scheduling - is timed in the
    # summary; on a loaded machine its last link is not the system under test, so the bound
    # here is loose.)
    assert f["setpoint_zero_latency"] is not None and f["stop_latency"] is not None
    assert f["setpoint_zero_latency"] <= r["max_pose_age"] + 0.5
    assert f["stop_latency"] <= f["setpoint_zero_latency"] + _wheel_lag(f) + f["resolution"], f


def test_a_frozen_pose_stream_stops_the_robot_within_the_freshness_limit(tmp_path):
    """A relay that keeps sending one pose datagram: the receive time stays fresh, the capture
    stamp does not advance. The robot is at rest within max_pose_age plus the firmware's
    controlled stop (ramp under the deceleration limit, then the wheel PID's brake)."""
    s = _sil(tmp_path, ["mocap-freeze@1.0"], duration=3.0)
    (f,) = s["faults"]
    r = s["runtime"]
    assert r["status"] == "estop" and "repeated" in r["reason"], r["reason"]
    assert f["speed_at_fault"] > 0.1  # moving when the stream froze
    assert r["t_end"] - r["t_arm"] <= f["t"] + r["max_pose_age"] + 0.5
    assert f["setpoint_zero_latency"] is not None and f["stop_latency"] is not None
    assert f["setpoint_zero_latency"] <= r["max_pose_age"] + ramp_down_time(f) + 0.5, f
    assert f["stop_latency"] <= f["setpoint_zero_latency"] + _wheel_lag(f) + f["resolution"], f


def test_sigkill_of_the_runtime_leaves_the_firmware_to_stop_the_motors(tmp_path):
    s = _sil(tmp_path, ["kill-runtime@1.0"], duration=3.0)
    (f,) = s["faults"]
    assert s["runtime_exit"] == -9
    assert f["stop_latency"] is not None, "the wheels never stopped"
    assert f["setpoint_zero_latency"] <= _setpoint_bound(f), f
    assert f["stop_latency"] <= f["setpoint_zero_latency"] + _wheel_lag(f) + f["resolution"], f
    assert s["control_ticks"] > 20  # the killed runtime's log prefix was recovered and read


def test_thesis_case_3_in_the_rig_matches_the_simulator(tmp_path):
    """Case 3 with the hand-pushed (wiggly) obstacle, controller starting at t = 5 s.

    Run for 18 s of control: the closest approach is at about 15 s, so the minimum over the
    run is the whole scenario's. All four cases, full length: bench/bench_robot_thesis.py.
    """
    s = run_sil(
        "thesis-3-wiggly",
        tmp_path,
        rate=RATE,
        start_delay=5.0,
        ttl=TTL,
        duration=18.0,
        robot_command=ROBOT,
    )
    assert s["runtime"]["status"] == "completed", s["runtime"]
    assert s["runtime"]["t_arm"] >= 5.0  # the controller started after the delay
    assert not s["safety_violation"] and not s["contact"]
    assert s["min_distance"] > s["safety_distance"]
    assert abs(s["min_distance_vs_sim"]) <= 0.10, (s["min_distance"], s["sim"])
    assert s["detection_time"] is not None  # avoidance did trigger
    assert (tmp_path / "run.png").stat().st_size > 10_000
