"""Typed, frozen settings whose fields are the one declaration of each parameter.

A settings class is a frozen dataclass; each field is declared with :func:`setting` (type from
the annotation, default, description, unit, range, choices) or is a nested settings class,
``field(default_factory=Group, metadata=GROUP)``, whose parameters carry the field's name as a
dotted prefix (``tseec.gain`` is the field ``gain`` of the group ``tseec``; with
``metadata=INLINE`` they keep their own names). From that one declaration

* :func:`specs_of` derives the :class:`~cnc_common.interface.ParamSpec` table that the node
  declares (the idea of generate_parameter_library, with the dataclass as the table), and
* :func:`settings_from_values` turns the node's parameter values into the typed record, so a
  law reads ``settings.kp`` (a float) rather than a value out of a ``dict[str, object]``.

A settings field may be bool, int, float, str or tuple[float, ...] (declared to ROS as a list
of doubles).
"""

from __future__ import annotations

import dataclasses
import numbers
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar, cast

from cnc_common.errors import ConfigError
from cnc_common.interface import ParamSpec

__all__ = [
    "GROUP",
    "INLINE",
    "declaration_problems",
    "replace_values",
    "setting",
    "settings_from_values",
    "specs_of",
    "values_of",
]

T = TypeVar("T")

_DECLARATION = "cnc.setting"
_GROUP = "cnc.group"
_SCALARS: dict[object, type] = {bool: bool, int: int, float: float, str: str}
_FLOATS = tuple[float, ...]
_Default = bool | int | float | str | list[float]

GROUP: Mapping[str, object] = {_GROUP: True}
"""Field metadata of a nested settings group whose parameters are named ``<field>.<name>``."""
INLINE: Mapping[str, object] = {_GROUP: False}
"""Field metadata of a nested settings table included under its own parameter names."""


@dataclass(frozen=True)
class _Declaration:
    """Everything of a ParamSpec but its name and default (those are the field's)."""

    description: str
    unit: str
    minimum: float | None
    maximum: float | None
    read_only: bool
    choices: tuple[str, ...]


def setting(default: T, description: str, unit: str = "", minimum: float | None = None,
            maximum: float | None = None, *, read_only: bool = False,
            choices: tuple[str, ...] = ()) -> T:
    """Declare a parameter field of a settings dataclass (the arguments of a ParamSpec).

    Args:
        default: Default value; its type must be the field's annotation.
        description: A full sentence that says what the parameter does.
        unit: Physical unit, or ``""`` for dimensionless values.
        minimum: Lower bound for numbers (inclusive), or None.
        maximum: Upper bound for numbers (inclusive), or None.
        read_only: True when it may only be set at start-up.
        choices: Allowed values for strings, if restricted.
    """
    declaration = _Declaration(description, unit, minimum, maximum, read_only, choices)
    return field(default=default, metadata={_DECLARATION: declaration})


def _fields(cls: type) -> list[tuple[dataclasses.Field[Any], object]]:
    """Return (field, resolved annotation) of the settings class ``cls``."""
    hints = typing.get_type_hints(cls)
    return [(item, hints[item.name]) for item in dataclasses.fields(cls)]


def _nested(item: dataclasses.Field[Any], prefix: str) -> str | None:
    """Return the name prefix of a group field's parameters, or None for a parameter field."""
    if _GROUP not in item.metadata:
        return None
    return f"{prefix}{item.name}." if item.metadata[_GROUP] else prefix


def _declaration(cls: type, item: dataclasses.Field[Any]) -> _Declaration:
    """Return the declaration of a parameter field, or raise for a plain field."""
    declaration = item.metadata.get(_DECLARATION)
    if not isinstance(declaration, _Declaration):
        raise ConfigError(f"{cls.__name__}.{item.name} is declared without setting() or GROUP")
    return declaration


def specs_of(cls: type, prefix: str = "") -> list[ParamSpec]:
    """Return the ParamSpec of every parameter of the settings class ``cls``, in field order."""
    specs: list[ParamSpec] = []
    for item, annotation in _fields(cls):
        inner = _nested(item, prefix)
        if inner is not None:
            specs.extend(specs_of(cast("type", annotation), inner))
            continue
        d = _declaration(cls, item)
        specs.append(ParamSpec(f"{prefix}{item.name}", _spec_default(cls, item), d.description,
                               d.unit, d.minimum, d.maximum, d.read_only, d.choices))
    return specs


def _is_number(value: object) -> bool:
    """True for a real number that is not a bool (numpy scalars included)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _spec_default(cls: type, item: dataclasses.Field[Any]) -> _Default:
    """Return a parameter field's default as a ParamSpec default (a tuple becomes a list).

    Raises:
        ConfigError: the default is of no parameter type.
    """
    value = item.default
    if isinstance(value, tuple):
        return [float(x) for x in value]
    if isinstance(value, bool | int | float | str):
        return value
    raise ConfigError(f"{cls.__name__}.{item.name} has no parameter default: {value!r}")


def declaration_problems(cls: type, prefix: str = "") -> list[str]:
    """Return where a field's annotation and its declared parameter disagree (empty: none).

    The default must have the annotated type (an int default of a float field would declare an
    integer ROS parameter), a field must be declared with :func:`setting` or be a group, and
    choices belong to str fields whose default is one of them.
    """
    problems: list[str] = []
    for item, annotation in _fields(cls):
        name = f"{prefix}{item.name}"
        inner = _nested(item, prefix)
        if inner is not None:
            if not dataclasses.is_dataclass(annotation):
                problems.append(f"{name}: a group must be a settings dataclass")
            else:
                problems.extend(declaration_problems(cast("type", annotation), inner))
            continue
        declaration = item.metadata.get(_DECLARATION)
        if not isinstance(declaration, _Declaration):
            problems.append(f"{name}: declared without setting()")
            continue
        default = item.default
        if annotation == _FLOATS:
            fits = isinstance(default, tuple) and all(_is_number(x) for x in default)
        else:
            fits = type(default) is annotation
        if not fits:
            problems.append(f"{name}: default {default!r} is not of type {_type_name(annotation)}")
        if declaration.choices and (annotation is not str or default not in declaration.choices):
            problems.append(f"{name}: choices need a str field whose default is one of them")
    return problems


def _converted(name: str, annotation: object, value: object) -> object:
    """Return parameter ``name``'s ``value`` as the field type ``annotation``.

    Raises:
        ConfigError: the value does not have that type (an int field takes whole numbers).
    """
    kind = _SCALARS.get(annotation)
    if kind in {str, bool} and isinstance(value, cast("type", kind)):
        return value
    if kind is float and isinstance(value, numbers.Real) and _is_number(value):
        return float(value)
    if kind is int and isinstance(value, numbers.Real) and _is_number(value) \
            and float(value).is_integer():
        return int(float(value))
    if annotation == _FLOATS and isinstance(value, Iterable) and not isinstance(value, str):
        items = list(value)
        if all(_is_number(x) for x in items):
            return tuple(float(cast("float", x)) for x in items)
    raise ConfigError(f"parameter {name}={value!r} is not of type {_type_name(annotation)}")


def _type_name(annotation: object) -> str:
    """Return a readable name of a field type (``float``, ``tuple[float, ...]``)."""
    return annotation.__name__ if isinstance(annotation, type) else str(annotation)


def settings_from_values(cls: type[T], values: Mapping[str, object], prefix: str = "") -> T:
    """Return the settings ``cls`` read from parameter values by name (other names are ignored).

    Raises:
        ConfigError: a parameter of ``cls`` is missing or of the wrong type.
    """
    kwargs: dict[str, object] = {}
    for item, annotation in _fields(cls):
        inner = _nested(item, prefix)
        if inner is not None:
            kwargs[item.name] = settings_from_values(cast("type", annotation), values, inner)
            continue
        name = f"{prefix}{item.name}"
        if name not in values:
            raise ConfigError(f"parameter {name} of {cls.__name__} is missing")
        kwargs[item.name] = _converted(name, annotation, values[name])
    return cls(**kwargs)


def values_of(settings: object, prefix: str = "") -> dict[str, object]:
    """Return the parameter values of a settings record by name (lists as tuples)."""
    values: dict[str, object] = {}
    for item, _ in _fields(type(settings)):
        value = getattr(settings, item.name)
        inner = _nested(item, prefix)
        if inner is None:
            values[f"{prefix}{item.name}"] = value
        else:
            values.update(values_of(value, inner))
    return values


def replace_values(settings: T, overrides: Mapping[str, object]) -> T:
    """Return ``settings`` with the parameters named in ``overrides`` replaced.

    Raises:
        ConfigError: an override names no parameter of the settings, or has the wrong type.
    """
    values = values_of(settings)
    unknown = sorted(set(overrides) - set(values))
    if unknown:
        raise ConfigError(f"unknown parameters {', '.join(unknown)} of "
                          f"{type(settings).__name__}")
    return settings_from_values(type(settings), {**values, **overrides})
