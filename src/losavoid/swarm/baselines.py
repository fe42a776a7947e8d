"""The multi-agent baselines on a swarm world: ``orca`` (pyrvo) and ``cbf`` (one central QP).

Both run on the same world step and metrics as the line-of-sight methods: each
step ``swarm.kernel.swarm_sense`` folds the metrics and gives every robot's
follower commands (its path to its goal), the baseline turns them into a
preferred planar velocity (``experiments.baselines.mapping.nominal_velocity``),
corrects it, ``mapping.unicycle_commands`` turns the result into speed and turn
rate, the robot's limits clip it, and ``swarm.kernel.swarm_move`` moves the world.
An arrived robot parks (velocity 0; still a neighbour to the others).

What they sense: the position and velocity of every robot, obstacle and wall
within the sensing range (``avoidance.detection_radius`` from the robot's
surface; ORCA's neighbour distance is that plus two robot radii, centre to
centre), without noise.

* ``orca``: one ``pyrvo.RVOSimulator`` holds every robot as an agent of radius
  ``r + (safety_distance + margin) / 2`` (two robots keep their surfaces
  ``safety_distance + margin`` apart), moving obstacles as agents that follow
  their own velocity, static discs and walls as polygons inflated by the same
  half margin. Each step every agent is placed at its robot's true pose and
  velocity; ORCA's new velocity is the one the unicycle follows. Reciprocal:
  robots share the avoidance, as ORCA assumes.
* ``cbf``: the Robotarium-style centralized barrier certificate. One QP over all
  robots' planar velocities ``u`` (OSQP through qpsolvers):
  ``min sum |u_i - u_pref_i|^2`` subject to, for every pair within range,
  ``-2 (p_i - p_j) . (u_i - u_j) <= alpha h_ij`` with ``h_ij = |p_i - p_j|^2 - D^2``,
  ``D = 2 r + safety_distance + margin``, and the same against obstacles (their
  velocity known) and walls (their nearest point), and ``|u|`` per axis within the
  robot's top speed. The guarantee is the single integrator's; the unicycle
  follows ``u`` through the heading loop, so it holds only approximately. When
  the QP has no solution every robot stops for that step.
"""

from __future__ import annotations

import warnings

import numpy as np

from losavoid.experiments.baselines.mapping import nominal_velocity, unicycle_commands
from losavoid.laws.supervisor import apply_limits
from losavoid.swarm.kernel import record_row, swarm_move, swarm_sense, swarm_start
from losavoid.swarm.neighbours import segment_nearest


def _polygon_disc(x: float, y: float, r: float, sides: int = 12) -> list[tuple[float, float]]:
    """A regular polygon around the disc ``(x, y, r)`` (m), counter-clockwise (RVO2's order)."""
    rc = r / np.cos(np.pi / sides)  # circumscribed: the polygon contains the disc
    a = 2 * np.pi * np.arange(sides) / sides
    return [(float(x + rc * np.cos(t)), float(y + rc * np.sin(t))) for t in a]


def _polygon_wall(seg, half: float) -> list[tuple[float, float]]:
    """The wall segment ``x0, y0, x1, y1`` thickened to ``2 half`` (m), counter-clockwise."""
    x0, y0, x1, y1 = seg
    d = np.array([x1 - x0, y1 - y0])
    d /= np.linalg.norm(d)
    nrm = np.array([-d[1], d[0]]) * half
    a, b = np.array([x0, y0]) - d * half, np.array([x1, y1]) + d * half
    return [tuple(map(float, p)) for p in (a - nrm, b - nrm, b + nrm, a + nrm)]


class _Orca:
    def __init__(self, world, wa):
        import pyrvo  # only when ORCA is used

        p = world.avoidance
        r = world.robots
        half = 0.5 * (world.safety_distance + p.margin)
        vmax = r.speed_limits[1]
        self.n = wa.n
        reach = p.detection_radius + 2 * r.radius
        self.sim = pyrvo.RVOSimulator(world.dt, reach, 10, p.time_horizon, p.time_horizon,
                                      r.radius + half, vmax)  # fmt: skip
        for i in range(wa.n):
            self.sim.add_agent((float(wa.pose[i, 0]), float(wa.pose[i, 1])))
        ob = wa.obstacles
        m = int(ob.n_obs[0])
        moving = [j for j in range(m) if ob.kind[0, j] != 0 or np.any(ob.velocity[0, j] != 0)]
        self.moving = moving
        for j in moving:
            self.sim.add_agent((float(ob.start[0, j, 0]), float(ob.start[0, j, 1])), reach, 10,
                               p.time_horizon, p.time_horizon, float(ob.radius[0, j]) + half,
                               1e3, (0.0, 0.0))  # fmt: skip
        for j in range(m):
            if j not in moving:
                self.sim.add_obstacle(_polygon_disc(*ob.start[0, j], ob.radius[0, j] + half))
        for seg in wa.walls:
            self.sim.add_obstacle(_polygon_wall(seg, half))
        if m - len(moving) or len(wa.walls):
            self.sim.process_obstacles()

    def velocities(self, work, pref, arrived):
        sim = self.sim
        pose, ach = work.pose, work.achieved
        for i in range(self.n):
            sim.set_agent_position(i, (float(pose[i, 0]), float(pose[i, 1])))
            v = float(ach[i, 0])
            sim.set_agent_velocity(i, (v * float(pose[i, 3]), v * float(pose[i, 4])))
            sim.set_agent_pref_velocity(i, (0.0, 0.0) if arrived[i] else
                                        (float(pref[i, 0]), float(pref[i, 1])))  # fmt: skip
        for a, j in enumerate(self.moving, start=self.n):
            pos, vel = work.obs[0, j], work.vel[0, j]
            sim.set_agent_position(a, (float(pos[0]), float(pos[1])))
            sim.set_agent_velocity(a, (float(vel[0]), float(vel[1])))
            sim.set_agent_pref_velocity(a, (float(vel[0]), float(vel[1])))
        sim.do_step()
        out = np.empty((self.n, 2))
        for i in range(self.n):
            v = sim.get_agent_velocity(i)
            out[i] = (v.x, v.y)
        return out


class _Barrier:
    def __init__(self, world, wa):
        from scipy.spatial import cKDTree  # noqa: F401  (checked here, used per step)

        p = world.avoidance
        self.alpha, self.margin = p.alpha, p.margin
        self.world, self.wa = world, wa
        r = world.robots.radius
        self.reach = p.detection_radius + 2 * r
        self.d_rr = 2 * r + world.safety_distance + p.margin
        self.vmax = world.robots.speed_limits[1]

    def velocities(self, work, pref, arrived):
        import scipy.sparse as sp
        from qpsolvers import solve_qp
        from scipy.spatial import cKDTree

        wa, n = self.wa, self.wa.n
        pos = work.pose[:, :2]
        rows, cols, vals, rhs = [], [], [], []
        c = 0
        pairs = cKDTree(pos).query_pairs(self.reach, output_type="ndarray")
        for i, j in pairs:
            d = pos[i] - pos[j]
            h = d @ d - self.d_rr**2
            rows += [c, c, c, c]
            cols += [2 * i, 2 * i + 1, 2 * j, 2 * j + 1]
            vals += [-2 * d[0], -2 * d[1], 2 * d[0], 2 * d[1]]
            rhs.append(self.alpha * h)
            c += 1
        r, sd, mg = self.world.robots.radius, self.world.safety_distance, self.margin
        ob = wa.obstacles
        m = int(ob.n_obs[0])
        bodies = [(work.obs[0, j], work.vel[0, j], ob.radius[0, j]) for j in range(m)]
        for i in range(n):
            near = [(b, v, ro) for b, v, ro in bodies
                    if np.hypot(*(pos[i] - b)) - ro - r <= self.reach - 2 * r]  # fmt: skip
            for seg in wa.walls:
                q = np.array(segment_nearest(pos[i, 0], pos[i, 1], *seg))
                if np.hypot(*(pos[i] - q)) - r <= self.reach - 2 * r:
                    near.append((q, np.zeros(2), 0.0))
            for b, v, ro in near:
                d = pos[i] - b
                dd = r + ro + sd + mg
                rows += [c, c]
                cols += [2 * i, 2 * i + 1]
                vals += [-2 * d[0], -2 * d[1]]
                rhs.append(self.alpha * (d @ d - dd * dd) - 2 * d @ v)
                c += 1
        target = np.where(arrived[:, None], 0.0, pref).reshape(-1)
        lim = np.full(2 * n, self.vmax)
        ub = np.where(np.repeat(arrived, 2), 0.0, lim)
        if c == 0:
            return np.clip(target, -ub, ub).reshape(n, 2)
        G = sp.csc_matrix((vals, (rows, cols)), shape=(c, 2 * n))
        P = sp.identity(2 * n, format="csc") * 2.0
        with warnings.catch_warnings():  # an inexact or failed solve is handled below
            warnings.simplefilter("ignore")
            u = solve_qp(P, -2.0 * target, G, np.asarray(rhs), lb=-ub, ub=ub, solver="osqp",
                         eps_abs=1e-5, eps_rel=1e-5, polish=False, verbose=False)  # fmt: skip
        if u is None or not np.all(np.isfinite(u)):
            return np.zeros((n, 2))  # no certified velocity: everyone stops for this step
        return u.reshape(n, 2)


def run_baseline(world, wa, work, traj, every: int) -> None:
    """Run ``world``'s ``orca`` or ``cbf`` over ``wa`` (``swarm.world.WorldArrays``), in place."""
    st = wa.settings._replace(avoid=False)
    ctrl = _Orca(world, wa) if world.avoidance.method == "orca" else _Barrier(world, wa)
    k_h = world.follower.heading_p
    swarm_start(st, wa.rec, wa.robots, wa.obstacles, work)
    row = 0
    ids = work.nbr_ids
    for k in range(st.steps + 1):
        ids = swarm_sense(k, st, wa.rec, wa.limits, wa.gains, wa.robots, wa.obstacles, wa.walls,
                          work, ids)  # fmt: skip
        if traj.shape[0] > row and k % every == 0:
            record_row(work, traj, row)
            row += 1
        if k == st.steps:
            break
        arrived = work.acc["arrived"].astype(bool)
        heading = work.pose[:, 2]
        pref = nominal_velocity(heading, work.cmd[:, 0], work.cmd[:, 1], k_h)
        u = ctrl.velocities(work, pref, arrived)
        speed, turn = unicycle_commands(u, heading, k_h)
        speed, turn = apply_limits(speed, turn, wa.limits)
        work.cmd[:, 0] = np.where(arrived, 0.0, speed)
        work.cmd[:, 1] = np.where(arrived, 0.0, turn)
        swarm_move(k, st, wa.robots, wa.obstacles, work)


__all__ = ["run_baseline"]
