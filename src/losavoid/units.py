"""Units of what losavoid writes: run metrics, sweep parameters (SI; angles in radians).

``"1"`` marks a dimensionless number or a boolean; ``"-"`` a ratio. The same tables
label the sweep plots' axes and go into the Parquet schema metadata of trajectories
and sweep results, so a reader finds the units without the docs.
"""

from __future__ import annotations

SUMMARY_UNITS: dict[str, str] = {
    "min_distance": "m",
    "time_of_min_distance": "s",
    "safety_violation": "1",
    "contact": "1",
    "avoidance_time": "s",
    "detection_time": "s",
    "max_path_deviation": "m",
    "final_path_deviation": "m",
    "time_to_rejoin": "s",
    "safety_distance": "m",
    "detection_radius": "m",
    "seed": "1",
}
"""Units of the metrics in ``summary.json`` and in sweep results."""

# sweep parameters (dotted scenario paths; "<i>" an obstacle index): a name and a unit
_PARAMETERS = {
    "duration": ("duration", "s"),
    "dt": ("time step dt", "s"),
    "safety_distance": ("safety distance dsf", "m"),
    "robot.speed": ("robot speed", "m/s"),
    "robot.turn_rate_limit": ("robot turn-rate limit", "rad/s"),
    "robot.start.heading": ("robot start heading", "rad"),
    "robot.tracking_error.speed": ("speed tracking error dv", "m/s"),
    "robot.tracking_error.turn_rate": ("turn-rate tracking error dpsi", "rad/s"),
    "avoidance.gain": ("avoidance gain k", "1/s"),
    "avoidance.detection_radius": ("detection radius R", "m"),
    "avoidance.release_radius": ("release radius", "m"),
    "follower.turn_rate_limit": ("follower turn-rate bound b", "rad/s"),
    "follower.heading_p": ("follower heading gain", "1/s"),
    "sensor.bearing_noise": ("bearing noise (std)", "rad"),
    "sensor.delay": ("sensor delay", "s"),
    "sensor.field_of_view": ("field of view (half-angle)", "rad"),
    "obstacles.<i>.speed": ("obstacle <i> speed", "m/s"),
    "obstacles.<i>.speed_ratio": ("obstacle <i> speed / robot speed", "-"),
    "obstacles.<i>.heading": ("obstacle <i> heading", "rad"),
    "obstacles.<i>.collision_time": ("obstacle <i> collision time", "s"),
    "obstacles.<i>.miss_distance": ("obstacle <i> miss distance (left +)", "m"),
    "obstacles.<i>.radius": ("obstacle <i> radius", "m"),
    "obstacles.<i>.start.x": ("obstacle <i> start x", "m"),
    "obstacles.<i>.start.y": ("obstacle <i> start y", "m"),
    "obstacles.<i>.velocity.x": ("obstacle <i> velocity x", "m/s"),
    "obstacles.<i>.velocity.y": ("obstacle <i> velocity y", "m/s"),
    "obstacles.<i>.closest_approach": ("obstacle <i> closest approach (left +)", "m"),
    "robot.start.x": ("robot start x", "m"),
    "robot.start.y": ("robot start y", "m"),
    "path.heading": ("path heading", "rad"),
    "path.radius": ("path radius", "m"),
    "rejoin_tolerance": ("rejoin tolerance", "m"),
}

INDEX_UNITS = {"trial": "1", "point": "1", "replicate": "1"}
"""The sweep result's bookkeeping columns (indices, dimensionless)."""


def parameter_name_unit(path: str) -> tuple[str, str] | None:
    """``(name, unit)`` of a sweep parameter's dotted path, or None when unknown."""
    parts = path.split(".")
    index = None
    if len(parts) > 2 and parts[0] == "obstacles" and parts[1].isdigit():
        index, parts[1] = parts[1], "<i>"
    known = _PARAMETERS.get(".".join(parts))
    if known is None:
        return None
    name, unit = known
    return (name.replace("<i>", index) if index is not None else name), unit


def result_units(columns) -> dict[str, str]:
    """Unit of each known column of a sweep result (metrics, parameters, indices)."""
    out = {}
    for c in columns:
        if c in SUMMARY_UNITS:
            out[c] = SUMMARY_UNITS[c]
        elif c in INDEX_UNITS:
            out[c] = INDEX_UNITS[c]
        elif (known := parameter_name_unit(c)) is not None:
            out[c] = known[1]
    return out


def schema_with_units(schema, extra: dict[str, str] | None = None):
    """An Arrow schema whose every known column carries ``{"unit": ...}`` field metadata, as
    a trajectory file's do (``extra``: units of further columns, e.g. a benchmark's)."""
    import pyarrow as pa

    units = {**result_units(schema.names), **(extra or {})}
    fields = [
        f.with_metadata({**(f.metadata or {}), b"unit": units[f.name].encode()})
        if f.name in units
        else f
        for f in schema
    ]
    return pa.schema(fields, metadata=schema.metadata)
