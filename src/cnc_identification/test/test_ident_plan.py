"""The experiment schedule, reference, safety checks and records the node runs (no ROS)."""

from __future__ import annotations

import numpy as np
import pytest

from cnc_common.errors import ConfigError
from cnc_identification import ConfigurationError, SafetyLimits, prbs
from cnc_identification.config import defaults, settings_from_values
from cnc_identification.experiment import AbortReason
from cnc_identification.plan import AxisRecord, ExperimentPlan, ExperimentSettings, Reference

SMALL = ExperimentSettings(length=100, settle=10, return_samples=20, tail=30)


def test_axes_are_excited_one_after_the_other():
    plan = ExperimentPlan(["x", "y", "z"], ["y", "x"], SMALL)
    first, second = plan.windows
    assert (first.axis, first.column, first.settle, first.start, first.stop, first.end) == (
        "y", 1, 0, 10, 110, 130)
    assert (second.axis, second.column, second.settle, second.start, second.stop,
            second.end) == ("x", 0, 130, 140, 240, 260)
    assert plan.experiment_end == 260
    assert plan.planned_samples == 290
    assert [first.phase(k) for k in (0, 9, 10, 109, 110, 129, 130)] == [
        "settle", "settle", "prbs", "prbs", "return", "return", ""]


def test_the_prbs_is_applied_only_to_the_axis_in_its_window():
    plan = ExperimentPlan(["x", "y"], ["x", "y"], SMALL)
    offsets = plan.offsets(0, plan.planned_samples)
    signal = prbs(9, divider=2, amplitude=0.1, length=100)
    np.testing.assert_array_equal(offsets[10:110, 0], signal)
    np.testing.assert_array_equal(offsets[140:240, 1], signal)
    assert not offsets[:10].any()
    assert not offsets[110:140].any()
    assert not offsets[240:].any()
    assert not offsets[10:110, 1].any()
    assert not offsets[140:240, 0].any()
    np.testing.assert_array_equal(plan.reference_of("y"), signal)
    # Any slice gives the same samples (the node sends the reference chunk by chunk).
    np.testing.assert_array_equal(plan.offsets(100, 150), offsets[100:150])


def test_reference_around_the_start_and_its_hold():
    plan = ExperimentPlan(["x", "y"], ["x", "y"], SMALL)
    ref = Reference(plan, [5.0, -2.0])
    np.testing.assert_allclose(ref.positions(0, 290) - [5.0, -2.0], plan.offsets(0, 290))
    assert ref.at(3, 1) == -2.0
    before = ref.positions(49, 50)[0]
    ref.hold(50)
    held = ref.positions(40, 290)
    np.testing.assert_array_equal(held[:10], plan.offsets(40, 50) + np.array([5.0, -2.0]))
    assert (held[10:] == before).all()  # every axis keeps its last sent reference
    ref.hold(80)  # a second violation does not move the hold
    assert ref.hold_from == 50


@pytest.mark.parametrize(("position", "command", "reason"), [
    (5.0 + 0.1 - 0.6, 0.0, AbortReason.FOLLOWING_ERROR),
    (5.05, 10.5, AbortReason.COMMAND_LIMIT),
    (float("nan"), 0.0, AbortReason.NON_FINITE),
])
def test_a_sample_beyond_a_limit_is_a_violation(position, command, reason):
    plan = ExperimentPlan(["x"], ["x"], SMALL)
    ref = Reference(plan, [5.0])
    k = 10 + int(np.argmax(plan.signal > 0))  # a sample with r = start + a
    assert ref.check(k, 0, position=5.05, command=0.05) is None
    found = ref.check(k, 0, position=position, command=command)
    assert found is not None
    assert found.reason == reason
    assert found.sample == k


def test_travel_and_standstill_limits():
    settings = ExperimentSettings(length=100, settle=10, return_samples=20, tail=0,
                                  limits=SafetyLimits(max_excursion=0.05),
                                  standstill_tolerance=0.002)
    ref = Reference(ExperimentPlan(["x"], ["x"], settings), [0.0])
    travel = ref.check(50, 0, position=0.06, command=0.0)
    assert travel is not None
    assert travel.reason == AbortReason.TRAVEL_LIMIT
    moving = ref.check(5, 0, position=0.003, command=0.0)  # before the PRBS
    assert moving is not None
    assert "standstill" in moving.message
    assert ref.check(50, 0, position=0.003, command=0.0) is None  # during the PRBS: fine


def test_a_record_is_complete_when_every_u_and_y_arrived():
    plan = ExperimentPlan(["x"], ["x"], SMALL)
    record = AxisRecord(plan.window("x"))
    assert record.missing == 200
    for k in range(15, 120):  # outside the window is ignored
        record.offer_position(k, 0.001 * k)
        record.offer_command(k, 1.0)
    assert not record.complete
    assert record.missing == 10
    for k in range(10, 15):
        record.offer_position(k, 0.001 * k)
        record.offer_command(k, 2.0)  # a repeated sample overwrites
    assert record.complete
    assert record.u[0] == 2.0
    assert record.u[-1] == 1.0
    np.testing.assert_allclose(record.y, 0.001 * np.arange(10, 110))


def test_inadmissible_experiments_are_rejected_with_the_limit():
    with pytest.raises(ConfigurationError, match=r"2a \[mm\] = 0.6 exceeds the limit 0.5"):
        ExperimentSettings(amplitude=0.3)
    with pytest.raises(ConfigurationError, match=r"2 Kp a \[V\] = 4 exceeds the limit 1"):
        ExperimentSettings(kp=20.0, limits=SafetyLimits(max_command=1.0))
    with pytest.raises(ConfigurationError, match="PRBS register length"):
        ExperimentSettings(bits=40)
    with pytest.raises(ConfigurationError, match="experiment length"):
        ExperimentSettings(length=0)
    with pytest.raises(ConfigurationError, match="axes to identify"):
        ExperimentPlan(["x", "y"], ["z"], SMALL)
    with pytest.raises(ConfigurationError, match="axes to identify"):
        ExperimentPlan(["x", "y"], ["x", "x"], SMALL)
    with pytest.raises(ConfigurationError, match="number of axes to identify"):
        ExperimentPlan(["x", "y"], [], SMALL)


def test_parameter_defaults_are_the_thesis_experiment():
    experiment, estimation = settings_from_values(defaults())
    assert (experiment.bits, experiment.divider, experiment.amplitude, experiment.length,
            experiment.kp) == (9, 2, 0.1, 4000, 1.0)
    assert estimation.delays == (1, 2, 3, 4)
    assert estimation.methods == ("cloe", "fcloe", "afcloe", "xcloe")
    assert estimation.orders == (2, 2)
    with pytest.raises(ConfigError, match=r"must be one or more of cloe, fcloe"):
        settings_from_values(defaults() | {"estimate.methods": ["arx"]})
    with pytest.raises(ConfigError, match=r"delay_max=1 is below estimate\.delay_min=3"):
        settings_from_values(defaults() | {"estimate.delay_min": 3, "estimate.delay_max": 1})
