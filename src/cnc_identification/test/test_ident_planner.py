"""The experiment planner: its bound, the shortest design, impossible requests, presets.

References: ident_cases.cramer_rao_std (finite-difference Fisher information on a record of
:func:`simulate_closed_loop_experiment`, an independent simulation of the loop), the
experiment's own admissibility rule (check_plan) and brute force over lengths.
"""

from __future__ import annotations

import numpy as np
import pytest
from ident_cases import AXES, DELAY, NOISE, cramer_rao_std

from cnc_common.table_a2 import TABLE_A2
from cnc_identification import ConfigurationError, simulate_closed_loop_experiment
from cnc_identification.experiment import check_plan
from cnc_identification.plan import ExperimentSettings
from cnc_identification.planner import (
    PRESETS,
    Design,
    PlanLimits,
    Prior,
    judge,
    plan_experiment,
    predicted_std,
)
from cnc_identification.prbs import prbs, prbs_period

PRIORS = {a: Prior.from_model(v["a"], v["b"], DELAY) for a, v in TABLE_A2.items()}
LIMITS = PlanLimits(max_excursion=2.0, max_following_error=1.0, max_command=10.0)


@pytest.fixture(scope="module")
def planned():
    """The plan of `cnc identify --accuracy 1%` on Table A.2 (both axes, one design)."""
    return plan_experiment(PRIORS, accuracy=0.01, noise_std=NOISE, limits=LIMITS)


@pytest.mark.parametrize("design", [PRESETS["thesis"], Design(4.0, 8, 1, 0.5, 3000)])
def test_predicted_bound_is_the_reference_bound(axis, design):
    prior = PRIORS[axis.name.lower()]
    r = prbs(design.bits, divider=design.divider, amplitude=design.amplitude,
             length=design.length)
    rec = simulate_closed_loop_experiment(axis.a, axis.b, DELAY, r, kp=design.kp)
    want = cramer_rao_std(axis, rec)
    got = predicted_std(prior, design, noise_std=NOISE, skip=0, offset=False)
    np.testing.assert_allclose(got, want, rtol=1e-4)


def test_the_thesis_preset_cannot_reach_one_percent():
    verdict = judge(PRIORS, PRESETS["thesis"], accuracy=0.01, noise_std=NOISE)
    assert not verdict.feasible
    # X's b2 and Y's a2 are the weak coefficients of that experiment.
    assert np.argmax(verdict.relative_std["x"]) == 4
    assert np.argmax(verdict.relative_std["y"]) == 1
    assert "not 1 %" in verdict.reason


def test_the_plan_meets_the_request_within_the_limits(planned):
    assert planned.feasible
    assert planned.worst <= 0.01
    d = planned.design
    assert check_plan(LIMITS.safety, amplitude=d.amplitude, kp=d.kp) is None
    ExperimentSettings(kp=d.kp, bits=d.bits, divider=d.divider, amplitude=d.amplitude,
                       length=d.length, limits=LIMITS.safety)  # admissible as a run
    assert planned.duration == pytest.approx(d.length * 1e-3)
    for axis, prior in PRIORS.items():  # the period model agrees with a direct simulation
        np.testing.assert_allclose(planned.std[axis],
                                   predicted_std(prior, d, noise_std=NOISE), rtol=1e-3)
        r = prbs(d.bits, divider=d.divider, amplitude=d.amplitude, length=d.length)
        rec = simulate_closed_loop_experiment(prior.a, prior.b, DELAY, r, kp=d.kp)
        assert np.max(np.abs(rec.y)) <= LIMITS.max_excursion


def test_the_plan_is_the_shortest_of_its_design(planned):
    d = planned.design
    period = prbs_period(d.bits, divider=d.divider)
    shorter = Design(d.kp, d.bits, d.divider, d.amplitude, d.length - period)
    assert judge(PRIORS, shorter, accuracy=0.01, noise_std=NOISE).worst > 0.01


def test_an_impossible_request_names_the_limit_and_the_best_accuracy():
    plan = plan_experiment(PRIORS, accuracy=0.001, noise_std=NOISE,
                           limits=PlanLimits(max_duration=20.0))
    assert not plan.feasible
    assert "0.1 % is not reachable" in plan.reason
    assert "duration limit 20 s" in plan.reason
    assert "following error limit" in plan.reason
    assert plan.worst > 0.001
    assert plan.design.length <= 20000


def test_the_friction_floor_on_the_amplitude_is_enforced():
    plan = plan_experiment(PRIORS, accuracy=0.01, noise_std=NOISE,
                           limits=PlanLimits(max_following_error=1.2, min_amplitude=0.55))
    assert plan.design.amplitude >= 0.55
    with pytest.raises(ConfigurationError, match="friction floor"):
        plan_experiment(PRIORS, accuracy=0.01, noise_std=NOISE,
                        limits=PlanLimits(min_amplitude=0.6))


def test_bad_requests_are_named():
    with pytest.raises(ConfigurationError, match="requested accuracy"):
        plan_experiment(PRIORS, accuracy=0.0, noise_std=NOISE)
    with pytest.raises(ConfigurationError, match="measurement noise"):
        plan_experiment(PRIORS, accuracy=0.01, noise_std=-1.0)
    with pytest.raises(ConfigurationError, match="plan limit max_duration"):
        PlanLimits(max_duration=0.0)
    with pytest.raises(ConfigurationError, match="integrator"):
        Prior.from_model(AXES["X"].a1, AXES["X"].b, DELAY)


def test_the_drive_linear_range_bounds_every_command_step():
    """Reference: the command of the chosen design's loop on the prior, by lfilter."""
    limits = PlanLimits(max_excursion=2.0, max_following_error=1.0, max_command=10.0,
                        max_command_step=1.0, min_divider=2, max_duration=20.0)
    plan = plan_experiment(PRIORS, accuracy=0.05, noise_std=NOISE, limits=limits)
    d = plan.design
    assert plan.feasible
    assert d.divider >= 2
    for axis in AXES.values():
        r = prbs(d.bits, divider=d.divider, amplitude=d.amplitude, length=d.length)
        rec = simulate_closed_loop_experiment(axis.a, axis.b, DELAY, r, kp=d.kp)
        assert np.max(np.abs(np.diff(rec.u))) <= 1.0
    unlimited = plan_experiment(PRIORS, accuracy=0.05, noise_std=NOISE, limits=LIMITS)
    assert 2 * unlimited.design.kp * unlimited.design.amplitude > 1.0  # the limit did bind


def test_a_divider_floor_beyond_the_candidates_is_refused():
    with pytest.raises(ConfigurationError, match="min_divider 4 exceeds the largest"):
        plan_experiment(PRIORS, accuracy=0.05, noise_std=NOISE,
                        limits=PlanLimits(min_divider=4))


def test_the_plan_at_another_noise_scales_exactly(planned):
    """Reference: the planner's own bound at the other noise (the loop is linear)."""
    again = planned.at_noise(2 * NOISE)
    want = judge(PRIORS, planned.design, accuracy=0.01, noise_std=2 * NOISE)
    for axis in PRIORS:
        np.testing.assert_allclose(again.std[axis], want.std[axis], rtol=1e-9)
    assert not again.feasible
    assert "at the noise 0.4 um the design reaches" in again.reason


def test_the_reversal_free_offset_travel_is_the_peak_speed_times_the_duration(planned):
    """Reference: the speed of the loop's response by lfilter (simulate_closed_loop)."""
    d = planned.design
    for axis in AXES.values():
        r = prbs(d.bits, divider=d.divider, amplitude=d.amplitude, length=d.length)
        y = simulate_closed_loop_experiment(axis.a, axis.b, DELAY, r, kp=d.kp).y
        want = np.max(np.abs(np.diff(y))) * d.length + np.ptp(y)
        assert planned.reversal_free_travel[axis.name.lower()] == pytest.approx(want, rel=1e-6)
        assert want > 100 * LIMITS.max_excursion  # why the offset is not built
