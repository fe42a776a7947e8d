"""Method ``orca``: Optimal Reciprocal Collision Avoidance through pyrvo (RVO2).

Senses each seen obstacle's relative position and velocity. Every trial has
its own ``pyrvo.RVOSimulator``; each step the robot and the seen obstacles are
placed at their (measured) positions with their current velocities, the
robot's preferred velocity is the follower's nominal velocity
(``baselines.mapping.nominal_velocity``), the obstacles' is their own, and one
ORCA step gives the robot's new holonomic velocity, which
``baselines.mapping.unicycle_commands`` turns into speed and turn rate. Only the
robot's result is used: the obstacles move as the scenario says.

The robot agent's radius is ``safety_distance + margin`` (the robot is a point
that must keep dsf from each obstacle's surface); an obstacle agent's radius is
its own. ORCA assumes the other agent takes half of the avoidance; these
obstacles take none, and nothing here corrects for it (re-planning every step
makes up part of it): the comparison shows ORCA as it is used.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from losavoid.experiments.baselines.mapping import nominal_velocity, unicycle_commands
from losavoid.methods import MethodParams, register_method


@register_method("orca", senses="position+velocity", runs_in="harness")
class OrcaParams(MethodParams):
    """ORCA (pyrvo) on the seen obstacles; the holonomic velocity mapped to the unicycle."""

    method: Literal["orca"] = "orca"
    time_horizon: Annotated[float, Field(gt=0.0, description="ORCA time horizon, s")] = 4.0
    margin: Annotated[float, Field(ge=0.0, description="clearance beyond dsf, m")] = 0.1

    def controller(self, setup):
        return _Orca(self, setup)


class _Orca:
    def __init__(self, p: OrcaParams, setup):
        import pyrvo  # only when ORCA is used

        self.setup, self.p = setup, p
        self.sims = []
        far = (1e6, 1e6)
        for i in range(setup.n):
            vmax = float(setup.speed_max[i])
            sim = pyrvo.RVOSimulator(
                setup.dt, 1e3, max(setup.n_obs, 1), p.time_horizon, p.time_horizon,
                float(setup.safety[i]) + p.margin, vmax,
            )  # fmt: skip
            sim.add_agent(far)  # the robot: agent 0
            for _ in range(setup.n_obs):
                sim.add_agent(far, 1e3, 1, p.time_horizon, p.time_horizon, 0.0, 1e3,
                              (0.0, 0.0))  # fmt: skip
            self.sims.append(sim)
        self.radii = [[0.0] * setup.n_obs for _ in range(setup.n)]  # as set in the agents

    def step(self, obs):
        """``(speed, turn, active)`` for every trial: one ORCA step for each trial that sees
        something, the follower's commands for the others.

        Per trial, only what the robot agent's new velocity depends on is set: its
        position, velocity and preferred velocity, and each obstacle agent's position,
        velocity and radius (the latter only when it changes). An obstacle agent's
        preferred velocity feeds only its own new velocity, which nothing reads. The
        arrays are read as Python lists once per step (a numpy scalar costs more than
        the call it feeds), and ``to_tuple`` reads the result in one call.
        """
        s = self.setup
        pref = nominal_velocity(obs.heading, obs.speed_nominal, obs.turn_nominal, s.heading_gain)
        u = pref.copy()
        active = obs.visible.any(axis=1)
        idx = np.flatnonzero(active)
        if len(idx):
            h = obs.heading[idx]
            own = np.stack([obs.speed[idx] * np.cos(h), obs.speed[idx] * np.sin(h)], axis=1)
            rows = zip(
                idx.tolist(), own.tolist(), pref[idx].tolist(), obs.visible[idx].tolist(),
                obs.rel_pos[idx].tolist(), obs.obs_vel[idx].tolist(), obs.radius[idx].tolist(),
                strict=True,
            )  # fmt: skip
            out = []
            for i, v0, p0, vis, rel, vel, rad in rows:
                sim, radii = self.sims[i], self.radii[i]
                sim.set_agent_position(0, (0.0, 0.0))
                sim.set_agent_velocity(0, v0)
                sim.set_agent_pref_velocity(0, p0)
                for j, seen in enumerate(vis):
                    if seen:
                        sim.set_agent_position(j + 1, rel[j])
                        sim.set_agent_velocity(j + 1, vel[j])
                    else:  # beyond the robot agent's neighbour distance
                        sim.set_agent_position(j + 1, (1e5 * (j + 1), 1e5))
                        sim.set_agent_velocity(j + 1, (0.0, 0.0))
                    if rad[j] != radii[j]:
                        sim.set_agent_radius(j + 1, rad[j])
                        radii[j] = rad[j]
                sim.do_step()
                out.append(sim.get_agent_velocity(0).to_tuple())
            u[idx] = out
        speed, turn = unicycle_commands(u, obs.heading, s.heading_gain)
        speed = np.where(active, speed, obs.speed_nominal)
        turn = np.where(active, turn, obs.turn_nominal)
        return speed, turn, active
