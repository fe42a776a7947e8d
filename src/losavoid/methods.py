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
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar, Literal, Union

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field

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
    """A registered method: its name, parameter model, what it senses and where it runs."""

    name: str
    params: type[MethodParams]
    senses: str
    runs_in: str
    summary: str

    @property
    def senses_label(self) -> str:
        """The table's "senses" text (``LOS angle``, ``LOS angle + size``, ...)."""
        return SENSES[self.senses]


_REGISTRY: dict[str, MethodEntry] = {}
_LOADED = False


def register_method(name: str, *, senses: Senses, runs_in: RunsIn) -> Callable:
    """Class decorator: register a parameter model as method ``name``.

    The model's ``method`` field must be ``Literal[name]`` with default
    ``name``. Raises ValueError if the name is taken or the declaration is bad.
    """
    if senses not in SENSES:
        raise ValueError(f"method {name!r}: senses {senses!r} is not one of {sorted(SENSES)}")
    if runs_in not in ("engine", "harness"):
        raise ValueError(f"method {name!r}: runs_in {runs_in!r} is not 'engine' or 'harness'")

    def decorator(cls: type[MethodParams]) -> type[MethodParams]:
        if name in _REGISTRY:
            raise ValueError(f"method {name!r} is already registered")
        field = cls.model_fields.get("method")
        if field is None or field.default != name:
            raise ValueError(f"method {name!r}: {cls.__name__}.method must default to {name!r}")
        cls.senses = senses
        cls.runs_in = runs_in
        doc = (cls.__doc__ or "").strip().splitlines()
        _REGISTRY[name] = MethodEntry(name, cls, senses, runs_in, doc[0] if doc else "")
        return cls

    return decorator


def _load_builtins() -> None:
    global _LOADED
    if not _LOADED:
        _LOADED = True
        for module in BUILTIN_MODULES:
            importlib.import_module(module)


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
    """The annotated type of ``Scenario.avoidance``: every method's model, tagged by ``method``."""
    _load_builtins()
    models = tuple(get_method(n).params for n in method_names())
    union = models[0] if len(models) == 1 else Union[models]  # noqa: UP007 (a runtime tuple)
    return Annotated[union, Field(discriminator="method"), BeforeValidator(_default_method)]


__all__ = [
    "BUILTIN_MODULES",
    "DEFAULT_METHOD",
    "SENSES",
    "MethodEntry",
    "MethodParams",
    "UnknownMethodError",
    "avoidance_union",
    "get_method",
    "method_names",
    "parse_method_list",
    "register_method",
]
