"""Perception bench: detection and rendering time per 640x480 frame, accuracy, gyro, odometry.

1. Time per frame (median and p95 of ``n`` frames, ms) of each detector - OpenCV's ArUco
   detector on a tag36h11 (sub-pixel corners), the colour blob, and pupil-apriltags when
   installed - on rendered frames without and with pixel noise, and the control rate
   one core sustains (frames/s). The baseline, timed in the same run on the same frames:
   one ``cv2.cvtColor`` to grey (every detector starts with one).
2. Rendering time per frame: sphere, tag, with blur and noise, through a distorted lens.
3. Accuracy at 640x480, fx = 554 (60 deg): RMS bearing and size errors against the truth
   over a sweep of distances, bearings, blur and noise (n images per cell), and the error
   model fitted from the same images (``losavoid.perception.error_model``).
4. The gyro filter's MPU-6050 trial (10 s still, 60 s turning) and the dead reckoning's
   drift on a simulated thesis-2 run (encoders quantised, wheel radius 1 % off, gyro).

Prints figures; asserts nothing. ``make bench`` runs it.
"""

from __future__ import annotations

import itertools
import math
import time

import numpy as np

from losavoid.perception.accuracy import accuracy_sweep, rms_table
from losavoid.perception.camera import CameraMount, PinholeCamera
from losavoid.perception.detectors import AprilTagDetector, BlobDetector, MarkerDetector
from losavoid.perception.error_model import fit_error_model
from losavoid.perception.imu import MPU6050
from losavoid.perception.imu_trial import gyro_trial
from losavoid.perception.render import Faults, Renderer, Target

CAM = PinholeCamera.from_fov(640, 480, math.radians(60.0))
N = 200


def _frames(kind: str, noise: float, n: int = 40) -> list[np.ndarray]:
    r = Renderer(CAM, Target(kind=kind), seed=1)
    rng = np.random.default_rng(2)
    out = []
    for _ in range(n):
        d, b = rng.uniform(0.8, 4.0), rng.uniform(-0.3, 0.3)
        out.append(r.render((d * math.cos(b), d * math.sin(b)), (0, 0, 0), CameraMount(), 0.0,
                            Faults(noise=noise, gain=rng.uniform(0.85, 1.15))))  # fmt: skip
    return out


def _time(fn, frames, n=N) -> np.ndarray:
    fn(frames[0])  # warm up
    out = np.empty(n)
    for k in range(n):
        f = frames[k % len(frames)]
        t0 = time.perf_counter()
        fn(f)
        out[k] = time.perf_counter() - t0
    return out * 1e3


def _row(name: str, ms: np.ndarray, base: float) -> None:
    med, p95 = np.median(ms), np.percentile(ms, 95)
    print(f"  {name:34} {med:7.2f} {p95:7.2f} {1000 / med:8.0f} {med / base:8.1f}x  (n={len(ms)})")


def detection_times() -> None:
    import cv2

    print("detection time per 640x480 frame (ms); rate = frames/s on one core")
    print(f"  {'detector, image':34} {'median':>7} {'p95':>7} {'rate':>8} {'vs grey':>9}")
    detectors = [("marker (cv2.aruco, subpix)", "marker", MarkerDetector(CAM)),
                 ("blob (HSV + moments)", "disc", BlobDetector(CAM))]  # fmt: skip
    try:
        detectors.append(("apriltag (pupil-apriltags)", "marker", AprilTagDetector(CAM)))
    except ValueError:
        print("  (pupil-apriltags not installed: pip install 'losavoid[apriltag]')")
    for noise in (0.0, 3.0, 8.0):
        frames = {k: _frames(k, noise) for k in ("marker", "disc")}
        base = float(np.median(_time(lambda f: cv2.cvtColor(f, cv2.COLOR_BGR2GRAY),
                                     frames["disc"])))  # fmt: skip
        print(f"  -- pixel noise {noise:g} grey levels; baseline cvtColor {base:.3f} ms")
        for name, kind, det in detectors:
            found = sum(det.detect(f) is not None for f in frames[kind])
            _row(f"{name} [{found}/{len(frames[kind])} found]", _time(det.detect, frames[kind]),
                 base)  # fmt: skip


def render_times() -> None:
    print("rendering time per 640x480 frame (ms)")
    distorted = PinholeCamera(640, 480, 554.0, 554.0, 319.5, 239.5, (-0.2, 0.05, 0, 0, 0))
    cases = [
        ("sphere, clean", CAM, "disc", Faults()),
        ("sphere, blur 5 px, noise 3", CAM, "disc", Faults(blur=5, noise=3)),
        ("tag, clean", CAM, "marker", Faults()),
        ("tag, blur 5 px, noise 3", CAM, "marker", Faults(blur=5, noise=3)),
        ("tag, distorted lens, noise 3", distorted, "marker", Faults(noise=3)),
    ]
    for name, cam, kind, faults in cases:
        r = Renderer(cam, Target(kind=kind), seed=1)
        ms = _time(lambda _f, r=r, faults=faults: r.render((2.0, 0.3), (0, 0, 0), CameraMount(),
                                                          0.0, faults), [None])  # fmt: skip
        print(f"  {name:34} {np.median(ms):7.2f} {np.percentile(ms, 95):7.2f}  (n={len(ms)})")
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(20):
        rng.standard_normal((480, 640))
    print(f"  (a fresh Gaussian noise image instead of the bank: "
          f"{(time.perf_counter() - t0) / 20 * 1e3:.2f} ms)")  # fmt: skip


def accuracy() -> None:
    print("accuracy at 640x480, fx = 554 px (1 px = 0.103 deg): RMS over the cell's images")
    half = 0.5 * CAM.horizontal_fov()
    bearings = np.linspace(-0.6 * half, 0.6 * half, 7)
    sweeps = (("disc", BlobDetector(CAM), np.linspace(1.2, 6.0, 8)),  # wholly in view
              ("marker", MarkerDetector(CAM), np.linspace(0.6, 4.0, 8)))  # fmt: skip
    for kind, det, dists in sweeps:
        rows = accuracy_sweep(CAM, Target(kind=kind), det, dists, bearings, (0, 3, 8), (0, 3, 8))
        span = math.degrees(0.6 * half)
        print(f"  {kind}: distances {dists[0]:g}-{dists[-1]:g} m, bearings +-{span:.0f} deg")
        print(f"    {'blur px':>7} {'noise':>5} {'n':>4} {'found':>6} {'bearing deg':>11} "
              f"{'(px)':>6} {'size deg':>9} {'(px)':>6} {'size rel':>8}")  # fmt: skip
        for c in rms_table(rows, CAM.fx):
            print(f"    {c['blur']:7g} {c['noise']:5g} {c['n']:4d} {c['detected']:6.0%} "
                  f"{c['bearing_rms_deg']:11.4f} {c['bearing_rms_px']:6.3f} "
                  f"{c['size_rms_deg']:9.4f} {c['size_rms_px']:6.3f} "
                  f"{c['size_rms_rel']:8.2%}")  # fmt: skip
        model = fit_error_model(rows, CAM.fx, kind)
        print(f"    fitted error model ({kind}): per apparent size (px) and blur (px): n, "
              "detected, bearing mean/std (px), size mean/std (px)")  # fmt: skip
        for (lo, hi), cells in zip(itertools.pairwise(model.size_edges), model.cells, strict=True):
            for blur, c in zip(model.blurs, cells, strict=True):
                if c.n:
                    print(f"    {lo:5g}-{hi:<5g} blur {blur:g}: n {c.n:3d}, {c.detect:5.0%}, "
                          f"bearing {c.bearing_mean:+.3f}/{c.bearing_std:.3f}, "
                          f"size {c.size_mean:+.3f}/{c.size_std:.3f}")  # fmt: skip


def gyro_and_odometry() -> None:
    print(
        "gyro filter, simulated MPU-6050 (0.8 deg/s offset, 1 % scale), 10 s still + 60 s turning"
    )
    print(
        f"  {'seed':>4} {'raw end':>9} {'end':>8} {'max':>8} {'bias err':>10} {'LOS rate RMS':>13}"
    )
    for seed in range(5):
        r = gyro_trial(MPU6050, dt=0.005, seed=seed)
        print(f"  {seed:4d} {math.degrees(r['raw_end_error']):8.2f}° "
              f"{math.degrees(r['end_heading_error']):7.3f}° "
              f"{math.degrees(r['max_heading_error']):7.3f}° "
              f"{math.degrees(r['bias_error']):8.4f}°/s "
              f"{math.degrees(r['los_rate_rms']):9.3f}°/s (n={r['los_rate_samples']})")  # fmt: skip
    from losavoid.robot.dead_reckoning import drift_trial

    print("dead reckoning on thesis-2 (40 s, 1440-count encoders, wheel radius +1 %, MPU-6050)")
    for gyro in (True, False):
        r = drift_trial("thesis-2", use_gyro=gyro)
        rel = r["position_error"] / r["distance"]
        print(f"  heading from {'gyro  ' if gyro else 'wheels'}: {r['distance']:.1f} m driven, end "
              f"position error {r['position_error']:.3f} m ({rel:.2%}), "
              f"heading error {math.degrees(r['heading_error']):.2f} deg")  # fmt: skip


if __name__ == "__main__":
    detection_times()
    render_times()
    accuracy()
    gyro_and_odometry()
