"""Method ``vo``: a sampled velocity-obstacle method with the obstacles' velocities.

Senses each seen obstacle's relative position and velocity. Each step the
robot scores a fixed fan of candidate planar velocities (``n_speeds`` speeds
from 0 to its maximum times ``n_headings`` headings around the current one)
by ``|v - v_nom| + weight / time_to_collision(v)``, where ``v_nom`` is the
follower's nominal velocity and the time to collision is the first time the
robot moving at ``v`` would come within ``safety_distance + margin`` of an
obstacle's surface moving at its own velocity (``inf`` beyond
``time_horizon``; 0 when already inside). The best candidate is mapped to the
unicycle by ``baselines.mapping.unicycle_commands``. This is the sampling
form of RVO2's velocity obstacles without the reciprocal half: the obstacle
is assumed to keep its velocity.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from losavoid.experiments.baselines.mapping import nominal_velocity, unicycle_commands
from losavoid.methods import MethodParams, register_method


@register_method("vo", senses="position+velocity", runs_in="harness")
class VoParams(MethodParams):
    """Sampled velocity obstacles: the candidate nearest the nominal velocity, cost + w/ttc."""

    method: Literal["vo"] = "vo"
    time_horizon: Annotated[float, Field(gt=0.0, description="s")] = 5.0
    margin: Annotated[float, Field(ge=0.0, description="clearance beyond dsf, m")] = 0.1
    weight: Annotated[float, Field(ge=0.0, description="penalty weight, m")] = 1.0
    n_speeds: Annotated[int, Field(ge=2, le=20)] = 5
    n_headings: Annotated[int, Field(ge=4, le=72)] = 24

    def controller(self, setup):
        return _Vo(self, setup)


def time_to_collision(p, w, rho):
    """First t >= 0 with ``|p - w t| <= rho`` (s): ``p`` relative position, ``w`` relative velocity.

    Arrays broadcast over leading axes with the last axis (x, y); ``inf`` if never, 0 if inside.
    """
    a = np.sum(w * w, axis=-1)
    bq = np.sum(p * w, axis=-1)
    c = np.sum(p * p, axis=-1) - rho * rho
    disc = bq * bq - a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (bq - np.sqrt(np.maximum(disc, 0.0))) / a
    t = np.where((disc >= 0.0) & (a > 1e-12) & (t >= 0.0), t, np.inf)
    return np.where(c <= 0.0, 0.0, t)


class _Vo:
    def __init__(self, p: VoParams, setup):
        self.p, self.setup = p, setup
        frac = np.linspace(0.0, 1.0, p.n_speeds)
        ang = np.linspace(-np.pi, np.pi, p.n_headings, endpoint=False)
        self.frac, self.ang = np.meshgrid(frac, ang, indexing="ij")
        self.frac, self.ang = self.frac.ravel(), self.ang.ravel()  # (C,)

    def step(self, obs):
        """Commands for every trial; the fan is scored only where an obstacle is seen (the
        others keep the follower's commands, as they would with every candidate scored)."""
        s, p = self.setup, self.p
        seen = np.flatnonzero(obs.visible.any(axis=1))
        speed, turn = obs.speed_nominal.copy(), obs.turn_nominal.copy()
        active = np.zeros(s.n, bool)
        if not len(seen):
            return speed, turn, active
        heading = obs.heading[seen]
        nom = nominal_velocity(
            heading, obs.speed_nominal[seen], obs.turn_nominal[seen], s.heading_gain[seen]
        )
        head = heading[:, None] + self.ang[None, :]
        spd = s.speed_max[seen][:, None] * self.frac[None, :]
        cand = np.stack([spd * np.cos(head), spd * np.sin(head)], axis=-1)  # (b, C, 2)
        cand = np.concatenate([nom[:, None, :], cand], axis=1)  # the nominal velocity first
        rel = obs.rel_pos[seen][:, None, :, :]  # (b, 1, M, 2)
        w = cand[:, :, None, :] - obs.obs_vel[seen][:, None, :, :]  # (b, C, M, 2)
        rho = (obs.radius[seen] + (s.safety[seen] + p.margin)[:, None])[:, None, :]
        ttc = time_to_collision(rel, w, rho)
        ttc = np.where(obs.visible[seen][:, None, :] & (ttc <= p.time_horizon), ttc, np.inf)
        ttc = ttc.min(axis=2)  # (b, C)
        with np.errstate(divide="ignore"):
            cost = np.linalg.norm(cand - nom[:, None, :], axis=-1) + p.weight / ttc
        best = np.argmin(cost, axis=1)
        u = cand[np.arange(len(seen)), best]
        on = best != 0
        v, r = unicycle_commands(u, heading, s.heading_gain[seen])
        speed[seen] = np.where(on, v, speed[seen])
        turn[seen] = np.where(on, r, turn[seen])
        active[seen] = on
        return speed, turn, active
