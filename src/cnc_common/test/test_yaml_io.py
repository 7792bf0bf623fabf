"""YAML read as ROS reads params files: YAML 1.2 floats, the safe loader's other types."""

from __future__ import annotations

import math

import pytest
import yaml

from cnc_common.yaml_io import safe_load


@pytest.mark.parametrize(("text", "expected"), [
    ("1.0e9", 1.0e9), ("1e-3", 1.0e-3), ("-2.5E+4", -2.5e4), (".5", 0.5), ("1.0e+9", 1.0e9),
    ("7", 7), ("-3", -3), ("0x1F", 31), ("2000.0", 2000.0),
])
def test_numbers_are_numbers_of_the_written_type(text: str, expected: float) -> None:
    value = safe_load(f"v: {text}")["v"]
    assert value == expected
    assert type(value) is type(expected)


def test_strings_infinities_and_nan_stay_what_they_are() -> None:
    data = safe_load('a: "1e3"\nb: 1e3x\nc: -.inf\nd: .nan\ne: true\nf: y\n')
    assert data["a"] == "1e3"
    assert data["b"] == "1e3x"
    assert data["c"] == -math.inf
    assert math.isnan(data["d"])
    # Everything but the float pattern is the safe loader's own reading.
    assert {k: data[k] for k in ("e", "f")} == {k: yaml.safe_load(f"{k}: {v}")[k]
                                                 for k, v in (("e", "true"), ("f", "y"))}


def test_the_plain_safe_loader_is_left_alone() -> None:
    assert yaml.safe_load("v: 1.0e9")["v"] == "1.0e9"  # PyYAML's YAML 1.1 reading
