"""A MEMS gyro model (Kalibr's noise model) and the filter that fuses it with camera bearings.

**Gyro** (z axis, rad/s, CCW positive): ``w_m = (1 + scale_error) w + b + n``, with

* white rate noise ``n`` of density ``noise_density`` (rad/s/sqrt(Hz)): a sample over
  ``dt`` has standard deviation ``noise_density / sqrt(dt)``;
* a bias ``b`` starting at ``offset`` (rad/s) and walking with density
  ``bias_random_walk`` (rad/s^2/sqrt(Hz), i.e. rad/s/sqrt(s)): ``b += bias_random_walk
  sqrt(dt) N(0, 1)`` each sample;
* a scale-factor error ``scale_error`` (1 %: 0.01).

These are Kalibr's ``gyroscope_noise_density`` and ``gyroscope_random_walk``.
:data:`MPU6050` is the datasheet's part (0.005 deg/s/sqrt(Hz)) with a 0.8 deg/s offset,
0.0002 deg/s/sqrt(s) bias walk and 1 % scale error.

**Filter** (:class:`LosFilter`): a linear Kalman filter (``filterpy``) on
``x = [psi, b, lambda, lambda_dot]``: heading (rad), gyro bias (rad/s), the LOS angle to
the obstacle (rad, inertial, in the frame the heading is counted from) and its rate
(rad/s). Each gyro sample predicts (``psi += (w_m - b) dt``, ``lambda += lambda_dot dt``,
``lambda_dot`` a random walk of ``los_accel`` rad/s^2/sqrt(Hz)); a camera bearing ``beta``
(body frame) updates with ``beta = lambda - psi``; while the robot is known to be still (no
wheel motion), a zero-rate update reads the bias straight from the gyro; an absolute
heading (odometry's, a landmark's), when there is one, updates ``psi``. Without it the
heading is the gyro's integral with the bias removed: its error grows with the bias
estimate's error and the scale-factor error times the angle turned (1 % of 90 deg is
0.9 deg), which no bearing can see.

**Late frames**: a camera bearing carries the time its image was *captured*. The filter
keeps the last ``history`` seconds of gyro samples and the state before each; a bearing
older than the newest sample rewinds to its capture time, is applied there, and the
stored samples are run forward again, so latency costs no bias.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GyroModel:
    """A z-gyro's errors (Kalibr's noise model plus offset and scale factor); SI units."""

    noise_density: float = math.radians(0.005)  # rad/s/sqrt(Hz)
    offset: float = 0.0  # rad/s: the bias at t = 0
    bias_random_walk: float = 0.0  # rad/s/sqrt(s)
    scale_error: float = 0.0  # fraction: 0.01 is 1 %

    def measure(self, true_rate, dt: float, seed: int = 0) -> np.ndarray:
        """The gyro's readings (rad/s) of ``true_rate`` (rad/s) sampled every ``dt`` s."""
        w = np.asarray(true_rate, float)
        rng = np.random.default_rng(seed)
        noise = self.noise_density / math.sqrt(dt) * rng.standard_normal(w.shape)
        walk = self.bias_random_walk * math.sqrt(dt) * rng.standard_normal(w.shape)
        bias = self.offset + np.concatenate(([0.0], np.cumsum(walk)[:-1]))
        return (1.0 + self.scale_error) * w + bias + noise


MPU6050 = GyroModel(
    noise_density=math.radians(0.005),
    offset=math.radians(0.8),
    bias_random_walk=math.radians(0.0002),
    scale_error=0.01,
)


class LosFilter:
    """Kalman filter on heading, gyro bias, LOS angle and LOS rate (see the module's text).

    ``gyro``: the noise model the filter assumes; ``bearing_noise`` (rad) the camera
    bearing's standard deviation; ``bias0`` (rad/s) the prior bias spread (the part's
    zero-rate offset: 20 deg/s for an MPU-6050 that was never calibrated); ``history`` (s)
    how late a frame may be and still be applied at its capture time.
    """

    def __init__(
        self,
        gyro: GyroModel = MPU6050,
        bearing_noise: float = math.radians(0.2),
        bias0: float = math.radians(20.0),
        los_accel: float = 0.2,
        history: float = 0.5,
        t0: float = 0.0,
    ):
        from filterpy.kalman import KalmanFilter

        kf = KalmanFilter(dim_x=4, dim_z=1, dim_u=1)
        kf.x = np.zeros((4, 1))
        kf.P = np.diag([1e-6, bias0**2, math.pi**2, 1.0])
        kf.B = np.array([[1.0], [0.0], [0.0], [0.0]])
        self._kf = kf
        self.gyro = gyro
        self.bearing_noise = float(bearing_noise)
        self.los_accel = float(los_accel)
        self.history = float(history)
        self.t = float(t0)
        self._seen = False
        # (t_before, x_before, P_before, rate, dt, still) for each gyro sample of the history
        self._past: deque = deque()

    # ---- estimates ----
    @property
    def heading(self) -> float:
        """Heading estimate (rad), from the start heading (0 unless an absolute one was given)."""
        return float(self._kf.x[0, 0])

    @property
    def bias(self) -> float:
        """Gyro bias estimate (rad/s)."""
        return float(self._kf.x[1, 0])

    @property
    def los(self) -> float:
        """LOS angle estimate (rad); meaningful once a bearing was seen."""
        return float(self._kf.x[2, 0])

    @property
    def los_rate(self) -> float:
        """LOS rate estimate (rad/s)."""
        return float(self._kf.x[3, 0])

    @property
    def seen(self) -> bool:
        """Whether any bearing has been applied."""
        return self._seen

    def predicted_bearing(self) -> float:
        """The body-frame bearing (rad) the filter expects now: ``lambda - psi``."""
        return float(self._kf.x[2, 0] - self._kf.x[0, 0])

    def std(self) -> np.ndarray:
        """Standard deviations of ``[psi, b, lambda, lambda_dot]``."""
        return np.sqrt(np.diag(self._kf.P))

    # ---- inputs ----
    def gyro_sample(self, rate: float, dt: float, still: bool = False) -> None:
        """Advance by ``dt`` s on the gyro's reading ``rate`` (rad/s); ``still``: not moving."""
        if not (dt > 0.0 and math.isfinite(rate)):
            raise ValueError(f"gyro sample: rate {rate} rad/s over dt {dt} s")
        self._past.append((self.t, self._kf.x.copy(), self._kf.P.copy(), rate, dt, still))
        self._advance(rate, dt, still)
        while self._past and self._past[0][0] < self.t - self.history:
            self._past.popleft()

    def bearing(self, beta: float, t_capture: float | None = None, std: float | None = None):
        """Apply a camera bearing ``beta`` (rad, body frame) of an image captured at ``t_capture``.

        Returns False (and changes nothing) when the frame is older than the history.
        """
        if not math.isfinite(beta):
            raise ValueError(f"bearing: must be finite, got {beta}")
        r = (self.bearing_noise if std is None else std) ** 2
        if t_capture is None or t_capture >= self.t - 1e-9:
            self._bearing_update(beta, r)
            return True
        replay = [p for p in self._past if p[0] >= t_capture - 1e-9]
        if not replay or (len(replay) == len(self._past) and self._past[0][0] > t_capture + 1e-9):
            return False  # older than the history
        first = replay[0]
        self.t, self._kf.x, self._kf.P = first[0], first[1].copy(), first[2].copy()
        kept = [p for p in self._past if p[0] < t_capture - 1e-9]
        self._past = deque(kept)
        self._bearing_update(beta, r)
        for _t, _x, _p, rate, dt, still in replay:
            self._past.append((self.t, self._kf.x.copy(), self._kf.P.copy(), rate, dt, still))
            self._advance(rate, dt, still)
        return True

    def absolute_heading(self, psi: float, std: float) -> None:
        """Apply an absolute heading ``psi`` (rad) of standard deviation ``std`` (rad)."""
        h = np.array([[1.0, 0.0, 0.0, 0.0]])
        z = self.heading + _wrap(psi - self.heading)
        self._kf.update(np.array([[z]]), R=np.array([[std**2]]), H=h)

    # ---- internals ----
    def _advance(self, rate: float, dt: float, still: bool) -> None:
        kf, g = self._kf, self.gyro
        kf.F = np.array(
            [[1.0, -dt, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, dt], [0.0, 0.0, 0.0, 1.0]]
        )
        q = np.zeros((4, 4))
        scale = g.scale_error * rate  # the scale-factor error as rate noise
        q[0, 0] = g.noise_density**2 * dt + (scale * dt) ** 2
        q[1, 1] = g.bias_random_walk**2 * dt + 1e-18
        qa = self.los_accel**2
        q[2:, 2:] = qa * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        kf.predict(u=np.array([[rate * dt]]), Q=q)
        self.t += dt
        if still:  # zero-rate update: the gyro reads its bias plus white noise
            r = g.noise_density**2 / dt
            kf.update(np.array([[rate]]), R=np.array([[r]]), H=np.array([[0.0, 1.0, 0.0, 0.0]]))

    def _bearing_update(self, beta: float, r: float) -> None:
        kf = self._kf
        if not self._seen:  # the first bearing fixes lambda: no wrap-around to resolve
            kf.x[2, 0] = kf.x[0, 0] + beta
            kf.x[3, 0] = 0.0
            kf.P[2, :] = kf.P[:, 2] = 0.0
            kf.P[3, :] = kf.P[:, 3] = 0.0
            kf.P[2, 2] = kf.P[0, 0] + r
            kf.P[3, 3] = 1.0
            self._seen = True
            return
        predicted = kf.x[2, 0] - kf.x[0, 0]
        z = predicted + _wrap(beta - predicted)
        kf.update(np.array([[z]]), R=np.array([[r]]), H=np.array([[-1.0, 0.0, 1.0, 0.0]]))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


__all__ = ["MPU6050", "GyroModel", "LosFilter"]
