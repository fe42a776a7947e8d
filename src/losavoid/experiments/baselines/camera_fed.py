"""Methods ``orca-cam``, ``vo-cam``, ``cbf-cam``: the baselines fed by what a camera gives.

The oracle baselines (``orca``, ``vo``, ``cbf``) read each seen obstacle's true
range and velocity. These read only the nearest obstacle's body-frame bearing
and apparent angular size (as ``los-size`` and ``los-ttc`` do), with the
robot's own heading and speed (odometry), and a prior on the obstacle's size
(``diameter``). The tracker of ``los-ttc`` (``losavoid.laws.camera_track``, an
EKF on bearing and size) turns the readings into an estimated relative
position and velocity, which the unchanged oracle controller then uses as if
they were true, with the prior's radius as the obstacle's. So the oracle and
camera-fed rows of a table differ only in what the method knows: the
difference is what knowing the range is worth. Senses LOS angle + size.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from losavoid.experiments.baselines import make_controller
from losavoid.experiments.baselines.cbf import CbfParams
from losavoid.experiments.baselines.orca import OrcaParams
from losavoid.experiments.baselines.vo import VoParams
from losavoid.laws.camera_track import CameraTracker, TrackerParams
from losavoid.methods import register_method

Diameter = Annotated[float, Field(gt=0.0, description="obstacle size prior D, m")]
Sigma = Annotated[float, Field(gt=0.0, description="bearing noise the tracker assumes, rad")]
MinReadings = Annotated[int, Field(ge=1, description="readings before the estimate is used")]


class CameraFed:
    """Wraps an oracle controller: camera readings -> tracker -> estimated observation."""

    def __init__(self, inner, n: int, dt: float, tracker: TrackerParams, min_readings: int):
        self.inner, self.radius = inner, tracker.radius_prior
        self.tracker = CameraTracker(n, dt, tracker)
        self.min_readings = min_readings

    def step(self, obs):
        trk = self.tracker.step(obs.heading, obs.speed, obs.bearing, obs.size)
        valid = trk.alive & (trk.readings >= self.min_readings)
        est = dataclasses.replace(
            obs, bearing=None, size=None,
            rel_pos=trk.rel_pos[:, None, :].copy(), obs_vel=trk.velocity[:, None, :].copy(),
            radius=np.full((len(valid), 1), self.radius), visible=valid[:, None],
        )  # fmt: skip
        return self.inner.step(est)


def _camera_controller(params, oracle_cls, setup):
    fields = {k: getattr(params, k) for k in oracle_cls.model_fields if k != "method"}
    inner = make_controller(oracle_cls(**fields), setup)
    trk = TrackerParams(
        radius_prior=0.5 * params.diameter,
        bearing_sigma=params.bearing_sigma,
        max_range=params.detection_radius + params.diameter,
    )
    return CameraFed(inner, setup.n, setup.dt, trk, params.min_readings)


@register_method("orca-cam", senses="bearing+size", runs_in="harness")
class OrcaCamParams(OrcaParams):
    """ORCA on a camera's estimate (EKF on bearing + size with a size prior)."""

    method: Literal["orca-cam"] = "orca-cam"  # type: ignore[assignment]
    diameter: Diameter = 0.4
    bearing_sigma: Sigma = float(np.radians(2.0))
    min_readings: MinReadings = 5

    def controller(self, setup):
        return _camera_controller(self, OrcaParams, setup)


@register_method("vo-cam", senses="bearing+size", runs_in="harness")
class VoCamParams(VoParams):
    """Sampled velocity obstacles on a camera's estimate (EKF on bearing + size)."""

    method: Literal["vo-cam"] = "vo-cam"  # type: ignore[assignment]
    diameter: Diameter = 0.4
    bearing_sigma: Sigma = float(np.radians(2.0))
    min_readings: MinReadings = 5

    def controller(self, setup):
        return _camera_controller(self, VoParams, setup)


@register_method("cbf-cam", senses="bearing+size", runs_in="harness")
class CbfCamParams(CbfParams):
    """CBF safety filter on a camera's estimate (EKF on bearing + size)."""

    method: Literal["cbf-cam"] = "cbf-cam"  # type: ignore[assignment]
    diameter: Diameter = 0.4
    bearing_sigma: Sigma = float(np.radians(2.0))
    min_readings: MinReadings = 5

    def controller(self, setup):
        return _camera_controller(self, CbfParams, setup)


__all__ = ["CameraFed", "CbfCamParams", "OrcaCamParams", "VoCamParams"]
