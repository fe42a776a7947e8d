"""Input models where ``true``/``false`` are not numbers.

pydantic's lax mode reads a YAML boolean as 1 or 0 where a number is expected, so a
scenario with ``dt: true`` would run with a time step of one second. Models that
inherit :class:`NoBoolNumbers` refuse a boolean (also inside a list or tuple) for any
field whose type does not itself allow ``bool``.
"""

from __future__ import annotations

import functools
import typing

from pydantic import BaseModel, model_validator


@functools.cache
def accepts_bool(annotation: object) -> bool:
    """Does the type ``annotation`` (possibly nested: unions, lists, Annotated) allow bool?"""
    if annotation is bool:
        return True
    if annotation is typing.Any:
        return True
    return any(accepts_bool(a) for a in typing.get_args(annotation) if not isinstance(a, str))


def _has_bool(value: object) -> bool:
    if isinstance(value, bool):
        return True
    if isinstance(value, list | tuple):
        return any(_has_bool(v) for v in value)
    return False


class NoBoolNumbers(BaseModel):
    """Refuses ``true``/``false`` for fields that do not take a boolean."""

    @model_validator(mode="before")
    @classmethod
    def _no_bool_numbers(cls, data: object) -> object:
        if isinstance(data, dict):
            for key, value in data.items():
                field = cls.model_fields.get(key) if isinstance(key, str) else None
                if field is not None and _has_bool(value) and not accepts_bool(field.annotation):
                    raise ValueError(f"{key}: true/false is not a number (got {value!r:.40})")
        return data
