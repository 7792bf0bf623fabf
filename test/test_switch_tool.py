"""``cnc switch``'s pure parts: the common sample, the local validation, the messages (no ROS)."""

import math

import pytest

from cnc_axis_control.gains import kp_stability_limit
from cnc_axis_control.model import AxisModel
from cnc_axis_control.settings import node_specs
from cnc_axis_control.switching import LATE, request_problem
from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY, TABLE_A2_TS
from cnc_common.transfer_function import TransferFunction
from cnc_tools.params.switch import (
    MIN_MARGIN_SAMPLES,
    SwitchOutcome,
    local_problem,
    parse_sets,
    report,
    switch_sample,
)
from cnc_tools.params.tool import ParamToolError

pytestmark = pytest.mark.ros_free


def _axis_values(axis: str) -> dict[str, object]:
    """The parameter values of an axis node with the Table A.2 model of ``axis``."""
    model = TransferFunction(TABLE_A2[axis]["b"], TABLE_A2[axis]["a"], TABLE_A2_DELAY,
                             TABLE_A2_TS)
    defaults: dict[str, object] = {name: spec.default for name, spec in node_specs().items()}
    return defaults | model.to_parameters() | {"axis": axis}


def _stable_limit(axis: str) -> float:
    return kp_stability_limit(AxisModel.from_lists(TABLE_A2[axis]["b"], TABLE_A2[axis]["a"],
                                                   TABLE_A2_DELAY, TABLE_A2_TS))


@pytest.mark.parametrize(("rate", "margin"), [(1000.0, 0.25), (3170.0, 0.1), (250.0, 1.0)])
def test_the_switch_sample_is_the_margin_ahead_at_the_measured_rate(rate: float,
                                                                     margin: float) -> None:
    assert switch_sample(1234, rate, margin) == 1234 + math.ceil(rate * margin)


def test_the_switch_sample_keeps_a_few_samples_ahead_of_a_slow_stream() -> None:
    assert switch_sample(10, 1.0, 0.25) == 10 + MIN_MARGIN_SAMPLES


@pytest.mark.parametrize(("rate", "margin"), [(1000.0, 0.0), (1000.0, math.nan), (0.0, 0.25)])
def test_a_bad_margin_or_rate_is_refused(rate: float, margin: float) -> None:
    with pytest.raises(ValueError, match="must be positive"):
        switch_sample(0, rate, margin)


def test_a_law_every_axis_can_run_passes_the_local_check() -> None:
    for axis in ("x", "y"):
        assert local_problem(axis, _axis_values(axis), {"controller": "tseec"}) is None


def test_a_gain_one_axis_cannot_take_is_refused_on_that_axis_only() -> None:
    # Between the two axes' stability limits: stable on one axis, unstable on the other.
    low, high = sorted(("x", "y"), key=_stable_limit)
    kp = 0.5 * (_stable_limit(low) + _stable_limit(high))
    changes = {"controller": "p", "kp": kp}
    assert local_problem(high, _axis_values(high), changes) is None
    problem = local_problem(low, _axis_values(low), changes)
    assert problem is not None
    assert f"axis {low}" in problem
    assert "outside the stable range" in problem


def test_a_value_outside_its_range_is_refused_naming_it() -> None:
    problem = local_problem("x", _axis_values("x"), {"controller": "p", "kp": 1.0e6})
    assert problem is not None
    assert "kp=1000000.0" in problem
    assert "axis x" in problem


def test_a_model_based_law_without_a_model_is_refused() -> None:
    values = {name: spec.default for name, spec in node_specs().items()}
    problem = local_problem("x", values, {"controller": "zpetc"})
    assert problem is not None
    assert "needs an axis model" in problem


def test_sets_are_name_value_words() -> None:
    assert parse_sets(["tseec.gain=0.9", "kp=50"]) == [("tseec.gain", "0.9"), ("kp", "50")]
    with pytest.raises(ParamToolError, match="NAME=VALUE"):
        parse_sets(["tseec.gain"])


def test_the_report_names_each_refusing_axis_and_the_cancelled_ones() -> None:
    assert report(SwitchOutcome(800), "tseec") == (0, "switched to tseec at sample 800")
    code, text = report(SwitchOutcome(800, {"y": "kp=60 is unstable"}, ["x"]), "p")
    assert code == 1
    assert "axis y: kp=60 is unstable" in text
    assert "cancelled the switch at sample 800 on axes x" in text


def test_a_late_switch_sample_is_recognised_for_a_retry() -> None:
    # The node's refusal of a k_s it has already answered is what `cnc switch` retries on
    # (with the margin doubled); other refusals are final.
    late = request_problem("x", requested=100, pending=None, newest=120)
    assert late is not None
    assert LATE in late
    scheduled = request_problem("x", requested=None, pending=300, newest=120)
    assert scheduled is not None
    assert LATE not in scheduled
    assert request_problem("x", requested=121, pending=None, newest=120) is None
