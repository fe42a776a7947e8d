"""Scenario overrides for sweep trials: dotted-path values and derived obstacle parameters.

:func:`apply_overrides` edits a copy of a scenario tree (copy-on-write, so
unchanged sub-trees stay shared with the base); :func:`build_scenario` also
re-validates it into a :class:`~losavoid.scenario.Scenario`.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ValidationError

from losavoid.experiments.sweep_spec import (
    SPEED_KINDS,
    Scalar,
    SweepSpecError,
    _obstacle_derived,
    format_validation_error,
    split_path,
)
from losavoid.scenario import Scenario

# ----------------------------------------------------------------------------- overrides


def _get(node, key):
    """``node[key]`` of a mapping or list, or the field ``key`` of a pydantic model."""
    return getattr(node, key) if isinstance(node, BaseModel) else node[key]


_FIELD_NAMES: dict[type, tuple[str, ...]] = {}


def _fields(model: BaseModel) -> dict:
    """A model's fields as a new mapping (values not copied)."""
    cls = type(model)
    names = _FIELD_NAMES.get(cls)
    if names is None:
        names = _FIELD_NAMES[cls] = tuple(cls.model_fields)
    return {f: getattr(model, f) for f in names}


class _CopyOnWrite:
    """A scenario tree whose containers are copied only where an override writes.

    The tree may mix mappings, lists and (frozen, already validated) pydantic
    models; a model on an override's path becomes a mapping of its fields.
    Unchanged sub-trees stay shared with the base: pydantic takes a model
    instance as it is, so re-validating the tree checks exactly what changed,
    plus every validator above it up to the whole scenario.
    """

    def __init__(self, tree):
        self.root = _fields(tree) if isinstance(tree, BaseModel) else dict(tree)
        self._own = {id(self.root)}

    def node(self, parts) -> dict | list:
        """The container at ``parts``, made this tree's own (copied) on the way down."""
        node = self.root
        for p in parts:
            child = node[p]
            if id(child) not in self._own:
                if isinstance(child, BaseModel):
                    child = _fields(child)
                else:
                    child = dict(child) if isinstance(child, dict) else list(child)
                node[p] = child
                self._own.add(id(child))
            node = child
        return node


def apply_overrides(tree, overrides: dict[str, Scalar]) -> dict:
    """A copy of a scenario mapping (or Scenario) with dotted-path overrides applied.

    Plain paths first, then the derived obstacle parameters ``heading``,
    ``speed``, ``speed_ratio`` (see :mod:`losavoid.experiments.sweep_spec`;
    the ratio uses the overridden ``robot.speed``).
    """
    cow = _CopyOnWrite(tree)
    out = cow.root
    derived: dict[int, dict[str, float]] = {}
    for path, value in overrides.items():
        value = value.item() if isinstance(value, np.generic) else value
        parts = split_path(path)
        d = _obstacle_derived(parts)
        if d is not None:
            derived.setdefault(d[0], {})[d[1]] = value
        else:
            cow.node(parts[:-1])[parts[-1]] = value
    for i, params in derived.items():
        ob = cow.node(["obstacles", i])
        kind = ob.get("kind", "constant")
        if kind != "constant" and ({"collision_time", "miss_distance"} & set(params)):
            raise SweepSpecError(
                f"obstacles.{i}: collision_time needs a constant-velocity obstacle"
            )
        ratio = params.get("speed_ratio")
        cruise = float(_get(out["robot"], "speed"))
        speed = float(ratio) * cruise if ratio is not None else None
        speed = float(params["speed"]) if "speed" in params else speed
        if kind in SPEED_KINDS:
            if "heading" in params:
                raise SweepSpecError(f"obstacles.{i}.heading: obstacle {i} of kind {kind!r}")
            if speed is not None:
                ob["speed"] = speed
            continue
        vel = cow.node(["obstacles", i, "velocity"])
        vx, vy = float(vel["x"]), float(vel["y"])
        if speed is None:
            speed = math.hypot(vx, vy)
        if "heading" in params:
            heading = float(params["heading"])
        elif vx == 0.0 and vy == 0.0 and speed != 0.0:
            raise SweepSpecError(
                f"obstacles.{i}.speed_ratio: obstacle {i} does not move in the base scenario, "
                f"so it has no heading to keep; set obstacles.{i}.heading as well"
            )
        else:
            heading = math.atan2(vy, vx)
        if not math.isfinite(heading):
            raise SweepSpecError(f"obstacles.{i}.heading: must be finite (got {heading!r})")
        vel["x"], vel["y"] = speed * math.cos(heading), speed * math.sin(heading)
        if "collision_time" in params:
            _place_on_collision_course(out, i, params["collision_time"], params)
        elif "miss_distance" in params:
            raise SweepSpecError(
                f"obstacles.{i}.miss_distance: needs obstacles.{i}.collision_time as well"
            )
    return out


def _place_on_collision_course(tree: dict, i: int, t_meet: float, params: dict) -> None:
    r = tree["robot"]
    start = _get(r, "start")
    x0, y0 = float(_get(start, "x")), float(_get(start, "y"))
    psi = float(_get(start, "heading"))
    v, t_meet = float(_get(r, "speed")), float(t_meet)
    miss = float(params.get("miss_distance", 0.0))
    px = x0 + v * t_meet * math.cos(psi) - miss * math.sin(psi)
    py = y0 + v * t_meet * math.sin(psi) + miss * math.cos(psi)
    ob = tree["obstacles"][i]
    vel = ob["velocity"]
    ob["start"] = {"x": px - float(vel["x"]) * t_meet, "y": py - float(vel["y"]) * t_meet}


def build_scenario(tree, overrides: dict[str, Scalar]):
    """Apply overrides to a scenario mapping (or Scenario) and re-validate it.

    A bad value raises SweepSpecError naming its path.
    """
    data = apply_overrides(tree, overrides)
    try:
        return Scenario.model_validate(data)
    except ValidationError as err:
        shown = ", ".join(f"{k}={v!r}" for k, v in overrides.items())
        raise SweepSpecError(
            f"{format_validation_error(err)} (with {shown or 'no overrides'})"
        ) from None


__all__ = ["apply_overrides", "build_scenario"]
