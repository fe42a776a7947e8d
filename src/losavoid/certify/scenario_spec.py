"""One robot, one file: a certify problem read from a scenario, and a designed gain written back.

``losavoid certify`` takes a certify spec (docs/certify.md) or a scenario file or
built-in name (docs/scenarios.md). From a scenario (SI units, radians):

* ``robot.speed_min``, ``robot.speed_max`` (Vr_min, Vr_max, m/s): ``robot.speed_limits``
  (the commanded speed stays inside them); a minimum of 0 is treated as :func:`speed_floor`
  says (and the command prints how);
* ``robot.turn_rate_limit`` (rad/s): ``robot.turn_rate_limit``;
* ``robot.tracking_turn_rate_bound`` (b, rad/s): the follower's ``turn_rate_limit``
  (0 for ``path: none``, which does not steer);
* ``robot.speed_error``, ``robot.turn_rate_error`` (dv m/s, dpsi rad/s): the absolute
  values of ``robot.tracking_error``;
* ``obstacle.speed_max`` (Vo_max, m/s): the fastest obstacle (``|velocity|``, ``speed``, or
  the largest scheduled ``|velocity|``);
* ``safety_distance`` (dsf, m), ``detection_radius`` (R, m): the scenario's;
* ``law.gain`` (k, 1/s): ``avoidance.gain``; the proof constants dd, cd, lambda_v that a
  scenario does not have are chosen for that k by :func:`proof_constants`.

:func:`write_gain` puts a designed k into a scenario file's ``avoidance.gain``, keeping
its comments and layout, through a temporary file and a rename.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from losavoid.certify.design import theorem_design_values
from losavoid.certify.spec import CertifySpec, LawGains, SpecError, load_spec, parse_spec
from losavoid.io.atomic import atomic_path
from losavoid.io.yamlio import read_yaml
from losavoid.scenario import Scenario, ScenarioError, builtin_names, load_scenario

SCENARIO_KEYS = {"duration", "dt", "obstacles"}
"""Top-level keys that mark a YAML file as a scenario rather than a certify spec."""


def scenario_obstacle_speed(sc: Scenario) -> float:
    """The largest speed (m/s) any of the scenario's obstacles can have."""
    speeds = [0.0]
    for o in sc.obstacles:
        if o.kind == "constant":
            speeds.append(math.hypot(o.velocity.x, o.velocity.y))
        elif o.kind == "schedule":
            speeds += [math.hypot(vx, vy) for vx, vy in o.schedule_velocities]
        else:
            speeds.append(float(o.speed))
    return max(speeds)


def proof_constants(spec: CertifySpec, gain: float, n: int = 241) -> LawGains:
    """dd, cd, lambda_v (rad, rad, 1/s) for a fixed gain k (1/s): the theorem's best point.

    A log grid over ``dd in [1e-4, 10]``, ``cd in [1e-4, pi/2]`` with lambda_v at its
    optimum (as the gain design does); the point that certifies the largest Vo_max under
    the printed conditions, or, if none is feasible, the least violating one.
    """
    logdd, logcd = np.meshgrid(np.linspace(-4, 1, n), np.linspace(-4, math.log10(math.pi / 2), n))
    logk = np.full_like(logdd, math.log10(gain))
    val, viol, lam = theorem_design_values(spec, logk, logdd, logcd, "as_printed", "vo_max")
    val = np.where(np.isfinite(val), val, -np.inf)
    feasible = viol <= 0
    i = int(np.argmax(np.where(feasible, val, -np.inf))) if feasible.any() else int(np.argmin(viol))
    return LawGains(
        gain=gain,
        dd=float(10 ** logdd.flat[i]),
        cd=float(10 ** logcd.flat[i]),
        lambda_v=max(float(lam.flat[i]) * (1.0 - 1e-9), 0.0),
    )


CERTIFIABLE = ("los", "los-side", "los-near", "los-size")
"""The methods whose law the certificate describes (``losavoid.certify.variants``)."""


STOPPING_FLOOR = 0.5
"""For a robot that may stop on a path, certify answers for one that keeps at least this share
of its cruise speed (``robot.speed_limits[0] = STOPPING_FLOOR * robot.speed``), and says so."""


def speed_floor(sc: Scenario) -> tuple[float, str | None]:
    """Vr_min (m/s) certify uses for a scenario, and a sentence when it is not speed_limits[0].

    * ``speed_limits[0] > 0``: that minimum, no sentence;
    * it is 0 and ``path: none``: the robot holds ``robot.speed`` (nothing slows it but the
      tracking error ``|dv|``), so ``Vr_min = robot.speed - |dv|``, which is sound;
    * it is 0 and a path is followed: the follower may slow the robot to a stop, where no
      moving obstacle can be certified and the theorem (which divides by Vr_min) is
      undefined; certify then answers for a robot with ``speed_limits[0] = STOPPING_FLOOR *
      robot.speed`` and names that change: a result for the robot you would run after it.
    """
    lo = sc.robot.speed_limits[0]
    if lo > 0.0:
        return lo, None
    dv = abs(sc.robot.tracking_error.speed)
    if sc.path.kind == "none" and sc.robot.speed - dv > 0.0:
        v = sc.robot.speed - dv
        return v, (
            f"Minimum speed: robot.speed_limits allow 0 m/s, but with path: none the robot holds "
            f"robot.speed {sc.robot.speed:g} m/s (tracking error {dv:g} m/s), so certify uses "
            f"Vr_min = {v:.4g} m/s (sound for this scenario)."
        )
    v = STOPPING_FLOOR * sc.robot.speed
    return v, (
        f"Minimum speed: robot.speed_limits [0, {sc.robot.speed_limits[1]:g}] let the follower "
        f"stop the robot, and a robot that can stop certifies no moving obstacle (the theorem "
        f"divides by Vr_min); this result is for robot.speed_limits [{v:.4g}, "
        f"{sc.robot.speed_limits[1]:g}] (Vr_min = {STOPPING_FLOOR:g} x robot.speed): set that "
        f"minimum to run the robot certified here."
    )


def spec_from_scenario(sc: Scenario, source: str = "scenario") -> CertifySpec:
    """The certify problem of a scenario's robot, follower, obstacles and law (module doc).

    Only a scenario whose ``avoidance.method`` is one of :data:`CERTIFIABLE` has a problem:
    any other method (a baseline's gain is not the LOS gain) is refused in one line. Vr_min
    comes from :func:`speed_floor` (a robot that may stop is certified as one that keeps a
    floor, which :func:`speed_floor` names).
    """
    method = getattr(sc.avoidance, "method", "los")
    if method not in CERTIFIABLE:
        raise SpecError(
            f"{source}: avoidance.method: certify cannot certify {method!r}; it certifies "
            f"{', '.join(CERTIFIABLE)} (the line-of-sight law and its variants)"
        )
    lo, _ = speed_floor(sc)
    hi = sc.robot.speed_limits[1]
    te = sc.robot.tracking_error
    b = 0.0 if sc.path.kind == "none" else sc.tracking_turn_rate
    data = {
        "robot": {
            "speed_min": lo,
            "speed_max": hi,
            "turn_rate_limit": sc.robot.turn_rate_limit,
            "tracking_turn_rate_bound": b,
            "speed_error": abs(te.speed),
            "turn_rate_error": abs(te.turn_rate),
        },
        "obstacle": {"speed_max": scenario_obstacle_speed(sc)},
        "safety_distance": sc.safety_distance,
        "detection_radius": sc.avoidance.detection_radius,
    }
    try:
        spec = parse_spec(data)
    except SpecError as err:
        raise SpecError(f"{source}: derived certify spec: {err}") from None
    return spec.with_law(proof_constants(spec, sc.avoidance.gain))


def is_scenario_source(source: str | Path) -> bool:
    """True for a built-in scenario name or a YAML file with a scenario's top-level keys."""
    path = Path(source)
    if not path.exists():
        return str(source) in builtin_names()
    data = read_yaml(path, SpecError)
    return isinstance(data, dict) and set(data) >= SCENARIO_KEYS


def load_certify_input(source: str | Path) -> tuple[CertifySpec, Scenario | None]:
    """A certify spec from a spec file, a scenario file or a built-in scenario name.

    Returns the spec and the scenario it came from (None for a spec file); any problem
    raises :class:`SpecError` with one line naming the field and the value.
    """
    if not is_scenario_source(source):
        if not Path(source).exists():
            raise SpecError(
                f"{source}: no such file or built-in scenario "
                f"(built-ins: {', '.join(builtin_names())})"
            )
        return load_spec(source), None
    try:
        sc = load_scenario(source)
    except ScenarioError as err:
        raise SpecError(str(err)) from None
    return spec_from_scenario(sc, str(source)), sc


def write_gain(path: str | Path, gain: float) -> Path:
    """Set ``avoidance.gain`` (k, 1/s) in the scenario file ``path``, keeping comments.

    The new file is validated as a scenario before it replaces the old one (atomically:
    a temporary file in the same folder, then a rename), so a failure loses nothing.
    """
    from ruamel.yaml import YAML
    from ruamel.yaml.util import load_yaml_guess_indent

    path = Path(path)
    text = path.read_text(encoding="utf-8")
    data, indent, block_seq_indent = load_yaml_guess_indent(text)
    if data.get("avoidance") is None:
        data["avoidance"] = {}
    data["avoidance"]["gain"] = float(gain)
    yaml = YAML()
    yaml.width = 4096  # never re-wrap the user's lines
    if not block_seq_indent:  # no block sequences, or dashes at their key's column (offset 0)
        yaml.indent(mapping=indent or 2, sequence=indent or 2, offset=0)
    else:  # ruamel's documented use of its guesses
        yaml.indent(mapping=block_seq_indent, sequence=indent, offset=block_seq_indent)
    with atomic_path(path) as tmp:  # renamed onto path only if valid
        with open(tmp, "w", encoding="utf-8") as fh:
            yaml.dump(data, fh)
        load_scenario(tmp)  # the written file must still be a valid scenario
    return path


def check_write_gain(source: str, scenario: Scenario | None, write: bool, design: bool) -> None:
    """``--write-gain`` needs ``--design`` and a scenario file (not a spec, not a built-in)."""
    if not write:
        return
    if not design:
        raise SpecError("--write-gain: needs --design (it writes the designed gain)")
    if scenario is None or not Path(source).is_file():
        raise SpecError(
            f"--write-gain: {source} is not a scenario file (a built-in or a certify spec "
            "cannot be written back; copy the scenario to a file first)"
        )


def write_designed_gain(source: str, result: dict, wanted: float) -> dict:
    """Write the reachability design's gain into ``source`` if it covers ``wanted``.

    ``wanted`` (m/s) is the scenario's fastest obstacle: the gain is written only when the
    sound certificate guarantees the safety distance at every entry angle for obstacles that
    fast. Returns ``{"file", "gain", "certificate", "covers"}``; otherwise raises
    :class:`SpecError` with one line saying what the best gain does certify.
    """
    d = result["design"]["reach"]
    certified = d["law"] is not None
    value = float(d["value"])
    if not certified or value < wanted:
        best = (
            f"the best, k = {d['law']['gain']:.4g} 1/s, certifies obstacles up to {value:.4g} m/s"
            if certified
            else "none certifies even a static obstacle at every entry angle"
        )
        lo, hi = d["details"]["scan_gains"][0], d["details"]["scan_gains"][-1]
        raise SpecError(
            f"--write-gain: {source} not changed: no gain in [{lo:.3g}, {hi:.3g}] 1/s certifies "
            f"this scenario's obstacles (up to {wanted:.4g} m/s) at every entry angle; {best}"
        )
    gain = float(d["law"]["gain"])
    write_gain(source, gain)
    return {
        "file": str(source),
        "gain": gain,
        "certificate": "reach",
        "covers": f"every entry angle, obstacles up to {value:.4g} m/s "
        f"(this scenario's fastest: {wanted:.4g} m/s)",
    }
