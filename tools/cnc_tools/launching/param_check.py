"""The graph's parameters checked against the nodes' own declaration tables, before any start.

Every node declares its parameters as :class:`~cnc_common.interface.ParamSpec` tables (type,
range, unit, choices). The launcher checks a params mapping (``{node: {name: value}}``, flat
dotted names) against those tables so a malformed scenario ends in one line naming the node,
the quantity, the value and the limit, instead of a node's traceback after start-up. Values are
converted to the declared type where that is lossless (``1`` for a double is written as
``1.0``: ROS types parameters strictly).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from cnc_axis_control.settings import node_specs as axis_node_specs
from cnc_common.interface import ParamSpec, check_in_range, merge_specs
from cnc_identification.config import SPECS as IDENTIFICATION_SPECS
from cnc_interpolator.interpolator_node import SPECS as INTERPOLATOR_SPECS
from cnc_interpolator.monitor_node import SPECS as MONITOR_SPECS
from cnc_sim_plant.config import axis_specs, backend_specs, plant_specs

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

__all__ = ["ParameterCheckError", "check_graph_parameters", "check_node_parameters",
           "node_table", "plant_table"]


class ParameterCheckError(ValueError):
    """A node parameter is unknown, of the wrong type or out of range (one line, names it)."""


def plant_table(axes: Sequence[str], model: str, backend: str = "sim") -> dict[str, ParamSpec]:
    """Return the plant's declaration table for ``axes``, ``model`` and ``backend``."""
    groups = [plant_specs(), backend_specs(backend), *(axis_specs(a, model) for a in axes)]
    return merge_specs(groups)


def node_table(node: str, params: Mapping[str, Any]) -> dict[str, ParamSpec]:
    """Return the declaration table of the node called ``node`` (as the scenario names it).

    ``params`` are the node's own values: the plant's table depends on its axes, model and
    backend.

    Raises:
        ParameterCheckError: no node of the graph has that name.
    """
    if node == "plant":
        return plant_table([str(a) for a in params.get("axes", ["x", "y"])],
                           str(params.get("model", "identified")),
                           str(params.get("backend", "sim")))
    if node.startswith("axis_"):
        return axis_node_specs()
    tables = {"interpolator": INTERPOLATOR_SPECS, "contour_monitor": MONITOR_SPECS,
              "identification": IDENTIFICATION_SPECS}
    if node not in tables:
        raise ParameterCheckError(f"no node {node!r} in the graph")
    return {spec.name: spec for spec in tables[node]}


def _kind(spec: ParamSpec) -> str:
    default = spec.default
    if isinstance(default, list):
        return "string list" if default and isinstance(default[0], str) else "number list"
    return {bool: "bool", int: "integer", float: "number", str: "string"}[type(default)]


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _typed(spec: ParamSpec, value: Any) -> Any:
    """Return ``value`` as the spec's type where lossless, or None when it is of another kind."""
    kind = _kind(spec)
    if kind == "number" and _is_number(value):
        return float(value)
    if kind == "integer" and _is_number(value) and float(value).is_integer():
        return int(value)
    if kind == "number list" and isinstance(value, list | tuple) and all(map(_is_number, value)):
        return [float(v) for v in value]
    if kind == "string list" and isinstance(value, list | tuple) and all(
            isinstance(v, str) for v in value):
        return list(value)
    if (kind == "bool" and isinstance(value, bool)) or (kind == "string" and isinstance(value,
                                                                                     str)):
        return value
    return None


def check_node_parameters(node: str, params: Mapping[str, Any],
                          table: Mapping[str, ParamSpec]) -> dict[str, Any]:
    """Check ``node``'s ``params`` against its declaration ``table``; return them typed.

    Raises:
        ParameterCheckError: the first unknown names (all of them), or the first value of the
            wrong type or outside its range or choices, e.g. ``plant: quantization=-1.0 mm is
            below the minimum 0.0 mm``.
    """
    unknown = sorted(set(params) - set(table))
    if unknown:
        raise ParameterCheckError(f"{node}: unknown parameters {unknown}; see `cnc param list "
                                  f"/{node}` or the node's declaration table")
    typed: dict[str, Any] = {}
    for name, value in params.items():
        spec = table[name]
        converted = _typed(spec, value)
        if converted is None:
            unit = f" [{spec.unit}]" if spec.unit else ""
            kind = _kind(spec)
            article = "an" if kind[0] in "aeiou" else "a"
            raise ParameterCheckError(f"{node}: {name}={value!r} must be {article} {kind}{unit}")
        reason = check_in_range(spec, converted)
        if reason is not None:
            raise ParameterCheckError(f"{node}: {reason}")
        typed[name] = converted
    return typed


def check_graph_parameters(params: Mapping[str, Mapping[str, Any]]
                           ) -> dict[str, dict[str, Any]]:
    """Check every node's parameters (see :func:`check_node_parameters`); return them typed.

    Raises:
        ParameterCheckError: names the node, the parameter, the value and the limit.
    """
    return {node: check_node_parameters(node, values, node_table(node, values))
            for node, values in params.items()}
