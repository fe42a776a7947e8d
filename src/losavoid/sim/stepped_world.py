"""One scenario's world stepped one command at a time from outside (SI units, radians).

``SimWorld`` steps one scenario's robot and obstacles with the engine's own world step
(``losavoid.sim.world``: the exact unicycle step, the bounded tracking errors drawn as the
engine draws them, constant / schedule / pursuit / intercept obstacles) and folds the
engine's metrics (``losavoid.sim.metrics``) over time. It has no controller: the commands
come from outside (``sim-ros2``'s ``cmd_vel``, the camera loop of ``run --camera``).
"""

from __future__ import annotations

import math

import numpy as np

from losavoid.laws.records import record_array
from losavoid.paths import PATH_NONE, path_errors
from losavoid.scenario import Scenario, scenario_warnings
from losavoid.sim.metrics import Accumulators, finish_metrics, init_metrics, update_metrics
from losavoid.sim.noise import trial_keys
from losavoid.sim.sensors import range_to_surface

AVOIDANCE_KEYS = ("avoidance_time", "detection_time", "time_to_rejoin")


class SimWorld:
    """One scenario's robot and obstacles, stepped by external commands (SI units).

    ``step(speed, turn_rate, active)`` applies one command (m/s, rad/s) for the
    scenario's ``dt``, exactly as the engine applies its supervisor's command
    at step k (tracking errors of draw k, then obstacles, then the robot);
    metrics are folded in before the move, as the engine does.
    """

    def __init__(self, scenario: Scenario, seed: int = 0):
        from losavoid import scenario_records as rec
        from losavoid.sim.engine import Batch
        from losavoid.sim.world import World

        b = Batch.from_scenarios([scenario])  # packed as the engine packs them
        self.scenario = scenario
        self.dt = float(scenario.dt)
        self.steps = int(b.steps[0])
        self.key = trial_keys(seed, 1)[0]
        self.seed = seed
        self.world = World.from_batch(b, np.array([self.key], np.uint64))  # sim.world's step
        World.from_batch(b, self.world.keys).step([[0.0, 0.0]])  # compiled now, not when live
        self._n = int(b.n_obs[0])
        self.radius = b.obs_radius[0, : self._n].copy()
        self.tolerance = float(scenario.rejoin_tolerance)
        self.path = rec.path_params(scenario)
        wp = rec.waypoints(scenario)
        wp = np.zeros((0, 2)) if wp is None else wp
        self.wx, self.wy, self.n_points = wp[:, 0].copy(), wp[:, 1].copy(), len(wp)
        self.k = 0
        self.acc = init_metrics()

    # the state, read from the world's arrays (robot 0)
    x = property(lambda self: float(self.world.pose[0, 0]))
    y = property(lambda self: float(self.world.pose[0, 1]))
    heading = property(lambda self: float(self.world.pose[0, 2]))
    ox = property(lambda self: self.world.obs[0, : self._n, 0])
    oy = property(lambda self: self.world.obs[0, : self._n, 1])
    v_act = property(lambda self: float(self.world.achieved[0, 0]))
    w_act = property(lambda self: float(self.world.achieved[0, 1]))

    @property
    def t(self) -> float:
        """Scenario time (s) of the current state."""
        return self.k * self.dt

    @property
    def done(self) -> bool:
        """True once ``steps`` commands have been applied (t = duration)."""
        return self.k >= self.steps

    def separation(self) -> tuple[float, int]:
        """(distance from the robot's centre to the nearest obstacle surface (m), its index)."""
        best, near = math.inf, 0
        for j in range(len(self.ox)):
            r = float(range_to_surface(self.ox[j] - self.x, self.oy[j] - self.y, self.radius[j]))
            if r < best:
                best, near = r, j
        return best, near

    def deviation(self) -> float:
        """Distance from the path (m; 0 without a path), as the engine's metric takes it."""
        if self.path.kind == PATH_NONE:
            return 0.0
        _, e_cross, *_ = path_errors(
            self.path, self.wx, self.wy, self.n_points, self.x, self.y, self.heading, self.t
        )
        return abs(float(e_cross))

    def observe(self, active: bool) -> None:
        """Fold the current state into the metrics (``active``: the controller's flag)."""
        sep, _ = self.separation()
        self.acc = update_metrics(
            self.acc, self.t, sep, bool(active), self.deviation(), self.tolerance
        )

    def step(self, speed: float, turn_rate: float, active: bool = False) -> None:
        """Metrics at t, then apply (speed, turn_rate) for dt: t -> t + dt (``sim.world``)."""
        self.observe(active)
        self.world.step([[speed, turn_rate]])
        self.k += 1

    def summary(self, active_known: bool) -> dict:
        """The keys of ``losavoid run``'s summary; avoidance keys null unless ``active_known``."""
        sc = self.scenario
        acc = record_array(Accumulators, [self.acc])
        metrics = finish_metrics(acc, sc.safety_distance, self.dt, self.tolerance)
        out = {
            "name": sc.name,
            "seed": self.seed,
            "safety_distance": sc.safety_distance,
            "detection_radius": sc.avoidance.detection_radius,
        }
        for k, v in metrics.items():
            x = v[0].item()
            out[k] = None if isinstance(x, float) and math.isnan(x) else x
        if not active_known:
            out |= dict.fromkeys(AVOIDANCE_KEYS)
        return out | {"warnings": scenario_warnings(sc)}
