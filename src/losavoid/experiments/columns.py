"""Columnar trial set-up: a chunk's parameter columns written straight into the batch arrays.

The per-trial way (:func:`losavoid.experiments.overrides.build_scenario` for
every trial, then ``Batch.from_scenarios``) validates a whole scenario per
trial. Here the base scenario (with the sweep's ``fixed`` overrides) is
validated once, tiled over the chunk, and each axis is applied as a column:
the value checks the scenario's fields make (finite, > 0, >= 0, release radius
>= detection radius, dt <= duration, ...) run on whole columns, and the
derived obstacle parameters (``heading``, ``speed``, ``speed_ratio``,
``collision_time``, ``miss_distance``) are computed with the same operations
in the same order as :func:`~losavoid.experiments.overrides.apply_overrides`,
so the batch is bit for bit the one the per-trial way builds.

Only parameters listed here go this way (:func:`columnar_supported`); a sweep
with any other axis keeps the per-trial way. A value that fails a check is
reported by re-building that one trial the per-trial way, so the message is
the scenario's own (field, value, trial).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from losavoid.experiments.sweep_spec import SPEED_KINDS, _obstacle_derived, split_path
from losavoid.laws.triggers import TRIGGER_KINDS
from losavoid.scenario import Scenario
from losavoid.sim.engine import Batch


class BadTrialError(ValueError):
    """Trial ``index`` (in the chunk) has a value its scenario would reject."""

    def __init__(self, index: int):
        super().__init__(f"trial {index} of the chunk has an invalid value")
        self.index = index


# value checks of the scenario's field types, on whole columns (True = valid)
def _finite(v):
    return np.isfinite(v)


def _pos(v):
    return np.isfinite(v) & (v > 0.0)


def _nonneg(v):
    return np.isfinite(v) & (v >= 0.0)


# plain parameters: dotted path -> (batch record, field, check)
_PLAIN: dict[str, tuple[str, str, Callable]] = {
    "avoidance.gain": ("method", "gain", _pos),
    "sensor.bearing_noise": ("sensor", "bearing_noise", _nonneg),
    "safety_distance": ("metric", "safety_distance", _nonneg),
    "rejoin_tolerance": ("metric", "rejoin_tolerance", _pos),
    "follower.speed_p": ("follower", "speed_p", _nonneg),
    "follower.speed_i": ("follower", "speed_i", _nonneg),
    "follower.heading_p": ("follower", "heading_p", _nonneg),
    "follower.lookahead": ("follower", "lookahead", _pos),
    "follower.cross_i": ("follower", "cross_i", _nonneg),
    "follower.integrator_limit": ("follower", "integrator_limit", _pos),
    "follower.turn_rate_limit": ("follower", "turn_rate_limit", _pos),
}
# parameters with effects or checks beyond one field, applied by _apply_special
_SPECIAL = {
    "avoidance.detection_radius",
    "avoidance.release_radius",
    "avoidance.trigger",
    "robot.speed",
    "robot.turn_rate_limit",
    "robot.tracking_error.speed",
    "robot.tracking_error.turn_rate",
    "duration",
    "sensor.delay",
}
_ROBOT_START = {"robot.start.x": "x", "robot.start.y": "y", "robot.start.heading": "heading"}


def _obstacle_plain(parts: tuple) -> tuple[int, str] | None:
    """``obstacles.<i>.radius | start.x | start.y | velocity.x | velocity.y`` -> (i, name)."""
    if len(parts) >= 3 and parts[0] == "obstacles" and isinstance(parts[1], int):
        name = ".".join(str(p) for p in parts[2:])
        if name in ("radius", "start.x", "start.y", "velocity.x", "velocity.y"):
            return parts[1], name
    return None


def columnar_supported(base: Scenario, names) -> bool:
    """Can every parameter in ``names`` be applied as a column over ``base``?

    The ``avoidance.*`` columns are the line-of-sight unit's record fields; another
    method's parameters go through one validated scenario per trial.
    """
    from losavoid.laws.los_family import LOS_UNIT
    from losavoid.methods import get_method

    los_unit = get_method(base.avoidance.method).unit is LOS_UNIT
    for path in names:
        parts = split_path(path)
        if path.startswith("avoidance.") and not los_unit:
            return False
        if path in _PLAIN or path in _SPECIAL:
            continue
        if path in _ROBOT_START:
            if base.path.kind != "none":  # a path's start arc depends on the robot's start
                return False
            continue
        d = _obstacle_derived(parts) or _obstacle_plain(parts)
        if d is None or d[0] >= len(base.obstacles):
            return False
        if d[1] == "closest_approach":  # placed trial by trial (overrides.py)
            return False
        kind = base.obstacles[d[0]].kind
        if kind == "constant":
            continue
        own_speed = kind in SPEED_KINDS and kind != "waypoints"
        if own_speed and d[1] in ("speed", "speed_ratio", "radius"):
            continue  # pursuit / intercept: their own speed field
        return False
    return True


def _numeric(values) -> np.ndarray | None:
    """A float column, or None for values that are not plain numbers (bools, strings)."""
    if any(isinstance(v, bool | str) for v in values):
        return None
    return np.asarray(values, dtype=np.float64)


def _require(ok: np.ndarray) -> None:
    if not np.all(ok):
        raise BadTrialError(int(np.flatnonzero(~ok)[0]))


def columnar_batch(
    base: Scenario,
    plain_base: Scenario,
    fixed: dict,
    columns: dict[str, list],
    n: int,
    validate_row: Callable[[int], object] | None = None,
) -> Batch | None:
    """The batch of ``n`` trials: ``base`` (fixed overrides applied) with the columns applied.

    ``plain_base`` is the base scenario with only the plain (not derived) fixed
    overrides, ``fixed`` the derived ones: every obstacle's derived parameters
    are recomputed from those and the trial's columns. Returns
    None when a column cannot be applied this way (the caller builds the
    trials one by one); raises :class:`BadTrialError` for an invalid value.

    ``validate_row(j)``, if given, validates trial j's whole scenario (raising
    on a bad one); it is called for the trials holding each column's smallest
    and largest value, a net for checks of the scenario this module does not
    spell out (a few scenarios per chunk).
    """
    if not columnar_supported(base, list(fixed) + list(columns)):
        return None
    batch = Batch.tile(base, n)
    cols: dict[str, np.ndarray] = {}
    for path, values in columns.items():
        if path == "avoidance.trigger":
            if not all(isinstance(v, str) for v in values):
                return None
            ok = np.array([v in TRIGGER_KINDS for v in values], bool)
            _require(ok)
            batch.method["kind"] = [TRIGGER_KINDS[v] for v in values]
            continue
        col = _numeric(values)
        if col is None:
            return None
        cols[path] = col
    for path, col in cols.items():
        if path in _PLAIN:
            record, name, check = _PLAIN[path]
            _require(check(col))
            getattr(batch, record)[name] = col
        elif path in _ROBOT_START:
            _require(_finite(col))
            batch.robot[_ROBOT_START[path]] = col
    _apply_special(batch, base, cols)
    with np.errstate(over="ignore", invalid="ignore"):  # non-finite results fail the checks
        _apply_obstacles(batch, base, plain_base, fixed, cols)
    if validate_row is not None:
        rows = {0}
        for col in cols.values():
            rows |= {int(np.argmin(col)), int(np.argmax(col))}
        for j in sorted(rows):
            validate_row(j)
    return batch


def _apply_special(batch: Batch, base: Scenario, cols: dict[str, np.ndarray]) -> None:
    a, r = base.avoidance, base.robot
    trig = batch.method
    if "avoidance.detection_radius" in cols:
        v = cols["avoidance.detection_radius"]
        _require(_pos(v))
        trig["detection_radius"] = v
        if a.release_radius is None and "avoidance.release_radius" not in cols:
            trig["release_radius"] = v  # no release radius: release at R
    if "avoidance.release_radius" in cols:
        v = cols["avoidance.release_radius"]
        _require(_pos(v))
        trig["release_radius"] = v
    if "avoidance.release_radius" in cols or (
        "avoidance.detection_radius" in cols and a.release_radius is not None
    ):
        _require(trig["release_radius"] >= trig["detection_radius"])
    if "robot.speed" in cols:
        v = cols["robot.speed"]
        lo, hi = r.speed_limits
        _require(_pos(v) & (v >= lo) & (v <= hi))  # as Robot's validator: no silent clipping
        batch.path["cruise"] = v
    if "robot.turn_rate_limit" in cols:
        v = cols["robot.turn_rate_limit"]
        _require(_pos(v))
        batch.limits["turn_rate_limit"] = v
        if base.follower.turn_rate_limit is None and "follower.turn_rate_limit" not in cols:
            batch.follower["turn_rate_limit"] = v
    random = r.tracking_error.kind == "random"
    for path, name in (
        ("robot.tracking_error.speed", "speed_error"),
        ("robot.tracking_error.turn_rate", "turn_error"),
    ):
        if path in cols:
            v = cols[path]
            _require(_nonneg(v) if random else _finite(v))
            batch.actuator[name] = v
    dt = base.dt
    if "duration" in cols:
        v = cols["duration"]
        _require(_pos(v) & (dt <= v))
        with np.errstate(over="ignore", invalid="ignore"):  # huge values: as Scenario.steps
            batch.run["steps"] = np.rint(v / dt)  # Python's round: half to even
    if "sensor.delay" in cols:
        v = cols["sensor.delay"]
        _require(_nonneg(v))
        with np.errstate(over="ignore", invalid="ignore"):
            batch.sensor["delay_steps"] = np.rint(v / dt)


def _apply_obstacles(
    batch: Batch, base: Scenario, plain_base: Scenario, fixed: dict, cols: dict[str, np.ndarray]
) -> None:
    """Plain obstacle columns, then every obstacle's derived parameters (apply_overrides order)."""
    n = batch.size
    r = plain_base.robot
    cruise = cols.get("robot.speed", np.full(n, float(r.speed)))
    plain: dict[int, dict[str, np.ndarray]] = {}
    derived: dict[int, dict[str, np.ndarray]] = {}
    for path, value in fixed.items():
        d = _obstacle_derived(split_path(path))
        if d is not None:
            derived.setdefault(d[0], {})[d[1]] = np.full(n, float(value))
    for path, col in cols.items():
        parts = split_path(path)
        d = _obstacle_derived(parts)
        if d is not None:
            derived.setdefault(d[0], {})[d[1]] = col
            continue
        p = _obstacle_plain(parts)
        if p is not None:
            plain.setdefault(p[0], {})[p[1]] = col
    for i, params in plain.items():
        for name, col in params.items():
            if name == "radius":
                _require(_nonneg(col))
                batch.obs_radius[:, i] = col
            else:
                _require(_finite(col))
                target = batch.obs0 if name.startswith("start") else batch.obs_vel
                target[:, i, 0 if name.endswith("x") else 1] = col
    for i, params in derived.items():
        ob = plain_base.obstacles[i]
        ratio = params.get("speed_ratio")
        speed = ratio * cruise if ratio is not None else None
        speed = params.get("speed", speed)
        if ob.kind != "constant":  # pursuit / intercept: their own speed
            if speed is not None:
                _require(_nonneg(speed))
                batch.obs_speed[:, i] = speed
            continue
        own = plain.get(i, {})
        vx = own.get("velocity.x", np.full(n, float(ob.velocity.x)))
        vy = own.get("velocity.y", np.full(n, float(ob.velocity.y)))
        if speed is None:
            speed = _map2(math.hypot, vx, vy)
        if "heading" in params:
            heading = params["heading"]
        else:
            _require(~((vx == 0.0) & (vy == 0.0) & (speed != 0.0)))
            heading = _map2(math.atan2, vy, vx)
        _require(_finite(heading))
        vel_x = speed * _map1(math.cos, heading)
        vel_y = speed * _map1(math.sin, heading)
        _require(_finite(vel_x) & _finite(vel_y))
        batch.obs_vel[:, i, 0], batch.obs_vel[:, i, 1] = vel_x, vel_y
        if "collision_time" in params:
            t_meet = params["collision_time"]
            miss = params.get("miss_distance", np.zeros(n))
            rs = r.start
            x0 = cols.get("robot.start.x", np.full(n, float(rs.x)))
            y0 = cols.get("robot.start.y", np.full(n, float(rs.y)))
            psi = cols.get("robot.start.heading", np.full(n, float(rs.heading)))
            _require(_finite(psi))
            cos_psi, sin_psi = _map1(math.cos, psi), _map1(math.sin, psi)
            px = x0 + cruise * t_meet * cos_psi - miss * sin_psi
            py = y0 + cruise * t_meet * sin_psi + miss * cos_psi
            sx, sy = px - vel_x * t_meet, py - vel_y * t_meet
            _require(_finite(sx) & _finite(sy))
            batch.obs0[:, i, 0], batch.obs0[:, i, 1] = sx, sy


def _map1(f, a: np.ndarray) -> np.ndarray:
    """``f`` (a ``math`` function) element by element: the very values the per-trial way gets.

    numpy's own ``cos``/``sin``/``arctan2`` may use other (SIMD) implementations
    whose last bit differs; a constant column costs one call.
    """
    if len(a) and np.all(a == a[0]):
        return np.full(len(a), f(float(a[0])))
    return np.fromiter((f(x) for x in a.tolist()), np.float64, len(a))


def _map2(f, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Two-argument :func:`_map1`."""
    if len(a) and np.all(a == a[0]) and np.all(b == b[0]):
        return np.full(len(a), f(float(a[0]), float(b[0])))
    pairs = zip(a.tolist(), b.tolist(), strict=True)
    return np.fromiter((f(x, y) for x, y in pairs), np.float64, len(a))


__all__ = ["BadTrialError", "columnar_batch", "columnar_supported"]
