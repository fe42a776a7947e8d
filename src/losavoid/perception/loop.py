"""Vision in the loop: render, detect, filter, and let the supervisor act on detections.

One control step of ``dt`` at ``t = k dt``, in the engine's order:

1. **camera**: at each frame time (``1 / fps``) the camera captures the world as it is,
   rendered by :class:`~losavoid.perception.render.Renderer` (the obstacle nearest the
   camera's axis, with the servo's true pan angle, motion blur from the camera's turn rate
   during the exposure, an exposure gain drawn per frame and pixel noise); a frame is
   dropped with probability ``faults.drop``; the detection is ready ``latency`` s later;
2. **gyro**: the gyro's reading of the robot's turn rate over the last step advances the
   :class:`~losavoid.perception.estimator.ObstacleEstimator`; ready detections update it
   at their capture time (body bearing: the detector's camera bearing plus mount yaw plus
   the servo's *encoder* reading at capture);
3. **supervisor**: :meth:`Supervisor.step` on the true pose (the follower's input, as in
   every simulated run) and the estimator's measurement: bearing and apparent size, never
   a range; the scenario's method must trigger on size (``los-size``);
4. **pan servo**: commanded by the estimator's policy, moved within its rate limit;
5. **world**: the actuators' tracking errors and the motion of robot and obstacles.

The world (5, the truth read in 1 and the metrics) is :func:`make_world`: the simulator's
own world step (``sim.world.step_worlds``) and the engine's metrics, so a camera run and
an engine run of a scenario differ only in what the controller sees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from losavoid.laws.supervisor import Pose, SupervisorState
from losavoid.perception.camera import body_bearing
from losavoid.perception.config import CameraConfig
from losavoid.perception.estimator import ObstacleEstimator
from losavoid.perception.render import Faults, Renderer, camera_pose
from losavoid.scenario_records import supervisor_for


def make_world(scenario, seed: int = 0):
    """The world a camera run steps: the one place to change for another world step.

    A ``losavoid.sim.stepped_world.SimWorld`` (its state, separation, path deviation and the
    engine's metrics) whose step is the simulator's own compiled world step,
    ``losavoid.sim.world.step_worlds`` (actuator limits and errors, obstacle motions,
    unicycle): ``x, y, heading`` (m, rad), ``ox, oy, radius`` (m) of the obstacles,
    ``w_act`` (rad/s, the turn rate achieved over the last step), ``t`` (s),
    ``step(speed, turn_rate, active)`` and ``summary(True)``.
    """
    from losavoid.sim.stepped_world import SimWorld  # steps sim.world (a World of one)

    return SimWorld(scenario, seed)


@dataclass
class Frame:
    """One captured frame: capture time, whether it was dropped, the detection (or None)."""

    t: float
    dropped: bool
    detection: object | None
    pan: float  # encoder reading at capture (rad)
    blur: float  # pixels
    image: np.ndarray | None = None


@dataclass
class CameraLog:
    """What the camera did in a run: frames, and the images kept for the figure and the log."""

    frames: list[Frame] = field(default_factory=list)
    keep_every: int = 0  # keep one image in this many frames (0: none)

    def stats(self) -> dict:
        """Counts of frames, drops, detections and misses."""
        n = len(self.frames)
        dropped = sum(f.dropped for f in self.frames)
        found = sum(f.detection is not None for f in self.frames)
        return {
            "camera_frames": n,
            "camera_dropped": dropped,
            "camera_detections": found,
            "camera_misses": n - dropped - found,
        }


class CameraSim:
    """The simulated camera: frame clock, renderer, faults, detector and latency queue."""

    def __init__(self, config: CameraConfig, seed: int = 0, base=None, keep_every: int = 0):
        self.config = config
        self.camera = config.pinhole(base)
        self.mount = config.mount()
        self.renderer = Renderer(self.camera, config.render_target(), seed=seed)
        self.detector = config.make_detector(self.camera)
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 0xCA3]))
        self.period = 1.0 / config.camera.fps
        self.next_frame = 0.0
        self.pending: list[tuple[float, Frame]] = []
        self.log = CameraLog(keep_every=keep_every)

    def capture(self, t: float, world, pan_true: float, pan_enc: float,
                cam_rate: float) -> None:  # fmt: skip
        """Capture a frame at ``t`` if one is due; its detection is queued for later."""
        if t + 1e-9 < self.next_frame:
            return
        self.next_frame += self.period
        cfg = self.config
        blur = abs(cam_rate) * cfg.camera.exposure * self.camera.fx
        dropped = bool(self.rng.random() < cfg.faults.drop)
        frame = Frame(t, dropped, None, pan_enc, blur)
        if not dropped:
            gain = float(self.rng.uniform(cfg.faults.gain_min, cfg.faults.gain_max))
            obs = np.column_stack((world.ox, world.oy))
            xy = self._in_view(obs, Pose(world.x, world.y, world.heading), pan_true)
            img = self.renderer.render(
                xy, (world.x, world.y, world.heading), self.mount, pan_true,
                Faults(gain=gain, blur=blur, noise=cfg.faults.noise),
            )  # fmt: skip
            frame.detection = self.detector.detect(img)
            n = len(self.log.frames)
            if self.log.keep_every and n % self.log.keep_every == 0:
                frame.image = img
        self.log.frames.append(frame)
        self.pending.append((t + cfg.camera.latency, frame))

    def ready(self, t: float) -> list[Frame]:
        """Frames whose detection is ready at ``t`` (oldest first)."""
        out = [f for ready, f in self.pending if ready <= t + 1e-9]
        self.pending = [(r, f) for r, f in self.pending if r > t + 1e-9]
        return out

    def _in_view(self, obs: np.ndarray, pose: Pose, pan: float) -> tuple[float, float]:
        """The obstacle nearest the camera's axis (the renderer draws one)."""
        (cx, cy), yaw = camera_pose(pose.x, pose.y, pose.heading, self.mount, pan)
        off = np.abs(np.remainder(np.arctan2(obs[:, 1] - cy, obs[:, 0] - cx) - yaw + np.pi,
                                  2 * np.pi) - np.pi)  # fmt: skip
        j = int(np.argmin(off))
        return float(obs[j, 0]), float(obs[j, 1])


def resize_obstacles(scenario, radius: float):
    """The scenario with every obstacle of radius 0 given ``radius`` (m), and the warning lines."""
    changed = [j for j, o in enumerate(scenario.obstacles) if o.radius == 0.0]
    if not changed:
        return scenario, []
    obstacles = [
        o.model_copy(update={"radius": radius}) if o.radius == 0.0 else o
        for o in scenario.obstacles
    ]
    names = ", ".join(f"obstacles[{j}]" for j in changed)
    return scenario.model_copy(update={"obstacles": obstacles}), [
        f"{names}.radius: 0 m has nothing a camera can see; using the camera target's "
        f"radius {radius:g} m"
    ]


def size_law(scenario):
    """The scenario with a range-triggered LOS law replaced by ``los-size`` (and a warning).

    The camera measures no range: ``los`` (and its trigger's radii and gain) becomes
    ``los-size`` with the diameter of obstacle 0. Methods that need more than bearing and
    size are refused (ValueError, one line).
    """
    from losavoid.laws.los_size import LosSizeParams
    from losavoid.methods import get_method

    av = scenario.avoidance
    if av.method == "los-size":
        return scenario, []
    entry = get_method(av.method)
    if av.method != "los":
        raise ValueError(
            f"avoidance.method: {av.method!r} (senses {entry.senses}) cannot run on a camera; "
            "--camera runs los-size, or los (turned into los-size)"
        )
    diameter = 2.0 * scenario.obstacles[0].radius
    law = LosSizeParams(
        gain=av.gain, detection_radius=av.detection_radius, release_radius=av.release_radius,
        diameter=diameter,
    )  # fmt: skip
    return scenario.model_copy(update={"avoidance": law}), [
        f"avoidance.method: los with trigger {av.trigger} needs a range, which a camera has not; "
        f"using los-size (diameter {diameter:g} m, the same radii and gain)"
    ]


def run_camera(scenario, config: CameraConfig, seed: int = 0, base=None, keep_every: int = 15):
    """Simulate ``scenario`` with the camera in the loop; returns ``(Run, CameraLog)``.

    The scenario must already be camera-ready (:func:`size_law`, :func:`resize_obstacles`).
    The run's trajectory has the engine's columns plus ``camera_seen`` (a detection was
    applied this step), ``camera_bearing``, ``camera_size`` (rad: what the supervisor read;
    nan when nothing) and ``pan`` (rad, the servo's true angle).
    """
    import pandas as pd

    from losavoid.geometry import eta_from_los, wrap_angle
    from losavoid.runs import Run, first_non_finite
    from losavoid.sim.engine import TRAJ_COLUMNS
    from losavoid.sim.metrics import steps_to_seconds

    if scenario.avoidance.method != "los-size":
        raise ValueError("avoidance: the camera loop needs a size trigger (los-size)")
    sup = supervisor_for(scenario)
    world = make_world(scenario, seed)
    cam = CameraSim(config, seed, base, keep_every)
    servo, mount = config.servo(), cam.mount
    gyro_model = config.gyro()
    est = ObstacleEstimator(
        gyro_model, math.radians(config.bearing_noise_deg), config.hold, config.pan_policy(),
        mount.yaw, t0=-config.imu.rest,
    )  # fmt: skip
    dt, steps = world.dt, scenario.steps
    gyro_rng = np.random.default_rng(np.random.SeedSequence([seed, 0x6E0]))
    # the gyro's readings: the true rate (known after each step) with the model's errors
    bias = gyro_model.offset
    sigma = gyro_model.noise_density / math.sqrt(dt)
    walk = gyro_model.bias_random_walk * math.sqrt(dt)

    def gyro_reading(rate: float) -> float:
        nonlocal bias
        value = (1.0 + gyro_model.scale_error) * rate + bias + sigma * gyro_rng.standard_normal()
        bias += walk * gyro_rng.standard_normal()
        return value

    for _ in range(round(config.imu.rest / dt)):  # standing still: the bias is learnt
        est.gyro(gyro_reading(0.0), dt, still=True)
    m = len(world.ox)
    rows = np.zeros((steps + 1, len(TRAJ_COLUMNS) + 2 * m))
    extra = np.full((steps + 1, 4), np.nan)
    state = SupervisorState()
    pan, pan_prev = 0.0, 0.0
    for k in range(steps + 1):
        t = k * dt
        pan_enc = servo.encoder(pan) if servo else 0.0
        cam.capture(t, world, pan, pan_enc, world.w_act + (pan - pan_prev) / dt)
        if k > 0:
            est.gyro(gyro_reading(world.w_act), dt)
        seen = False
        for frame in cam.ready(t):
            d = frame.detection
            if d is not None:
                est.detection(float(body_bearing(d.bearing, mount, frame.pan)), d.size, frame.t)
                seen = True
        meas = est.measurement()
        command, state = sup.step(Pose(world.x, world.y, world.heading), meas, t, state)
        sep, near = world.separation()
        lam = math.atan2(world.oy[near] - world.y, world.ox[near] - world.x)
        rows[k, : len(TRAJ_COLUMNS)] = (
            t, world.x, world.y, world.heading, command.speed, command.turn_rate, sep, lam,
            eta_from_los(world.heading, lam), state.active, world.deviation(), near,
        )  # fmt: skip
        rows[k, len(TRAJ_COLUMNS) :: 2], rows[k, len(TRAJ_COLUMNS) + 1 :: 2] = world.ox, world.oy
        held = math.isfinite(meas.size)
        extra[k] = (seen, meas.bearing if held else math.nan, meas.size, pan)
        if k == steps:
            world.observe(state.active)
            break
        pan_prev = pan
        if servo is not None:
            pan = servo.step(pan, est.pan_command(pan_enc), dt)
        world.step(command.speed, command.turn_rate, state.active)
    cols = list(TRAJ_COLUMNS) + [f"obstacle{j}_{a}" for j in range(m) for a in "xy"]
    df = pd.DataFrame(rows, columns=cols)
    df["t"] = steps_to_seconds(np.arange(steps + 1), dt)
    df["heading"] = wrap_angle(df["heading"].to_numpy())
    df["active"] = df["active"] > 0.5
    df["nearest"] = df["nearest"].astype(np.int64)
    df["camera_seen"] = extra[:, 0] > 0.5
    df["camera_bearing"], df["camera_size"], df["pan"] = extra[:, 1], extra[:, 2], extra[:, 3]
    where = first_non_finite(df.drop(columns=["camera_bearing", "camera_size"]))
    if where:
        raise ArithmeticError(f"{scenario.name}: the camera run became non-finite at {where}")
    summary = world.summary(True)
    warnings = summary.pop("warnings")
    summary |= cam.log.stats()
    summary["camera_estimate_held"] = float(np.mean(np.isfinite(extra[:, 1])))
    summary["warnings"] = warnings
    return Run(scenario, df, summary), cam.log


__all__ = ["CameraLog", "CameraSim", "Frame", "make_world", "resize_obstacles", "run_camera",
           "size_law"]  # fmt: skip
