"""Parameter values and descriptors for the parameter tool: typing, unknown names, ranges.

No ROS graph here: the functions take the declared type codes and descriptors the node's
parameter services return (``rcl_interfaces`` messages) and plain Python values, so they are
unit-tested without a running node.

* :func:`value_for` turns a command-line word into a value of the parameter's declared type,
  converting where that is lossless (``50`` for a double becomes ``50.0``; ``3.0`` for an
  integer becomes ``3``) and refusing what would lose information (``2.5`` for an integer).
* :func:`unknown_names` names the parameters a node does not have, with close matches.
* :func:`describe` is one ``cnc param list`` line: name, type, range or choices, unit, flags.
"""

from __future__ import annotations

import difflib
import math
from typing import TYPE_CHECKING, Any

import yaml
from rcl_interfaces.msg import ParameterDescriptor, ParameterType

from cnc_common import yaml_io

if TYPE_CHECKING:
    from collections.abc import Iterable, Sequence

__all__ = ["TYPE_NAMES", "ParamValueError", "coerce", "describe", "unknown_names", "value_for"]

TYPE_NAMES = {
    ParameterType.PARAMETER_NOT_SET: "not set",
    ParameterType.PARAMETER_BOOL: "bool",
    ParameterType.PARAMETER_INTEGER: "integer",
    ParameterType.PARAMETER_DOUBLE: "double",
    ParameterType.PARAMETER_STRING: "string",
    ParameterType.PARAMETER_BYTE_ARRAY: "byte array",
    ParameterType.PARAMETER_BOOL_ARRAY: "bool array",
    ParameterType.PARAMETER_INTEGER_ARRAY: "integer array",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "double array",
    ParameterType.PARAMETER_STRING_ARRAY: "string array",
}
_ARRAY_ITEM = {
    ParameterType.PARAMETER_BOOL_ARRAY: ParameterType.PARAMETER_BOOL,
    ParameterType.PARAMETER_INTEGER_ARRAY: ParameterType.PARAMETER_INTEGER,
    ParameterType.PARAMETER_DOUBLE_ARRAY: ParameterType.PARAMETER_DOUBLE,
    ParameterType.PARAMETER_STRING_ARRAY: ParameterType.PARAMETER_STRING,
}
_EXACT_FLOAT_INT = 2**53  # integers up to this magnitude are exact as IEEE doubles


class ParamValueError(ValueError):
    """A value cannot become the declared type without loss; the message names both."""


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _scalar(name: str, value: Any, declared: int) -> Any:
    """Return ``value`` as the scalar type ``declared``, or raise ParamValueError."""
    wanted = TYPE_NAMES.get(declared, str(declared))
    if declared == ParameterType.PARAMETER_DOUBLE and _is_number(value):
        if isinstance(value, int) and abs(value) > _EXACT_FLOAT_INT:
            raise ParamValueError(f"{name}={value} is not exact as a double (|value| > 2^53)")
        return float(value)
    if declared == ParameterType.PARAMETER_INTEGER and _is_number(value):
        if isinstance(value, float) and not (math.isfinite(value) and value.is_integer()):
            raise ParamValueError(f"{name}={value!r} is not a whole number; the parameter is "
                                  "an integer")
        return int(value)
    if declared == ParameterType.PARAMETER_BOOL and isinstance(value, bool):
        return value
    if declared == ParameterType.PARAMETER_STRING and isinstance(value, str):
        return value
    raise ParamValueError(f"{name}={value!r} ({type(value).__name__}) cannot be a {wanted}, "
                          "the parameter's declared type")


def coerce(name: str, value: Any, declared: int) -> Any:
    """Return ``value`` converted to the declared type where that is lossless.

    Args:
        name: Parameter name (for the message).
        value: A Python value (bool, int, float, str or a list of them).
        declared: The declared ``rcl_interfaces/ParameterType`` code; NOT_SET (a dynamically
            typed parameter) leaves the value as it is.

    Raises:
        ParamValueError: the value would lose information or has another kind (a string for a
            number, a scalar for an array); the message names the parameter, the value and
            the declared type.
    """
    if declared == ParameterType.PARAMETER_NOT_SET:
        return value
    item = _ARRAY_ITEM.get(declared)
    if item is None:
        if isinstance(value, list):
            raise ParamValueError(f"{name}={value!r} is a list; the parameter is a "
                                  f"{TYPE_NAMES.get(declared, declared)}")
        return _scalar(name, value, declared)
    if not isinstance(value, list):
        raise ParamValueError(f"{name}={value!r} is not a list; the parameter is a "
                              f"{TYPE_NAMES[declared]}")
    return [_scalar(f"{name}[{i}]", v, item) for i, v in enumerate(value)]


def value_for(name: str, text: str, declared: int) -> Any:
    """Return the command-line word ``text`` as a value of the declared type.

    A string parameter takes the word as it is (``cnc param set /plant model physical``); any
    other type reads the word as YAML (``5``, ``5.0``, ``true``, ``[1, 2]``) and converts it
    with :func:`coerce`.

    Raises:
        ParamValueError: the word is not YAML, or its value cannot become the declared type.
    """
    if declared == ParameterType.PARAMETER_STRING:
        return text
    try:
        value = yaml_io.safe_load(text)
    except yaml.YAMLError as error:
        raise ParamValueError(f"{name}: value {text!r} is not readable ({error})") from error
    if declared == ParameterType.PARAMETER_STRING_ARRAY and isinstance(value, list):
        return [str(v) for v in value]
    if value is None or isinstance(value, dict):
        raise ParamValueError(f"{name}: value {text!r} is not a number, string, bool or list")
    return coerce(name, value, declared)


def unknown_names(target: str, names: Sequence[str], known: Iterable[str]) -> str | None:
    """Return the error naming every name of ``names`` that ``target`` lacks, or None.

    Close matches (``difflib``) are suggested per name, e.g. ``'kpp' (did you mean 'kp'?)``.
    """
    declared = sorted(known)
    have = set(declared)
    missing = [n for n in dict.fromkeys(names) if n not in have]
    if not missing:
        return None
    parts = []
    for name in missing:
        close = difflib.get_close_matches(name, declared, n=2)
        hint = f" (did you mean {' or '.join(repr(c) for c in close)}?)" if close else ""
        parts.append(f"{name!r}{hint}")
    noun = "parameter" if len(missing) == 1 else "parameters"
    return (f"{target} has no {noun} {', '.join(parts)}; see `cnc param list {target}`")


def _range_text(descriptor: ParameterDescriptor) -> str:
    if descriptor.floating_point_range:
        bound = descriptor.floating_point_range[0]
        return f"[{bound.from_value:g}, {bound.to_value:g}]"
    if descriptor.integer_range:
        bound = descriptor.integer_range[0]
        return f"[{bound.from_value}, {bound.to_value}]"
    if descriptor.additional_constraints:
        return str(descriptor.additional_constraints)
    return "-"


def _split_unit(description: str) -> tuple[str, str]:
    """Split ``'Text. [unit]'`` (how the nodes append the unit) into text and unit."""
    text = description.rstrip()
    if text.endswith("]") and " [" in text:
        head, _, unit = text[:-1].rpartition(" [")
        return head, unit
    return text, ""


def describe(name: str, descriptor: ParameterDescriptor) -> str:
    """Return the ``cnc param list`` line of one parameter.

    Columns: name, declared type, range (``[min, max]``, the allowed strings, or ``-``), unit
    (``[V/mm]``, or ``-``), ``ro`` for read-only parameters, and the description.
    """
    text, unit = _split_unit(descriptor.description)
    kind = TYPE_NAMES.get(descriptor.type, str(descriptor.type))
    flag = "ro" if descriptor.read_only else ""
    shown = f"[{unit}]" if unit else "-"
    return (f"{name:<28} {kind:<13} {_range_text(descriptor):<22} {shown:<10} "
            f"{flag:<3}{text}").rstrip()
