"""Parameters checked before they reach a node: the parameter tool's typing, unknown names and
list lines, the launcher's check of a scenario against the nodes' declaration tables, and the
node runner's refusal of undeclared start-up overrides (one graph test)."""

from __future__ import annotations

import math
import re
import subprocess
from typing import TYPE_CHECKING

import pytest
import yaml
from graph_helpers import ROOT
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

from cnc_axis_control.settings import node_specs
from cnc_common.ros_interface import descriptor_of, undeclared_overrides
from cnc_interpolator.errors import PathError
from cnc_sim_plant.config import plant_specs
from cnc_tools.launching.param_check import check_node_parameters, node_table
from cnc_tools.launching.scenario import (
    MAX_VELOCITY,
    ScenarioError,
    load_scenario,
    node_parameters,
    scenario_from_dict,
)
from cnc_tools.params.values import ParamValueError, coerce, describe, unknown_names, value_for

if TYPE_CHECKING:
    from pathlib import Path

T = ParameterType


# -- the parameter tool: values to the declared type, losslessly -------------------------------

@pytest.mark.parametrize(("text", "declared", "expected"), [
    ("50", T.PARAMETER_DOUBLE, 50.0),
    ("-3", T.PARAMETER_DOUBLE, -3.0),
    ("2.5", T.PARAMETER_DOUBLE, 2.5),
    ("3.0", T.PARAMETER_INTEGER, 3),
    ("7", T.PARAMETER_INTEGER, 7),
    ("true", T.PARAMETER_BOOL, True),
    ("p", T.PARAMETER_STRING, "p"),
    ("1", T.PARAMETER_STRING, "1"),  # a string parameter takes the word as it is
    ("[1, 2.5]", T.PARAMETER_DOUBLE_ARRAY, [1.0, 2.5]),
    ("[x, y]", T.PARAMETER_STRING_ARRAY, ["x", "y"]),
])
def test_value_becomes_the_declared_type(text: str, declared: int, expected: object) -> None:
    value = value_for("kp", text, declared)
    assert value == expected
    assert type(value) is type(expected)
    if isinstance(value, list):
        assert [type(v) for v in value] == [type(v) for v in expected]


@pytest.mark.parametrize(("text", "declared", "message"), [
    ("2.5", T.PARAMETER_INTEGER, r"delay=2.5 is not a whole number; the parameter is an integer"),
    ("abc", T.PARAMETER_DOUBLE, r"delay='abc' \(str\) cannot be a double"),
    ("1", T.PARAMETER_BOOL, r"delay=1 \(int\) cannot be a bool"),
    ("[1, 2]", T.PARAMETER_DOUBLE, r"delay=\[1, 2\] is a list; the parameter is a double"),
    ("5", T.PARAMETER_DOUBLE_ARRAY, r"delay=5 is not a list; the parameter is a double array"),
    ("[1, a]", T.PARAMETER_DOUBLE_ARRAY, r"delay\[1\]='a' \(str\) cannot be a double"),
])
def test_a_lossy_or_foreign_value_is_refused(text: str, declared: int, message: str) -> None:
    with pytest.raises(ParamValueError, match=message):
        value_for("delay", text, declared)


def test_an_integer_beyond_double_precision_is_refused() -> None:
    assert coerce("n", 2**53, T.PARAMETER_DOUBLE) == float(2**53)
    with pytest.raises(ParamValueError, match=r"not exact as a double"):
        coerce("n", 2**53 + 1, T.PARAMETER_DOUBLE)


def test_a_dynamically_typed_parameter_keeps_the_value() -> None:
    assert coerce("x", 5, T.PARAMETER_NOT_SET) == 5


def test_unknown_names_are_named_with_close_matches() -> None:
    known = ["kp", "controller", "min_subscribers", "peer_timeout"]
    assert unknown_names("/axis_x", ["kp"], known) is None
    message = unknown_names("/plant", ["min_subscriber", "nosuch", "kp"], known)
    assert message == ("/plant has no parameters 'min_subscriber' (did you mean "
                       "'min_subscribers'?), 'nosuch'; see `cnc param list /plant`")


def test_list_line_shows_type_range_unit_and_read_only() -> None:
    spec = node_specs()["kp"]
    line = describe("kp", descriptor_of(spec))
    assert line.split()[:4] == ["kp", "double", f"[{spec.minimum:g},", f"{spec.maximum:g}]"]
    assert f" [{spec.unit}] " in line
    assert line.endswith(spec.description)
    ts = next(s for s in plant_specs() if s.name == "ts")
    assert describe("ts", descriptor_of(ts)).split()[4:6] == [f"[{ts.unit}]", "ro"]


def test_list_line_of_integer_ranges_and_choices() -> None:
    ints = ParameterDescriptor(type=T.PARAMETER_INTEGER, description="Delay. [samples]",
                               integer_range=[IntegerRange(from_value=1, to_value=9, step=1)])
    assert describe("d", ints).split()[:4] == ["d", "integer", "[1,", "9]"]
    choice = ParameterDescriptor(type=T.PARAMETER_STRING, description="Law.",
                                 additional_constraints="one of: p, zpetc")
    assert "one of: p, zpetc" in describe("controller", choice)
    floats = ParameterDescriptor(type=T.PARAMETER_DOUBLE, description="No unit here.",
                                 floating_point_range=[FloatingPointRange(from_value=0.0,
                                                                          to_value=1.0)])
    assert describe("f", floats).split()[:5] == ["f", "double", "[0,", "1]", "-"]


# -- the launcher: a scenario against the nodes' own tables, before anything starts -----------

@pytest.mark.parametrize(("scenario", "message"), [
    ({"gains": {"x": 1.0e6}},
     r"^axis_x: kp=1000000.0 V/mm is above the maximum 100.0 V/mm$"),
    ({"machine": {"quantization": -1.0}},
     r"^plant: quantization=-1.0 mm is below the minimum 0.0 mm$"),
    ({"machine": {"noise_std": "big"}}, r"^plant: noise_std='big' must be a number \[mm\]$"),
    ({"axis": {"x": {"controller": "nosuch"}}}, r"^axis_x: controller='nosuch' is not one of "),
    ({"settle_time": -1.0}, r"^contour_monitor: settle_time=-1.0 s is below the minimum"),
])
def test_scenario_values_are_checked_against_the_node_specs(tmp_path: Path, scenario: dict,
                                                            message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        node_parameters(scenario_from_dict(scenario), tmp_path)


def test_the_check_converts_losslessly_to_the_declared_type() -> None:
    table = node_table("plant", {})
    typed = check_node_parameters("plant", {"saturation": 10, "seed": 3.0, "axes": ["x"]}, table)
    assert typed == {"saturation": 10.0, "seed": 3, "axes": ["x"]}
    assert type(typed["saturation"]) is float
    assert type(typed["seed"]) is int
    with pytest.raises(ValueError, match=r"^plant: seed=3.5 must be an integer"):
        check_node_parameters("plant", {"seed": 3.5}, table)


def test_every_node_of_the_default_scenario_passes_with_its_types(tmp_path: Path) -> None:
    params = node_parameters(scenario_from_dict({}), tmp_path)
    for node, values in params.items():
        table = node_table(node, values)
        for name, value in values.items():
            default = table[name].default
            if isinstance(default, list):
                assert isinstance(value, list), (node, name)
            else:
                assert type(value) is type(default), (node, name, value)


def test_an_unknown_node_is_refused() -> None:
    with pytest.raises(ValueError, match=r"no node 'planet' in the graph"):
        node_table("planet", {})


# -- the node runner: undeclared start-up overrides ------------------------------------------

def test_undeclared_overrides_are_named_with_close_matches() -> None:
    declared = ["min_subscribers", "peer_timeout", "use_sim_time"]
    assert undeclared_overrides(["peer_timeout"], declared) is None
    assert undeclared_overrides(["min_subscriber", "zzz"], declared) == (
        "undeclared parameter override(s) 'min_subscriber' (did you mean 'min_subscribers'?), "
        "'zzz': the node declares no such parameter (see its declaration table or "
        "`cnc param list`)")


def test_a_node_refuses_an_undeclared_p_override(tmp_path: Path) -> None:
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({"plant": {"ros__parameters": {"peer_timeout": 3.5}}}))
    plant = ROOT / "install" / "cnc_sim_plant" / "lib" / "cnc_sim_plant" / "plant"
    done = subprocess.run([str(plant), "--ros-args", "-r", "__node:=plant", "--params-file",
                           str(params), "-p", "min_subscriber:=4"], capture_output=True,
                          text=True, timeout=60, check=False)
    assert done.returncode == 2, done.stdout + done.stderr
    assert ("plant: undeclared parameter override(s) 'min_subscriber' (did you mean "
            "'min_subscribers'?)") in done.stderr
    assert "Traceback" not in done.stderr


def test_a_feedrate_beyond_the_axis_speed_limit_is_refused_before_motion(tmp_path: Path) -> None:
    # Written as a user writes it: 1.0e9 (ROS and YAML 1.2 read a number; PyYAML alone a string).
    scenario = tmp_path / "fast.yaml"
    scenario.write_text("name: fast\nprogram:\n  feedrate: 1.0e9\n  acceleration: 1000.0\n"
                        "  segments: [{type: line, start: [0, 0], end: [10, 5]}]\n")
    limit = MAX_VELOCITY[0]
    speed = 1.0e9 / 60.0 * 10.0 / math.hypot(10.0, 5.0)  # the X share of the path feed
    with pytest.raises(PathError, match="^" + re.escape(
            f"segment 0 (line): feedrate 1e+09 mm/min drives axis x at {speed:g} mm/s, "
            f"above its speed limit {limit:g} mm/s")):
        load_scenario(scenario)
