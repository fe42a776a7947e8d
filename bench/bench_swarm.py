"""Swarm scaling: robot-steps/s of the compiled N-robot world against pyrvo ORCA, same worlds.

Worlds of N = 10, 100, 1,000 and 10,000 robots at a constant density of one robot
per 4 m^2 (``robots.pattern: random``, density 0.25 /m^2: random starts and random
goals on a jittered grid, so the neighbours per robot stay constant as N grows),
robot radius 0.2 m, 0.5 m/s, the thesis's law (``los``) with a 2 m sensing range.

* ``losavoid``: ``swarm.world.run_world``'s compiled loop on one core (sensing
  through the neighbour lists, follower, law, limits, metrics, the world step);
* ``pyrvo``: RVO2's ORCA (kd-tree) on the same starts and goals, agent radius
  0.25 m, neighbour distance 2.4 m, 10 neighbours, time horizon 4 s, one OpenMP
  thread: ``do_step`` alone (its own holonomic integration, the least a user of it
  pays), and with the preferred velocities towards the goals set from Python every
  step (how a user drives it, and what ``orca`` in a swarm world costs at least).

Times are CPU time of this process (``time.process_time``: one core, since the loop
and pyrvo's one OpenMP thread each use one), so other work on a shared machine
slows neither figure much. Each figure is the fastest of three runs after a warm-up
(compiled and cached);
the growth exponent is the slope of log(time per step) on log N, over N = 10 to
10,000 and over N = 100 to 10,000 (1: linear). Compare within one run.
"""

from __future__ import annotations

import math
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core for pyrvo too (before it loads)

import numpy as np

from losavoid.swarm.neighbours import SKIN
from losavoid.swarm.spec import world_from_dict
from losavoid.swarm.world import new_work, run_world, swarm_kernel_for, world_arrays

SIZES = (10, 100, 1000, 10_000)
REPEATS = 3
WORK = 1_000_000  # robot-steps per losavoid measurement (at least 20 steps)
RVO_WORK = 100_000  # robot-steps per pyrvo measurement (at least 5 steps)


def world(n: int, steps: int):
    return world_from_dict({
        "name": f"random-{n}", "duration": steps * 0.05, "dt": 0.05,
        "robots": {"pattern": {"kind": "random", "n": n, "density": 0.25}, "radius": 0.2},
        "avoidance": {"method": "los", "detection_radius": 2.0},
    })  # fmt: skip


def time_losavoid(n: int, skin: float = SKIN) -> float:
    steps = max(20, WORK // n)
    wa = world_arrays(world(n, steps), 0, skin)
    kernel = swarm_kernel_for(wa.unit)
    args = (wa.settings, wa.rec, wa.limits, wa.gains, wa.robots, wa.obstacles, wa.walls)
    best = math.inf
    for _ in range(REPEATS):
        work = new_work(wa)
        t0 = time.process_time()
        kernel(*args, work, np.zeros((0, n, 4)), 1)
        best = min(best, time.process_time() - t0)
    return n * (steps + 1) / best


def time_pyrvo(n: int) -> tuple[float, float]:
    import pyrvo

    steps = max(5, RVO_WORK // n)
    wa = world_arrays(world(n, steps), 0)
    goal = wa.goal
    best_step, best_all = math.inf, math.inf
    for _ in range(REPEATS):
        sim = pyrvo.RVOSimulator(0.05, 2.4, 10, 4.0, 4.0, 0.25, 0.75)
        for i in range(n):
            sim.add_agent((float(wa.pose[i, 0]), float(wa.pose[i, 1])))
        t_step = 0.0
        t0 = time.process_time()
        for _k in range(steps):
            for i in range(n):
                p = sim.get_agent_position(i)
                dx, dy = goal[i, 0] - p.x, goal[i, 1] - p.y
                d = math.hypot(dx, dy)
                s = min(0.5, d) / max(d, 1e-9)
                sim.set_agent_pref_velocity(i, (dx * s, dy * s))
            t1 = time.process_time()
            sim.do_step()
            t_step += time.process_time() - t1
        t_all = time.process_time() - t0
        best_step, best_all = min(best_step, t_step), min(best_all, t_all)
    return n * steps / best_step, n * steps / best_all


def main() -> None:
    run_world(world(10, 20), 0)  # warm-up: compile or load the cached kernel
    print(__doc__.split("\n\n")[0])
    print(f"{'N':>7} {'losavoid':>12} {'skin 0':>12} {'pyrvo step':>12} {'pyrvo+prefs':>12} "
          f"{'ratio':>7}   (robot-steps/s per core; skin 0: neighbour lists rebuilt every "
          "step; ratio = losavoid / pyrvo do_step)")  # fmt: skip
    rows = []
    for n in SIZES:
        ours = time_losavoid(n)
        every_step = time_losavoid(n, 0.0)
        rvo_step, rvo_all = time_pyrvo(n)
        rows.append((n, ours, rvo_step, rvo_all))
        print(f"{n:>7} {ours:>12.3g} {every_step:>12.3g} {rvo_step:>12.3g} {rvo_all:>12.3g} "
              f"{ours / rvo_step:>7.1f}", flush=True)  # fmt: skip
    for lo in (10, 100):
        ns = np.array([r[0] for r in rows if r[0] >= lo], float)
        for label, col in (("losavoid", 1), ("pyrvo do_step", 2)):
            per_step = ns / np.array([r[col] for r in rows if r[0] >= lo])  # s per step
            slope = np.polyfit(np.log(ns), np.log(per_step), 1)[0]
            print(f"growth exponent, {label}: time per step ~ N^{slope:.2f} "
                  f"(N = {lo:,}..10,000)")  # fmt: skip
    at = {r[0]: r for r in rows}[1000]
    goal = "meets" if at[1] >= 10 * at[2] else "misses"
    print(f"N = 1,000: losavoid {at[1] / at[2]:.1f}x pyrvo's do_step, {at[1] / at[3]:.1f}x pyrvo "
          f"driven from Python; the goal (>= 10x do_step) {goal}")  # fmt: skip


if __name__ == "__main__":
    main()
