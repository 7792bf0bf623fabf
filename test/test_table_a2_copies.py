"""The data files that must spell Table A.2 out agree with its one copy, cnc_common.table_a2.

ROS params files and HAL files cannot import Python, so config/controllers.yaml,
config/machine.yaml and config/hal/sim_machine.hal write the numbers out; this test keeps
those copies equal to ``cnc_common.table_a2`` (every Python module imports that instead).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY, TABLE_A2_TS
from cnc_common.transfer_function import TransferFunction

pytestmark = pytest.mark.ros_free

CONFIG = Path(__file__).resolve().parents[1] / "config"


def _nested(document: dict[str, object], *keys: str) -> dict[str, object]:
    node: object = document
    for key in keys:
        assert isinstance(node, dict), keys
        node = node[key]
    assert isinstance(node, dict), keys
    return node


@pytest.mark.parametrize("axis", sorted(TABLE_A2))
def test_the_controllers_params_file_carries_table_a2(axis: str) -> None:
    document = yaml.safe_load((CONFIG / "controllers.yaml").read_text())
    model = _nested(document, f"axis_{axis}", "ros__parameters", "model")
    # Decimal text parses to the same double, so the comparison is exact.
    assert tuple(model["b"]) == TABLE_A2[axis]["b"]  # type: ignore[arg-type]
    assert tuple(model["a"]) == TABLE_A2[axis]["a"]  # type: ignore[arg-type]
    assert model["delay"] == TABLE_A2_DELAY


@pytest.mark.parametrize("axis", sorted(TABLE_A2))
def test_the_machine_params_file_carries_table_a2(axis: str) -> None:
    document = yaml.safe_load((CONFIG / "machine.yaml").read_text())
    params = _nested(document, "plant", "ros__parameters")
    assert params["ts"] == TABLE_A2_TS
    model = _nested(params, axis)
    assert tuple(model["b"]) == TABLE_A2[axis]["b"]  # type: ignore[arg-type]
    assert tuple(model["a"]) == TABLE_A2[axis]["a"]  # type: ignore[arg-type]
    assert model["delay"] == TABLE_A2_DELAY


@pytest.mark.parametrize("axis", sorted(TABLE_A2))
def test_the_hal_machine_biquad_is_table_a2_without_its_integrator(axis: str) -> None:
    text = (CONFIG / "hal" / "sim_machine.hal").read_text()
    setp = dict(re.findall(rf"^setp {axis}-dyn\.(\w+) (\S+)$", text, flags=re.MULTILINE))
    model = TransferFunction(TABLE_A2[axis]["b"], TABLE_A2[axis]["a"], TABLE_A2_DELAY,
                             TABLE_A2_TS)
    # The biquad is B / A1 (the integrator is HAL's integ): n0..n2 = B without its trailing
    # zero, d1, d2 = A1 without its leading 1. A1 = A / (1 - q^-1) is computed, so it
    # matches the typed 8-decimal values to rounding (1e-12, far below their last digit).
    assert [float(setp[f"n{i}"]) for i in range(3)] == list(model.trimmed().b)
    np.testing.assert_allclose([float(setp["d1"]), float(setp["d2"])], model.a1[1:],
                               rtol=0.0, atol=1e-12)
    assert int(float(setp["type"])) == 0  # direct-form coefficients
