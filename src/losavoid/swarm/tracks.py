"""Where a swarm world's obstacles were at each recorded row of its run.

A run records the robots only (``SwarmResult.traj``, row ``s`` at step ``s * every``). A
swarm obstacle never reacts to a robot (no pursuit or intercept in a world file), so its
motion is a function of time alone: :func:`obstacle_track` replays it with the very step the
world's loop used (``sim.world.step_obstacles``, "the robot" at rest at the origin, as the
loop hands it), row for row.
"""

from __future__ import annotations

import numpy as np

from losavoid.sim.world import step_obstacles


def obstacle_track(result) -> np.ndarray:
    """(S, M, 2) obstacle positions (m) at the S recorded rows of a ``SwarmResult``."""
    wa = result.arrays
    rows = 0 if result.traj is None else len(result.traj)
    ob = wa.obstacles
    m = int(ob.n_obs[0])
    out = np.zeros((rows, m, 2))
    if rows == 0 or m == 0:
        return out
    obs = ob.start.astype(float)  # a copy: the world's start stays as it is
    vel = np.zeros_like(obs)
    robot = np.zeros((1, 4))
    dt, every = wa.settings.dt, result.every
    for s in range(rows):
        out[s] = obs[0, :m]
        if s + 1 < rows:
            for k in range(s * every, (s + 1) * every):
                step_obstacles(k * dt, dt, obs, vel, ob, robot)
    return out


__all__ = ["obstacle_track"]
