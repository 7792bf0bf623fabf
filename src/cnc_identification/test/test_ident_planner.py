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
