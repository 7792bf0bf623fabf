"""Scenario files: what the main job runs, and the params file it generates for the graph.

A scenario is a YAML mapping (every key optional; unknown keys are errors)::

    name: test_part                 # names the results folder
    execution: isolated             # isolated (one process per node) | composed (one process)
    mode: lockstep                  # lockstep | realtime
    program: contours/test_part.yaml  # program file (relative to the scenario file, then
                                    # config/): YAML/JSON, or G-code (.ngc, .nc, .gcode,
                                    # .tap: blended and planned by the look-ahead planner),
                                    # or an inline program mapping
    reference: ramp.npz             # or a raw reference (.npz: position, velocity, acceleration
                                    # of shape (N, 2)), for experiments; commands are recorded
    controller: p                   # law of every axis node
    loop_gain: 100.0                # 1/s: matched gains Kp = loop_gain / Kv per axis ...
    gains: {x: 3.9, y: 4.3}         # ... unless Kp (V/mm) is given per axis
    machine: {quantization: 0.0}    # overrides of plant parameters (config/machine.yaml)
    axis: {x: {}, y: {}}            # overrides of axis-node parameters (config/controllers.yaml)
    settle_time: 0.2                # s into a cruise phase before samples count as steady
    record: false                   # record /cnc/program and /cnc/joint_states into
                                    # <run dir>/bag and write <run dir>/report at the end
    hal:                            # run on a LinuxCNC HAL machine (plant backend hal, mode
      machine: hal/sim_machine.hal  # realtime): the launcher loads `machine` with halcmd -f
      nets: hal/plant_nets.hal      # and clears HAL after; the plant loads `nets` (files
                                    # relative to the scenario file, then config/). Without
                                    # `machine` the HAL session is yours (already loaded).
    network:                        # where DDS may go (cnc_common.dds_profile; default: the
      mode: lan                     # environment's CNC_NETWORK..., else localhost): lan =
      interfaces: [eth1]            # UDP on these interfaces, SUBNET discovery, optional
      peers: [192.168.7.2]          # unicast peers, ROS_DOMAIN_ID; docs/deployment.md
      domain_id: 7
    realtime:                       # real-time measures of the node processes, applied at
      fifo_priority: 80             # start-up (cnc_common.realtime): SCHED_FIFO priority (or
      cpus: {plant: [1]}            # {node: priority}), CPU affinity by node, gc: default |
      gc: freeze                    # freeze | off, mlockall; each logs applied or refused.
      mlockall: true                # `cnc rt-check` measures them against cyclictest

The graph's parameters start from config/machine.yaml and config/controllers.yaml, get the
scenario's overrides, and are written to one params file that every node loads.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from cnc_axis_control.gains import matched_gains
from cnc_axis_control.model import AxisModel
from cnc_axis_control.registry import law_names
from cnc_axis_control.settings import node_specs
from cnc_common import yaml_io
from cnc_common.dds_profile import NetworkSetting, network_from_environment, network_from_mapping
from cnc_common.errors import ConfigError
from cnc_common.realtime import RealtimeOptions, options_from_mapping
from cnc_interpolator.gcode import GcodeError, is_gcode_path, load_gcode
from cnc_interpolator.interpolator_node import SPECS as INTERPOLATOR_SPECS
from cnc_interpolator.limits import check_axis_speeds
from cnc_interpolator.program_format import program_from_dict, program_to_dict, validate_program
from cnc_interpolator.program_io import load_program
from cnc_tools.launching.launcher import EXECUTIONS, Graph, NodeLaunch
from cnc_tools.launching.param_check import (
    ParameterCheckError,
    check_graph_parameters,
    plant_table,
)
from cnc_tools.launching.workspace import ROOT

__all__ = ["CONFIG", "Scenario", "ScenarioError", "build_graph", "checked_parameters",
           "load_scenario"]

CONFIG = ROOT / "config"
DEFAULT_PROGRAM = "contours/test_part.yaml"


def _interpolator_max_velocity() -> list[float]:
    """The interpolator's declared axis speed limits (mm/s, X and Y)."""
    default = next(s.default for s in INTERPOLATOR_SPECS if s.name == "max_velocity")
    if not isinstance(default, list):
        raise TypeError(f"interpolator max_velocity default {default!r} is not a list")
    return [float(v) for v in default]


#: The interpolator's axis speed limits (mm/s): a program beyond them is refused before start.
MAX_VELOCITY = _interpolator_max_velocity()
_KEYS = ("name", "execution", "mode", "program", "reference", "controller", "loop_gain", "gains",
         "machine", "axis", "settle_time", "record", "hal", "network", "realtime")


class ScenarioError(ValueError):
    """A scenario file is malformed; the message names the key, the value and what is allowed."""


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see the module docstring for the meaning of each field)."""

    name: str = "test_part"
    execution: str = "isolated"
    mode: str = "lockstep"
    program: Mapping[str, Any] = field(default_factory=dict)
    program_gcode: str = ""
    controller: str = "p"
    loop_gain: float = 100.0
    gains: Mapping[str, float] = field(default_factory=dict)
    machine: Mapping[str, Any] = field(default_factory=dict)
    axis: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    settle_time: float = 0.2
    reference: str = ""
    record: bool = False
    hal: bool = False
    hal_machine: str = ""
    hal_nets: str = ""
    network: NetworkSetting = field(default_factory=NetworkSetting)
    realtime: RealtimeOptions = field(default_factory=RealtimeOptions)


def read_yaml(path: Path) -> Any:
    """Return the YAML document in ``path``.

    Raises:
        ScenarioError: the file is missing or not YAML.
    """
    try:
        return yaml_io.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ScenarioError(f"{path}: {error}") from error


def _program_dict(value: Any, base: Path) -> dict[str, Any]:
    if isinstance(value, Mapping):
        program = program_from_dict(value)
        validate_program(program)
        check_axis_speeds(program, MAX_VELOCITY)
        return program_to_dict(program)
    if not isinstance(value, str):
        raise ScenarioError(f"program must be a file name or a mapping, got {value!r}")
    for candidate in (base / value, CONFIG / value):
        if candidate.is_file():
            program = load_program(candidate)
            check_axis_speeds(program, MAX_VELOCITY)
            return program_to_dict(program)
    raise ScenarioError(f"program file {value!r} not found next to the scenario nor in {CONFIG}")


def _gcode_program(value: Any, base: Path) -> str:
    """Return the absolute path of a G-code program file, read once to refuse a bad one."""
    if not isinstance(value, str) or not is_gcode_path(value):
        return ""
    for candidate in (base / value, CONFIG / value):
        if candidate.is_file():
            try:
                load_gcode(candidate)
            except GcodeError as error:
                raise ScenarioError(str(error)) from error
            return str(candidate.resolve())
    raise ScenarioError(f"program file {value!r} not found next to the scenario nor in {CONFIG}")


def _reference_path(value: Any, base: Path) -> str:
    if value is None:
        return ""
    path = Path(str(value))
    path = path if path.is_absolute() else base / path
    if not path.is_file():
        raise ScenarioError(f"reference file {value!r} not found (looked at {path})")
    return str(path.resolve())


def _config_file(key: str, value: Any, base: Path) -> str:
    """Resolve a file named in the scenario: next to the scenario first, then in config/."""
    if not isinstance(value, str) or not value:
        raise ScenarioError(f"{key}={value!r} must be a file name")
    for candidate in (base / value, CONFIG / value):
        if candidate.is_file():
            return str(candidate.resolve())
    raise ScenarioError(f"{key}: file {value!r} not found next to the scenario nor in {CONFIG}")


def _hal_files(value: Any, base: Path) -> tuple[str, str] | None:
    """Return the (machine, nets) files of the ``hal`` key; None when it is absent."""
    if value is None:
        return None
    if not isinstance(value, Mapping) or set(value) - {"machine", "nets"}:
        raise ScenarioError(f"hal={value!r} must be a mapping with keys machine and/or nets")
    files = [_config_file(f"hal.{key}", value[key], base) if key in value else ""
             for key in ("machine", "nets")]
    return files[0], files[1]


def _check_choice(key: str, value: Any, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ScenarioError(f"{key}={value!r} is not one of {', '.join(allowed)}")
    return str(value)


def _positive(key: str, value: Any) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not math.isfinite(number) or number <= 0.0:
        raise ScenarioError(f"{key}={value!r} must be a positive number")
    return number


def _boolean(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ScenarioError(f"{key}={value!r} must be true or false")
    return value


def _network(value: Any) -> NetworkSetting:
    """The scenario's ``network`` mapping, else the environment's setting (CNC_NETWORK...)."""
    try:
        if value is None:
            return network_from_environment(os.environ)
        if not isinstance(value, Mapping):
            raise ScenarioError(f"network={value!r} must be a mapping (mode, interfaces, ...)")
        return network_from_mapping(value)
    except ConfigError as error:
        raise ScenarioError(str(error)) from error


def _realtime(value: Any) -> RealtimeOptions:
    try:
        return options_from_mapping(value)
    except ConfigError as error:
        raise ScenarioError(str(error)) from error


def scenario_from_dict(data: Mapping[str, Any], *, base: Path = CONFIG) -> Scenario:
    """Validate a scenario mapping; relative program files resolve against ``base``.

    Raises:
        ScenarioError: an unknown key or an invalid value (the message names it).
    """
    unknown = sorted(set(data) - set(_KEYS))
    if unknown:
        raise ScenarioError(f"unknown scenario keys {unknown}; allowed: {', '.join(_KEYS)}")
    gains = {str(a): _positive(f"gains.{a}", v) for a, v in dict(data.get("gains") or {}).items()}
    hal = _hal_files(data.get("hal"), base)
    mode = _check_choice("mode", data.get("mode", "lockstep" if hal is None else "realtime"),
                         ("lockstep", "realtime"))
    if hal is not None and mode != "realtime":
        raise ScenarioError(f"mode={mode!r}: a HAL machine runs on the wall clock; use realtime")
    hal_machine, hal_nets = hal or ("", "")
    gcode = _gcode_program(data.get("program"), base)
    return Scenario(
        name=str(data.get("name", "test_part")),
        execution=_check_choice("execution", data.get("execution", "isolated"), EXECUTIONS),
        mode=mode,
        hal=hal is not None,
        hal_machine=hal_machine,
        hal_nets=hal_nets,
        # A raw reference without a program has no geometry (an experiment): no program then.
        program=({} if ("reference" in data and "program" not in data) or gcode
                 else _program_dict(data.get("program", DEFAULT_PROGRAM), base)),
        program_gcode=gcode,
        controller=_check_choice("controller", data.get("controller", "p"), law_names()),
        loop_gain=_positive("loop_gain", data.get("loop_gain", 100.0)),
        gains=gains,
        machine=dict(data.get("machine") or {}),
        axis={str(a): dict(v or {}) for a, v in dict(data.get("axis") or {}).items()},
        settle_time=float(data.get("settle_time", 0.2)),
        reference=_reference_path(data.get("reference"), base),
        record=_boolean("record", data.get("record", False)),
        network=_network(data.get("network")),
        realtime=_realtime(data.get("realtime")),
    )


def load_scenario(path: Path | None, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Read the scenario in ``path`` (None: the default scenario, the standard test part).

    ``overrides`` (scenario keys, e.g. from the command line) replace the file's values before
    the scenario is validated, so they are checked like the file's own.

    Raises:
        ScenarioError: the file or an override is malformed (the message names it).
    """
    if path is not None and is_gcode_path(path):  # `cnc run part.ngc`: default machine, laws
        data: Any = {"name": path.stem, "program": path.name}
    else:
        data = {} if path is None else read_yaml(path)
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{path}: a scenario must be a mapping, got {type(data).__name__}")
    merged = {**data, **dict(overrides or {})}
    return scenario_from_dict(merged, base=CONFIG if path is None else path.parent)


def _ros_parameters(path: Path, node: str) -> dict[str, Any]:
    data = read_yaml(path)
    try:
        return dict(data[node]["ros__parameters"])
    except (KeyError, TypeError) as error:
        raise ScenarioError(f"{path}: no '{node}: ros__parameters' section") from error


def config_parameters(path: Path, node: str) -> dict[str, Any]:
    """Return ``node``'s parameters in the params file ``path``, nested keys joined by dots.

    Raises:
        ScenarioError: the file has no ``<node>: ros__parameters`` section.
    """
    return _flatten(_ros_parameters(path, node))


def _flatten(params: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(_flatten(value, f"{name}."))
        else:
            flat[name] = value
    return flat


def plant_parameter_names(axes: list[str], model: str, backend: str = "sim") -> set[str]:
    """Return every parameter name the plant declares for ``axes``, ``model`` and ``backend``."""
    return set(plant_table(axes, model, backend))


def _check_known(node: str, params: Mapping[str, Any], known: set[str]) -> None:
    """Refuse parameters a node does not declare (ROS would ignore them silently).

    Raises:
        ScenarioError: names the unknown parameters.
    """
    unknown = sorted(set(params) - known)
    if unknown:
        raise ScenarioError(f"{node}: unknown parameters {unknown}; see `cnc param list /{node}` "
                            "or the node's declaration table")


def node_parameters(scenario: Scenario, run_dir: Path) -> dict[str, dict[str, Any]]:
    """Return every node's parameters for ``scenario`` (flat dotted names), by node name."""
    plant = config_parameters(CONFIG / "machine.yaml", "plant") | dict(scenario.machine)
    plant["mode"] = scenario.mode
    if scenario.hal:
        plant["backend"] = "hal"
        plant.setdefault("hal.nets_file", scenario.hal_nets)
    axes = [str(a) for a in plant["axes"]]
    controllers = CONFIG / "controllers.yaml"
    axis_params = {a: config_parameters(controllers, f"axis_{a}") | dict(
        scenario.axis.get(a, {})) for a in axes}
    _check_known("plant", plant, plant_parameter_names(axes, str(plant.get("model", "")),
                                                       str(plant.get("backend", "sim"))))
    for axis, params in axis_params.items():
        _check_known(f"axis_{axis}", params, set(node_specs()))
    models = {a: AxisModel.from_parameters(p, float(plant["ts"]))
              for a, p in axis_params.items()}
    gains = matched_gains(models, loop_gain=scenario.loop_gain) | dict(scenario.gains)
    for axis, params in axis_params.items():
        params |= {"axis": axis, "ts": plant["ts"], "controller": scenario.controller,
                   "kp": gains[axis]}
        params |= dict(scenario.axis.get(axis, {}))  # explicit axis settings win
        params["mode"] = scenario.mode  # the plant's: the laws' real-time check follows it
    # The axes, the interpolator, the monitor and (when recording) the recorder.
    plant["min_subscribers"] = len(axes) + 2 + int(scenario.record)
    interpolator: dict[str, Any] = {"axes": axes, "ts": plant["ts"]}
    if scenario.program:
        program_file = run_dir / "program.yaml"
        program_file.write_text(yaml.safe_dump(dict(scenario.program), sort_keys=False))
        interpolator["program_file"] = str(program_file)
    if scenario.program_gcode:
        interpolator["program_file"] = scenario.program_gcode
    if scenario.reference:
        interpolator["reference_file"] = scenario.reference
    _check_realtime_nodes(scenario.realtime, ["plant", *(f"axis_{a}" for a in axes),
                                              "interpolator", "contour_monitor"])
    return checked_parameters({
        "plant": plant,
        **{f"axis_{a}": p for a, p in axis_params.items()},
        "interpolator": interpolator,
        "contour_monitor": {"results_file": str(run_dir / "results.json"),
                            "trace_file": str(run_dir / "trace.npz"), "scenario": scenario.name,
                            "settle_time": scenario.settle_time,
                            "record_commands": bool(scenario.reference and
                                                    not scenario.program)},
    })


def _check_realtime_nodes(options: RealtimeOptions, nodes: list[str]) -> None:
    """Refuse realtime settings for nodes the graph does not have (a typo would do nothing).

    Raises:
        ScenarioError: names the unknown nodes and the graph's nodes.
    """
    unknown = sorted((set(options.cpus) | set(options.fifo_priority)) - set(nodes))
    if unknown:
        raise ScenarioError(f"realtime: {', '.join(unknown)} is not a node of this graph; its "
                            f"nodes are {', '.join(nodes)}")


def checked_parameters(params: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Check every node's parameters against its declaration table; return them typed.

    Runs before any process starts, so a value out of range (``gains: {x: 1.0e6}``,
    ``machine: {quantization: -1.0}``) is one line naming node, quantity, value and limit.

    Raises:
        ScenarioError: a parameter is unknown, of the wrong type or out of range.
    """
    try:
        return check_graph_parameters(params)
    except ParameterCheckError as error:
        raise ScenarioError(str(error)) from error


class QuotingDumper(yaml.SafeDumper):  # type: ignore[misc]
    """Quotes every string: ROS's params parser reads a bare ``y`` as a boolean."""


QuotingDumper.add_representer(
    str, lambda dumper, value: dumper.represent_scalar("tag:yaml.org,2002:str", value, style='"')
)


def write_params_file(params: Mapping[str, Mapping[str, Any]], path: Path) -> Path:
    """Write ``params`` as one ROS params file (``<node>: ros__parameters: ...``)."""
    doc = {node: {"ros__parameters": dict(values)} for node, values in params.items()}
    path.write_text(yaml.dump(doc, Dumper=QuotingDumper, sort_keys=False))
    return path


_NODES = {
    "plant": ("cnc_sim_plant", "plant", "cnc_sim_plant.plant_node:PlantNode"),
    "axis": ("cnc_axis_control", "axis_controller", "cnc_axis_control.axis_node:AxisNode"),
    "interpolator": ("cnc_interpolator", "interpolator",
                     "cnc_interpolator.interpolator_node:InterpolatorNode"),
    "contour_monitor": ("cnc_interpolator", "contour_monitor",
                        "cnc_interpolator.monitor_node:MonitorNode"),
    "identification": ("cnc_identification", "identification",
                       "cnc_identification.identification_node:IdentificationNode"),
}


def build_graph(params: Mapping[str, Mapping[str, Any]], params_file: Path) -> Graph:
    """Return the graph of every node in ``params``, each loading ``params_file``."""
    nodes = []
    for name in params:
        package, exe, factory = _NODES["axis" if name.startswith("axis_") else name]
        nodes.append(NodeLaunch(name, package, exe, factory, (params_file,)))
    return Graph(tuple(nodes))
