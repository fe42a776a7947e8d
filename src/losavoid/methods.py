"""The registry of avoidance methods: one file and one decorator per method.

A scenario picks its method with ``avoidance.method`` (default ``los``); the
rest of ``avoidance`` are that method's own parameters, a pydantic model with
unknown keys rejected. The models of every registered method form a
discriminated union on ``method`` (:func:`avoidance_union`), the way a path
is chosen by ``kind``.

Each method lives in its own module and registers its parameter model with
:func:`register_method`, which refuses a name already taken. The modules are
light: a method that needs a heavy library (pyrvo, a QP solver) imports it
only inside its factory, when a trial is set up, so ``import losavoid`` loads
neither. An unknown name gets a "did you mean" from :mod:`difflib`.

Every method declares what it **senses**:

* ``bearing``: the line-of-sight angle only (the body-frame bearing of the
  obstacle, and a range reading used by nothing but the trigger);
* ``bearing+size``: the line-of-sight angle and the obstacle's apparent
  angular size (rad), no range;
* ``position+velocity``: the obstacle's relative position (m) and velocity
  (m/s);
* ``nothing``: no obstacle information (``none``, the reference).

The harness hands a method an observation holding exactly the fields its
declaration names, so a bearing-only method cannot read a position.

Where a method runs: ``engine`` methods are laws compiled in the batched
engine (``losavoid.sim.engine``); ``harness`` methods are the position-based
baselines stepped by ``losavoid.experiments.baselines.harness`` with the same
unicycle, limits, path follower and sensor noise.
"""

from __future__ import annotations

import difflib
import importlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar, Literal, NamedTuple, Union

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, SerializeAsAny, WrapValidator

SENSES = {
    "nothing": "nothing",
    "bearing": "LOS angle",
    "bearing+size": "LOS angle + size",
    "position+velocity": "position + velocity",
}
Senses = Literal["nothing", "bearing", "bearing+size", "position+velocity"]
RunsIn = Literal["engine", "harness"]
DEFAULT_METHOD = "los"

# Modules that register the built-in methods (imported on first use of the registry).
BUILTIN_MODULES = (
    "losavoid.laws.los",
    "losavoid.laws.los_ahead",
    "losavoid.laws.los_side",
    "losavoid.laws.los_near",
    "losavoid.laws.los_size",
    "losavoid.laws.los_ttc",
    "losavoid.experiments.baselines.none",
    "losavoid.experiments.baselines.orca",
    "losavoid.experiments.baselines.vo",
    "losavoid.experiments.baselines.cbf",
    "losavoid.experiments.baselines.apf",
    "losavoid.experiments.baselines.camera_fed",
)


class Readings(NamedTuple):
    """What a compiled method may see of several obstacles at one step: (M,) arrays.

    Row ``j`` is obstacle (or detection) ``j``; rows with ``valid`` False carry
    nothing. The engine's sensor fills every obstacle's row (valid within the unit's
    reach); a robot's ``Supervisor.step`` one row per ``Measurement`` it is given.
    """

    t: Any  # s: when each reading was taken (a delayed reading is older than the step)
    bearing: Any  # rad: body-frame bearing (left of the nose positive)
    size: Any  # rad: apparent angular size (nan when not measured)
    range: Any  # m: range to the surface (inf when not measured)
    valid: Any  # bool: a detection at all


class Own(NamedTuple):
    """The robot's own motion as its odometry and gyro give it (SI units)."""

    heading: float  # rad: heading (lambda = heading + bearing)
    speed: float  # m/s: measured speed (nan when not known)
    turn_rate: float  # rad/s: measured turn rate (nan when not known)
    dt: float  # s: the control period


@dataclass(frozen=True)
class MethodUnit:
    """A compiled method: its record, its state and its four functions (all jitable).

    ``record`` and ``state`` are ``typing.NamedTuple`` classes; the functions are
    numba ``register_jitable`` functions defined at module level (the engine's
    kernel for the unit is generated from their module and names), pure numpy
    arithmetic that a robot's ``Supervisor`` calls with Python floats:

    * ``init_state(rec) -> state``;
    * ``sense(rec, state, readings, own) -> state``: the measurement folded in
      (filters, latches, size to range); ``readings`` a :class:`Readings`,
      ``own`` an :class:`Own`;
    * ``command(rec, state, readings, own, speed_tr, turn_tr) -> (speed, turn_rate,
      active, state)``: the command (m/s, rad/s) from the follower's (``*_tr``)
      and the method's state; ``active`` whether avoidance is on (the follower's
      integrators freeze). The robot's limits are applied after it;
    * ``reach(rec) -> (trigger, rel, reach)`` (m): ``reach`` the range beyond which the
      method ignores a reading (the engine then measures no bearing); ``trigger``
      and ``rel`` the ranges at which the method's command may change with no
      reading (it may skip evaluating the range exactly away from the three);
    * ``perceived_range(rec, range, size) -> m``: the range the method takes a
      reading at (from its apparent size for a size-sensing method);
    * ``uses_size(rec) -> bool``: whether the engine's sensor measures the
      apparent size (with the bearing noise of each edge).

    ``quiet_when_blind``: with no valid reading and avoidance off the command is
    the follower's and the state stays as it is (the engine may then coast).
    """

    name: str
    record: type
    state: type
    init_state: Callable
    sense: Callable
    command: Callable
    reach: Callable
    perceived_range: Callable
    uses_size: Callable
    quiet_when_blind: bool = False


class UnknownMethodError(ValueError):
    """A method name that is not registered (the message suggests the nearest name)."""


class MethodParams(BaseModel):
    """Base of every method's parameters: frozen, unknown keys rejected, finite numbers.

    Every method reacts to obstacles within ``detection_radius`` (m, measured
    to the obstacle's surface) only: the same sensing range for all of them.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    method: str
    detection_radius: Annotated[float, Field(gt=0.0, description="sensing range R, m")] = 2.0
    # set by register_method
    senses: ClassVar[str] = ""
    runs_in: ClassVar[str] = ""


@dataclass(frozen=True)
class MethodEntry:
    """A registered method: its name, parameter model, what it senses and where it runs.

    An ``engine`` method also has its compiled ``unit`` (:class:`MethodUnit`); its
    parameter model's ``to_record(scenario)`` gives the unit's record. ``certify``
    says what ``losavoid certify`` covers for it ("" when nothing).
    """

    name: str
    params: type[MethodParams]
    senses: str
    runs_in: str
    summary: str
    unit: MethodUnit | None = None
    certify: str = ""

    @property
    def senses_label(self) -> str:
        """The table's "senses" text (``LOS angle``, ``LOS angle + size``, ...)."""
        return SENSES[self.senses]


_REGISTRY: dict[str, MethodEntry] = {}
_LOADED = False
_GENERATION = [0]  # bumped by every registration (the schema's union is rebuilt on change)
ENTRY_POINT_GROUP = "losavoid.methods"  # modules of other packages that register methods
METHODS_ENV = "LOSAVOID_METHODS"  # comma-separated modules imported on first use (and by workers)


def register_method(
    name: str,
    *,
    senses: Senses,
    runs_in: RunsIn,
    unit: MethodUnit | None = None,
    certify: str = "",
) -> Callable:
    """Class decorator: register a parameter model as method ``name``.

    The model's ``method`` field must be ``Literal[name]`` with default
    ``name``. An ``engine`` method names its compiled ``unit`` and its model
    has ``to_record(scenario)``. Raises ValueError if the name is taken or the
    declaration is bad. A method registered after ``losavoid.scenario`` was
    imported is still a valid ``avoidance.method`` (the schema looks it up when
    it validates).
    """
    if senses not in SENSES:
        raise ValueError(f"method {name!r}: senses {senses!r} is not one of {sorted(SENSES)}")
    if runs_in not in ("engine", "harness"):
        raise ValueError(f"method {name!r}: runs_in {runs_in!r} is not 'engine' or 'harness'")
    if (runs_in == "engine") != (unit is not None):
        raise ValueError(f"method {name!r}: an engine method needs a unit, a harness one none")

    def decorator(cls: type[MethodParams]) -> type[MethodParams]:
        if name in _REGISTRY:
            raise ValueError(f"method {name!r} is already registered")
        field = cls.model_fields.get("method")
        if field is None or field.default != name:
            raise ValueError(f"method {name!r}: {cls.__name__}.method must default to {name!r}")
        if unit is not None and not callable(getattr(cls, "to_record", None)):
            raise ValueError(f"method {name!r}: {cls.__name__} needs to_record(scenario)")
        cls.senses = senses
        cls.runs_in = runs_in
        doc = (cls.__doc__ or "").strip().splitlines()
        summary = doc[0] if doc else ""
        _REGISTRY[name] = MethodEntry(name, cls, senses, runs_in, summary, unit, certify)
        _GENERATION[0] += 1
        return cls

    return decorator


def unregister_method(name: str) -> None:
    """Remove method ``name`` from the registry (KeyError if it is not registered)."""
    del _REGISTRY[name]
    _GENERATION[0] += 1


def _load_builtins() -> None:
    global _LOADED
    if not _LOADED:
        _LOADED = True
        for module in BUILTIN_MODULES:
            importlib.import_module(module)
        from importlib.metadata import entry_points

        for ep in entry_points(group=ENTRY_POINT_GROUP):
            ep.load()  # the module registers its methods when imported
        for module in os.environ.get(METHODS_ENV, "").split(","):
            if module.strip():
                importlib.import_module(module.strip())


def _order(entry: MethodEntry) -> int:
    module = entry.params.__module__
    return BUILTIN_MODULES.index(module) if module in BUILTIN_MODULES else len(BUILTIN_MODULES)


def method_names() -> list[str]:
    """Registered method names: the built-ins in ``BUILTIN_MODULES`` order, then any others."""
    _load_builtins()
    return [e.name for e in sorted(_REGISTRY.values(), key=_order)]


def get_method(name: str) -> MethodEntry:
    """The entry of method ``name``; UnknownMethodError with a suggestion otherwise."""
    _load_builtins()
    if name in _REGISTRY:
        return _REGISTRY[name]
    close = difflib.get_close_matches(name, list(_REGISTRY), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise UnknownMethodError(f"unknown method {name!r}{hint} (known: {', '.join(method_names())})")


def unit_named(name: str) -> MethodUnit:
    """The compiled unit called ``name`` of a registered method (KeyError if none)."""
    _load_builtins()
    for e in _REGISTRY.values():
        if e.unit is not None and e.unit.name == name:
            return e.unit
    raise KeyError(f"no registered method has the compiled unit {name!r}")


def parse_method_list(text: str) -> list[str]:
    """``"los,orca"`` -> ``["los", "orca"]``, every name checked (UnknownMethodError)."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise UnknownMethodError("no method named (give a comma-separated list)")
    for n in names:
        get_method(n)
    return list(dict.fromkeys(names))


def _default_method(value: Any) -> Any:
    """``avoidance`` without ``method`` is the thesis's law, ``los``."""
    if isinstance(value, dict) and "method" not in value:
        return {"method": DEFAULT_METHOD, **value}
    if isinstance(value, dict) and isinstance(value.get("method"), str):
        get_method(value["method"])  # an unknown name: one line with a suggestion
    return value


def avoidance_union() -> Any:
    """Every registered method's model, tagged by ``method`` (as registered now)."""
    _load_builtins()
    models = tuple(get_method(n).params for n in method_names())
    union = models[0] if len(models) == 1 else Union[models]  # noqa: UP007 (a runtime tuple)
    return Annotated[union, Field(discriminator="method"), BeforeValidator(_default_method)]


_ADAPTER: list = [None, -1]  # the TypeAdapter of avoidance_union() and its registry generation


def validate_avoidance(value: Any, handler: Any) -> MethodParams:
    """``Scenario.avoidance``'s validator: the union of the methods registered *now*.

    A method registered after ``losavoid.scenario`` was imported is valid too; a
    model instance of a registered method passes as it is. Errors carry the
    field path as pydantic's union does (``avoidance.<method>.<field>``).
    """
    _load_builtins()
    entry = _REGISTRY.get(value.method) if isinstance(value, MethodParams) else None
    if entry is not None and entry.params is type(value):
        return value
    if _ADAPTER[1] != _GENERATION[0]:
        from pydantic import TypeAdapter

        _ADAPTER[0], _ADAPTER[1] = TypeAdapter(avoidance_union()), _GENERATION[0]
    if isinstance(value, MethodParams):
        value = value.model_dump()
    return _ADAPTER[0].validate_python(value)


AvoidanceField = Annotated[SerializeAsAny[MethodParams], WrapValidator(validate_avoidance)]


__all__ = [
    "BUILTIN_MODULES",
    "DEFAULT_METHOD",
    "ENTRY_POINT_GROUP",
    "METHODS_ENV",
    "SENSES",
    "AvoidanceField",
    "MethodEntry",
    "MethodParams",
    "MethodUnit",
    "Own",
    "Readings",
    "UnknownMethodError",
    "avoidance_union",
    "get_method",
    "method_names",
    "parse_method_list",
    "register_method",
    "unit_named",
    "validate_avoidance",
]
