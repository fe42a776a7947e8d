"""The thesis's four cases with the camera in the loop, beside the range-triggered runs.

Every obstacle gets a 0.2 m radius (a point has nothing to render). For each case, the
range-triggered run (the scenario's own law and trigger, true range) and camera runs
(`losavoid run --camera`: rendered images, the colour-blob detector, the gyro filter,
los-size; no range in the control path) at 60 and 120 deg field of view, with and
without the pan servo. Prints one row per run: minimum separation (m), whether it kept the
safety distance, detections and misses, the share of steps the supervisor had a bearing
(held), and the bearing error of the estimate held while no detection came for over
0.1 s (the obstacle out of view or missed: the filter's prediction). Manual (about 5
minutes per seed):

    flock /tmp/losavoid-cpu.lock .venv/bin/python bench/camera_cases.py [--seeds N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from losavoid.perception.config import CameraConfig
from losavoid.perception.loop import resize_obstacles, run_camera, size_law
from losavoid.runs import run_scenario
from losavoid.scenario import load_scenario

CASES = ("thesis-1", "thesis-2", "thesis-3", "thesis-4")


def gap_error(run) -> float:
    """RMS bearing error (deg) of the estimate held more than 0.1 s after a detection."""
    traj = run.trajectory
    t = traj["t"].to_numpy()
    seen_t = np.where(traj["camera_seen"].to_numpy(), t, -np.inf)
    since = t - np.maximum.accumulate(seen_t)
    truth = np.remainder(traj["lambda"] - traj["heading"] + np.pi, 2 * np.pi) - np.pi
    err = np.remainder(traj["camera_bearing"] - truth + np.pi, 2 * np.pi) - np.pi
    gap = (since > 0.1) & np.isfinite(err)
    return float(np.degrees(np.sqrt(np.mean(err[gap] ** 2)))) if gap.any() else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=1)
    args = ap.parse_args()
    print(f"{'case':9} {'run':22} {'seed':>4} {'min d (m)':>9} {'safe':>5} "
          f"{'frames':>6} {'det':>5} {'miss':>5} {'held':>5} {'gap err':>8} {'s':>5}")  # fmt: skip
    for name in CASES:
        sc, _ = resize_obstacles(load_scenario(name), 0.2)
        ref = run_scenario(sc).summary
        trig = sc.avoidance.trigger
        print(f"{name:9} {'range trigger ' + trig:22} {'-':>4} {ref['min_distance']:9.3f} "
              f"{'yes' if ref['min_distance'] >= sc.safety_distance else 'NO':>5}")  # fmt: skip
        cam_sc, _ = size_law(sc)
        for fov in (60.0, 120.0):
            for pan in (True, False):
                for seed in range(args.seeds):
                    cfg = CameraConfig.model_validate(
                        {"camera": {"hfov_deg": fov}, "pan": {"enabled": pan}}
                    )
                    t0 = time.perf_counter()
                    run, _ = run_camera(cam_sc, cfg, seed=seed, keep_every=0)
                    s = run.summary
                    label = f"camera {fov:.0f} deg {'pan' if pan else 'fixed'}"
                    ok = s["min_distance"] >= sc.safety_distance
                    print(f"{name:9} {label:22} {seed:4} {s['min_distance']:9.3f} "
                          f"{'yes' if ok else 'NO':>5} {s['camera_frames']:6} "
                          f"{s['camera_detections']:5} {s['camera_misses']:5} "
                          f"{s['camera_estimate_held']:5.2f} {gap_error(run):7.2f}° "
                          f"{time.perf_counter() - t0:5.1f}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
