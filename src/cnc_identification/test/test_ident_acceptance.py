"""Acceptance: recovering the Table A.2 models from the thesis experiment (section A.6).

Data: closed loop u = r - y (Kp = 1 V/mm), PRBS +-0.1 mm on r (n = 9, p = 2), N = 4000,
Ts = 1 ms, 0.2 um white measurement noise on y, noise seed 0 (see ident_cases.py).

What is checked, and why the coefficient target differs from "1 % at 0.2 um":

* The frequency response of F-CLOE and AF-CLOE is within 0.5 % of the true model up to
  100 Hz and the models pass the validation test of A.5 (both axes).
* At 0.2 um the *coefficients* cannot all be known to 1 % from these data by any unbiased
  estimator: the Cramer-Rao bound (ident_cases.cramer_rao_std) gives standard deviations
  of about 10 % for X's b2 and 9 % for Y's a2 (:func:`test_one_percent_at_02um_is_below_
  the_cramer_rao_bound`). The A1/B coefficients are strongly correlated (their errors
  largely cancel in the frequency response), so the test requires every coefficient
  error to be within 4 Cramer-Rao standard deviations instead (the differenced-output
  CLOE criterion is not efficient, so its errors are typically 1-2.5 sigma_CRB).
* Over noise seeds, F-CLOE's spread is that of the bound or wider (not efficient) and no seed
  meets 1 % on every coefficient (:func:`test_spread_over_seeds_is_the_cramer_rao_bound`).
  A 40-seed run measured sigma 15.0 % for X's b2 and 15.5 % for Y's a2, and a finite-sample
  mean error of 0.4-0.6 sigma (Y: a1 +6.1 +- 1.6 %, a2 -9.7 +- 2.5 %; X: b2 +6.2 +- 2.4 %).
* With 100 times less noise (2 nm), where the bound allows it, every coefficient is within
  1 %; without noise the methods are exact (test_ident_cloe.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from ident_cases import (
    NOISE,
    TS,
    coefficient_errors,
    cramer_rao_std,
    error_scale,
    frequency_response_error,
    model_coefficients,
    record,
    true_coefficients,
)

from cnc_identification import identify_axis

METHODS = ("fcloe", "afcloe")


@pytest.fixture(scope="module")
def identified(noisy_records):
    """F-CLOE and AF-CLOE models of both axes at 0.2 um (d = 3 given)."""
    out = {}
    for name, rec in noisy_records.items():
        for method in METHODS:
            res = identify_axis(rec.u, rec.y, ts=TS, reference=rec.r, methods=(method,),
                                delays=(3,))
            out[name, method] = res
    return out


@pytest.mark.parametrize("method", METHODS)
def test_frequency_response_within_half_percent_up_to_100_hz(identified, axis, method):
    model = identified[axis.name, method].model
    error = frequency_response_error(model, axis, f_max=100.0)
    print(f"{axis.name} {method}: max |G_hat - G|/|G| (0.1..100 Hz) = {100 * error:.3f} %")
    assert error <= 0.005


@pytest.mark.parametrize("method", METHODS)
def test_models_pass_the_validation_test(identified, axis, method):
    res = identified[axis.name, method]
    assert res.model.passed_validation
    assert res.model.rn_max <= 2.17 / np.sqrt(res.model.n_samples)
    assert res.model.delay == 3
    assert res.model.method == method


@pytest.mark.parametrize("method", METHODS)
def test_coefficients_within_four_cramer_rao_deviations(identified, noisy_records, axis,
                                                        method):
    model = identified[axis.name, method].model
    sigma = cramer_rao_std(axis, noisy_records[axis.name])
    deviation = np.abs(model_coefficients(model) - true_coefficients(axis)) / sigma
    errors = coefficient_errors(model, axis)
    print(f"{axis.name} {method}: errors (a1 a2 b0 b1 b2) = {np.round(100 * errors, 2)} %, "
          f"= {np.round(deviation, 2)} sigma_CRB")
    assert np.all(deviation <= 4.0)


def test_one_percent_at_02um_is_below_the_cramer_rao_bound(noisy_records, axis):
    """No unbiased estimator meets 1 % on every coefficient at 0.2 um with these data."""
    sigma = cramer_rao_std(axis, noisy_records[axis.name]) / error_scale(axis)
    print(f"{axis.name}: sigma_CRB (a1 a2 b0 b1 b2) = {np.round(100 * sigma, 2)} %")
    assert np.max(sigma) > 0.05  # the worst coefficient has sigma > 5 %


@pytest.mark.parametrize("method", METHODS)
def test_every_coefficient_within_one_percent_at_2nm(axis, method):
    """Where the information is in the data (sigma_CRB < 0.1 %), 1 % is met."""
    rec = record(axis, noise=NOISE / 100.0)
    res = identify_axis(rec.u, rec.y, ts=TS, reference=rec.r, methods=(method,), delays=(3,))
    errors = coefficient_errors(res.model, axis)
    assert np.all(errors <= 0.01), errors
    assert frequency_response_error(res.model, axis) <= 0.0005


SEEDS = range(1, 13)  # noise realisations other than the acceptance data's seed 0


def test_spread_over_seeds_is_the_cramer_rao_bound(axis):
    """The bound is no artefact: F-CLOE's spread over seeds is at least about the bound."""
    estimates = []
    for seed in SEEDS:
        rec = record(axis, seed=seed)
        res = identify_axis(rec.u, rec.y, ts=TS, reference=rec.r, methods=("fcloe",),
                            delays=(3,))
        estimates.append(model_coefficients(res.model))
    errors = (np.array(estimates) - true_coefficients(axis)) / error_scale(axis)
    spread = errors.std(axis=0, ddof=1)
    bound = cramer_rao_std(axis, record(axis, seed=SEEDS[0])) / error_scale(axis)
    print(f"{axis.name}: spread over {len(SEEDS)} seeds (a1 a2 b0 b1 b2) = "
          f"{np.round(100 * spread, 2)} %, sigma_CRB = {np.round(100 * bound, 2)} %")
    # 12 samples estimate a standard deviation to about +-20 % (one sigma), hence 0.6.
    assert np.all(spread >= 0.6 * bound)
    assert np.all(spread <= 3.0 * bound)  # and the methods are not far from efficient
    assert not np.any(np.all(np.abs(errors) <= 0.01, axis=1))  # no seed meets 1 % everywhere
