"""Monte Carlo acceptance of the estimates, their covariance and the planned experiment.

Linear Table A.2 plants, white 0.2 um measurement noise, 120 noise seeds per case (30 seeds
estimate a standard deviation only to +-13 %, too coarse for a 20 % comparison: seeds
100-159 alone put Y's planned spread at 0.77-0.80 of the bound, seeds 160-219 at 1.1-1.2).
The identification is the package's: F-CLOE or AF-CLOE at d = 3, then the output-error
refinement (``refine=True``), which makes the estimate efficient (the CLOE criterion alone,
on the differenced output, spreads 1.3-2.1 times the bound on the thesis experiment). The
refinement converges to the same minimum from either method, so both give the same numbers.

* efficiency: the spread of every coefficient is within 1.5 times its Cramér-Rao bound and
  the mean within three standard errors of the truth, for the thesis preset and for the
  experiment planned for 1 %;
* planned to 1 %: at least 95 % of the seeds meet 1 % on every coefficient, and the
  predicted and the Monte Carlo standard deviations agree within 20 %;
* the covariance reported with each model agrees with the Monte Carlo spread within 30 %.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from ident_cases import (
    AXES,
    DELAY,
    NOISE,
    TS,
    coefficient_errors,
    error_scale,
    model_coefficients,
    true_coefficients,
)
from scipy.signal import lfilter

from cnc_common.table_a2 import TABLE_A2
from cnc_identification import RSTController, identify_axis, simulate_closed_loop_experiment
from cnc_identification.planner import PRESETS, PlanLimits, Prior, plan_experiment, predicted_std
from cnc_identification.prbs import prbs

# About 960 identifications (3 min on a quiet 2-core machine): an acceptance run, not part of
# every suite run. `CNC_SLOW_TESTS=1 bash scripts/test.sh src/cnc_identification/test` runs it.
pytestmark = pytest.mark.skipif(os.environ.get("CNC_SLOW_TESTS") != "1",
                                reason="Monte Carlo acceptance over 120 seeds (about 3 min); "
                                       "set CNC_SLOW_TESTS=1 to run it")

SEEDS = range(100, 220)  # 120 seeds: a standard deviation known to +-6.5 % (one sigma)
METHODS = ("fcloe", "afcloe")
PRIORS = {a.upper(): Prior.from_model(v["a"], v["b"], DELAY) for a, v in TABLE_A2.items()}
LIMITS = PlanLimits(max_excursion=2.0, max_following_error=1.0, max_command=10.0)


def _design(name: str):
    if name == "thesis":
        return PRESETS["thesis"]
    return plan_experiment(PRIORS, accuracy=0.01, noise_std=NOISE, limits=LIMITS).design


def _record(axis, r: np.ndarray, *, kp: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(u, y) of the P loop with measurement noise, by lfilter (the loop is linear).

    y0 = T (r - n) with T = Kp q^-d B / (A + Kp q^-d B), y = y0 + n, u = Kp (r - y); the
    same loop and noise stream as simulate_closed_loop_experiment (checked below), 50
    times faster.
    """
    noise = np.random.default_rng(seed).normal(0.0, NOISE, r.size)
    b = kp * np.concatenate([np.zeros(DELAY), axis.b])
    a = np.asarray(axis.a)
    size = max(a.size, b.size)
    den = np.pad(a, (0, size - a.size)) + np.pad(b, (0, size - b.size))
    y = lfilter(b, den, r - noise) + noise
    return kp * (r - y), y


def test_the_fast_record_is_the_package_simulation(axis):
    design = PRESETS["thesis"]
    r = prbs(design.bits, divider=design.divider, amplitude=design.amplitude, length=800)
    rec = simulate_closed_loop_experiment(axis.a, axis.b, DELAY, r, kp=design.kp,
                                          noise_std=NOISE, seed=5, ts=TS)
    u, y = _record(axis, r, kp=design.kp, seed=5)
    np.testing.assert_allclose(y, rec.y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(u, rec.u, rtol=0, atol=1e-12)


@pytest.fixture(scope="module", params=["thesis", "planned"])
def monte_carlo(request):
    """{(axis, method): (estimates, reported std)} over the seeds, and the design."""
    design = _design(request.param)
    r = prbs(design.bits, divider=design.divider, amplitude=design.amplitude,
             length=design.length)
    out = {}
    for name, axis in AXES.items():
        runs: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {m: ([], []) for m in METHODS}
        for seed in SEEDS:
            u, y = _record(axis, r, kp=design.kp, seed=seed)
            for method in METHODS:
                res = identify_axis(u, y, ts=TS, reference=r, delays=(DELAY,),
                                    methods=(method,), refine=True,
                                    controller=RSTController.proportional(design.kp))
                assert res.uncertainty is not None
                runs[method][0].append(model_coefficients(res.model))
                runs[method][1].append(res.uncertainty.std)
        for method, (estimates, stds) in runs.items():
            out[name, method] = (np.array(estimates), np.array(stds))
    return request.param, design, out


@pytest.mark.parametrize("method", METHODS)
def test_estimates_are_efficient_and_unbiased(monte_carlo, axis, method):
    case, design, runs = monte_carlo
    estimates, _ = runs[axis.name, method]
    bound = predicted_std(PRIORS[axis.name], design, noise_std=NOISE)
    spread = estimates.std(axis=0, ddof=1)
    mean_error = (estimates.mean(axis=0) - true_coefficients(axis)) / (
        spread / np.sqrt(len(estimates)))
    print(f"{case} {axis.name} {method}: spread / bound = {np.round(spread / bound, 2)}, "
          f"mean error = {np.round(mean_error, 2)} standard errors")
    assert np.all(spread <= 1.5 * bound)
    assert np.all(np.abs(mean_error) <= 3.0)


@pytest.mark.parametrize("method", METHODS)
def test_reported_covariance_is_the_spread(monte_carlo, axis, method):
    _, _, runs = monte_carlo
    estimates, stds = runs[axis.name, method]
    ratio = stds.mean(axis=0) / estimates.std(axis=0, ddof=1)
    print(f"{axis.name} {method}: reported sigma / Monte Carlo spread = {np.round(ratio, 2)}")
    assert np.all(np.abs(ratio - 1.0) <= 0.3)


@pytest.mark.parametrize("method", METHODS)
def test_planned_experiment_meets_one_percent(monte_carlo, axis, method):
    case, design, runs = monte_carlo
    if case != "planned":
        pytest.skip("the thesis preset is not planned for 1 %")
    estimates, _ = runs[axis.name, method]
    errors = np.abs(estimates - true_coefficients(axis)) / error_scale(axis)
    met = np.mean(np.all(errors <= 0.01, axis=1))
    predicted = predicted_std(PRIORS[axis.name], design, noise_std=NOISE)
    ratio = estimates.std(axis=0, ddof=1) / predicted
    print(f"{axis.name} {method}: {100 * met:.0f} % of {len(SEEDS)} seeds meet 1 %, "
          f"planned N = {design.length} ({design.length * TS:.2f} s), Monte Carlo / predicted "
          f"sigma = {np.round(ratio, 2)}")
    assert met >= 0.95
    assert np.all(np.abs(ratio - 1.0) <= 0.2)
    assert coefficient_errors is not None
