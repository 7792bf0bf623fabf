"""The law registry, switch validation and the reference buffer."""

import numpy as np
import pytest

from cnc_axis_control.errors import ControllerError
from cnc_axis_control.model import AxisModel
from cnc_axis_control.reference_buffer import ReferenceBuffer
from cnc_axis_control.registry import LAWS, build_law, law_params, switch_problem
from cnc_axis_control.settings import context_from_values, node_specs
from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY, TABLE_A2_TS
from cnc_common.transfer_function import MODEL_PARAMETERS, PARAM_B, TransferFunction


def _values(**overrides: object) -> dict[str, object]:
    values = {name: spec.default for name, spec in node_specs().items()}
    return values | overrides


def _with_model(axis: str = "x", **overrides: object) -> dict[str, object]:
    model = TransferFunction(TABLE_A2[axis]["b"], TABLE_A2[axis]["a"], TABLE_A2_DELAY,
                             TABLE_A2_TS)
    return _values(**model.to_parameters(), **overrides)


def test_the_node_declares_the_model_under_the_contract_names() -> None:
    specs = node_specs()
    assert set(MODEL_PARAMETERS) <= set(specs)
    model = AxisModel.from_lists(TABLE_A2["y"]["b"], TABLE_A2["y"]["a"], TABLE_A2_DELAY,
                                 TABLE_A2_TS)
    context = context_from_values(_values(**model.tf.to_parameters()))
    assert context.model == model


def test_unknown_law_lists_the_valid_names() -> None:
    problem = switch_problem("pid", context_from_values(_values()))
    assert problem is not None
    assert "'pid' is unknown" in problem
    for name in LAWS:
        assert name in problem


@pytest.mark.parametrize("name", [n for n, s in LAWS.items() if s.needs_model])
def test_model_based_law_without_model_is_refused(name: str) -> None:
    problem = switch_problem(name, context_from_values(_values()))
    assert problem is not None
    assert "needs an axis model" in problem


def test_unstable_gain_is_refused_with_the_limit() -> None:
    with pytest.raises(ControllerError, match=r"kp=50 V/mm is outside the stable range"):
        build_law("p", context_from_values(_with_model(kp=50.0)))


def test_half_a_model_is_refused() -> None:
    with pytest.raises(ControllerError, match="must be set together"):
        context_from_values(_values(**{PARAM_B: [0.01]}))


def test_every_parameter_is_documented_with_unit_and_range() -> None:
    # Meta-test: a law's parameters carry a full-sentence description, numbers a unit or are
    # dimensionless by declaration, and numeric parameters a range.
    for spec in [*law_params(), *node_specs().values()]:
        assert spec.description.endswith("."), spec.name
        if isinstance(spec.default, float):
            assert spec.minimum is not None, spec.name
            assert spec.maximum is not None, spec.name
            assert spec.unit, spec.name


def test_reference_buffer_windows_overlaps_and_gaps() -> None:
    buffer = ReferenceBuffer()
    chunk = np.vstack([np.arange(10.0), np.ones(10), np.zeros(10)])
    buffer.extend(0, chunk)
    buffer.extend(5, np.vstack([np.arange(5.0, 15.0), np.ones(10), np.zeros(10)]))  # overlap
    window = buffer.window(8, 5)
    assert window is not None
    np.testing.assert_array_equal(window[0], [8.0, 9.0, 10.0, 11.0, 12.0])
    assert buffer.window(12, 5) is None  # not all there yet
    with pytest.raises(ControllerError, match="gap"):
        buffer.extend(20, chunk)
