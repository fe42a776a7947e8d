"""Single-run figures: engine steps/s for a batch of one, and the run figure's render time.

Baseline in the same run: the same closed loop stepped from Python through the
``Supervisor`` object (what the robot runtime does every control period), so the
compiled kernel's speed-up is measured, not assumed.
"""

import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from losavoid.laws.supervisor import (
    Measurement,
    Pose,
    SupervisorState,
)
from losavoid.runs import run_scenario
from losavoid.scenario import load_scenario
from losavoid.scenario_records import supervisor_for
from losavoid.sim.engine import simulate
from losavoid.sim.models import unicycle_step
from losavoid.sim.sensors import measured_bearing, range_to_surface
from losavoid.viz.plots import plot_run


def best_of(fn, n=5):
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def python_loop(sc, steps):
    """The same loop in Python through the Supervisor object (the runtime's path)."""
    sup = supervisor_for(sc)
    x, y, h = sc.robot.start.x, sc.robot.start.y, sc.robot.start.heading
    c, sn = np.cos(h), np.sin(h)
    ob = sc.obstacles[0].start
    state = SupervisorState()
    for k in range(steps):
        dx, dy = ob.x - x, ob.y - y
        bearing = measured_bearing(dx, dy, h, 0.0, 0.0)
        meas = Measurement(bearing, range_to_surface(dx, dy, 0.0))
        cmd, state = sup.step(Pose(x, y, h), meas, k * sc.dt, state)
        x, y, h, c, sn = unicycle_step(x, y, h, c, sn, cmd.speed, cmd.turn_rate, sc.dt)


def main():
    sc = load_scenario("thesis-2")
    simulate(sc, record=False)  # compile (cached on disk after the first run)
    steps = sc.steps
    t_engine = best_of(lambda: simulate(sc, record=False))
    t_engine_rec = best_of(lambda: simulate(sc, record=True))
    n_py = 2000
    t_py = best_of(lambda: python_loop(sc, n_py), n=3)
    print(
        f"engine, batch of one ({steps} steps, thesis-2): "
        f"{steps / t_engine:,.0f} steps/s ({t_engine * 1e3:.2f} ms per run, metrics only)"
    )
    print(
        f"engine, batch of one, trajectory recorded:   {steps / t_engine_rec:,.0f} steps/s "
        f"({t_engine_rec * 1e3:.2f} ms per run)"
    )
    print(
        f"baseline: Python loop through Supervisor.step: {n_py / t_py:,.0f} steps/s "
        f"(engine is {(steps / t_engine) / (n_py / t_py):,.0f}x faster)"
    )
    run = run_scenario(sc)

    def render():
        fig = plot_run(run.trajectory, sc, run.summary)
        fig.savefig("/dev/null", format="png", dpi=100)
        plt.close(fig)

    t_fig = best_of(render, n=3)
    print(f"run figure (6 panels, {len(run.trajectory)} rows) render + PNG: {t_fig:.3f} s")
    print(f"per-step cost of the compiled engine: {t_engine / steps * 1e9:.0f} ns")
    assert np.isfinite(run.summary["min_distance"])


if __name__ == "__main__":
    main()
