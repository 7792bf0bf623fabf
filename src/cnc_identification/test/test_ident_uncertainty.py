"""Output-error sensitivities, the Cramér-Rao bound, the covariance and the response band.

References: ident_cases.cramer_rao_std (finite-difference Fisher information, written for
the previous acceptance tests), finite differences of the simulated output and of the
frequency response, and the Table A.2 models.
"""

from __future__ import annotations

import numpy as np
import pytest
from ident_cases import (
    DELAY,
    NOISE,
    TS,
    cramer_rao_std,
    error_scale,
    record,
    true_coefficients,
)

from cnc_identification import ConfigurationError
from cnc_identification.output_error import (
    fisher_information,
    output_error_covariance,
    refine_output_error,
    sensitivities,
    simulate_output,
)
from cnc_identification.robustness import band_problem
from cnc_identification.uncertainty import (
    ModelUncertainty,
    coefficient_scale,
    uncertainty_from_fit,
)


def test_sensitivities_are_the_derivatives_of_the_output(axis):
    rec = record(axis, n_samples=1500)
    theta = true_coefficients(axis)
    psi = sensitivities(theta, rec.u, n_a=2, delay=DELAY)
    for i in range(theta.size):  # central differences, step 1e-6 of the coefficient
        step = 1e-6 * max(abs(theta[i]), 1e-3)
        plus, minus = theta.copy(), theta.copy()
        plus[i] += step
        minus[i] -= step
        fd = (simulate_output(plus, rec.u, n_a=2, delay=DELAY)
              - simulate_output(minus, rec.u, n_a=2, delay=DELAY)) / (2 * step)
        np.testing.assert_allclose(psi[:, i], fd, rtol=1e-5, atol=1e-6 * np.max(np.abs(fd)))


def test_fisher_information_gives_the_reference_bound(axis):
    rec = record(axis)
    info = fisher_information(true_coefficients(axis), rec.u, n_a=2, delay=DELAY,
                              noise_std=NOISE)
    np.testing.assert_allclose(np.sqrt(np.diag(np.linalg.inv(info))),
                               cramer_rao_std(axis, rec), rtol=1e-4)


def test_coefficient_scale_is_the_acceptance_measure(axis):
    np.testing.assert_allclose(coefficient_scale(true_coefficients(axis), n_a=2),
                               error_scale(axis), rtol=1e-12)


def test_refinement_reaches_the_minimum_and_reports_the_bound(axis):
    rec = record(axis, seed=3)
    start = true_coefficients(axis) * (1.0 + 0.01 * np.array([1, -1, 1, -1, 1]))
    fit = refine_output_error(start, rec.u, rec.y, n_a=2, delay=DELAY)
    assert fit.iterations >= 1
    # At the minimum the gradient of the criterion vanishes: the residual is orthogonal
    # to the sensitivities (normal equations).
    psi = sensitivities(fit.theta, rec.u, n_a=2, delay=DELAY)[50:]
    residual = (rec.y - fit.offset - simulate_output(fit.theta, rec.u, n_a=2,
                                                     delay=DELAY))[50:]
    assert np.max(np.abs(psi.T @ residual) / np.linalg.norm(psi, axis=0)) < 1e-6 * NOISE \
        * np.sqrt(residual.size)
    assert fit.noise_std == pytest.approx(NOISE, rel=0.05)
    # The covariance at the estimate is the bound of the experiment (the offset costs little).
    np.testing.assert_allclose(fit.std, cramer_rao_std(axis, rec), rtol=0.1)
    at_start = output_error_covariance(start, rec.u, rec.y, n_a=2, delay=DELAY)
    assert at_start.iterations == 0
    assert at_start.noise_std > fit.noise_std


def test_short_or_mismatched_records_are_named():
    with pytest.raises(ConfigurationError, match="number of samples N"):
        output_error_covariance([0.1, 0.2, 1.0, 0.0, 0.0], np.ones(60), np.ones(60), n_a=2,
                                delay=1)
    with pytest.raises(ConfigurationError, match="length of y"):
        output_error_covariance([0.1, 0.2, 1.0, 0.0, 0.0], np.ones(600), np.ones(500),
                                n_a=2, delay=1)
    with pytest.raises(ConfigurationError, match="measurement noise sigma"):
        fisher_information([0.1, 0.2, 1.0, 0.0, 0.0], np.ones(600), n_a=2, delay=1,
                           noise_std=0.0)


def _uncertainty(axis, covariance):
    return uncertainty_from_fit(true_coefficients(axis), covariance, n_a=2, delay=DELAY, ts=TS,
                                noise_std=NOISE)


def test_response_band_is_the_first_order_propagation(axis):
    rng = np.random.default_rng(7)
    root = rng.standard_normal((5, 5)) * 1e-3 * np.abs(true_coefficients(axis))
    spread = _uncertainty(axis, root @ root.T)
    freqs = np.array([1.0, 10.0, 50.0, 200.0])
    # Reference: the Jacobian of G(theta) by central differences, then J P J^H / |G|^2.
    theta = true_coefficients(axis)
    jac = np.zeros((freqs.size, 5), dtype=complex)
    for i in range(5):
        step = 1e-7 * abs(theta[i])
        plus, minus = theta.copy(), theta.copy()
        plus[i] += step
        minus[i] -= step
        jac[:, i] = (ModelUncertainty(tuple(plus), np.eye(5), 2, DELAY, TS, NOISE)
                     .frequency_response(freqs)
                     - ModelUncertainty(tuple(minus), np.eye(5), 2, DELAY, TS, NOISE)
                     .frequency_response(freqs)) / (2 * step)
    g = spread.frequency_response(freqs)
    want = np.sqrt(np.einsum("fi,ij,fj->f", jac, spread.covariance, jac.conj()).real) / np.abs(g)
    np.testing.assert_allclose(spread.relative_response_std(freqs), want, rtol=1e-5)
    np.testing.assert_allclose(g, axis.model.frequency_response(freqs), rtol=1e-6)
    magnitude, low, high = spread.band(freqs)
    np.testing.assert_allclose((high - magnitude) / magnitude, 3 * want, rtol=1e-5)
    assert np.all(low <= magnitude)


def test_a_tight_band_may_be_pushed_and_a_wide_one_is_refused(axis):
    rec = record(axis)
    tight = _uncertainty(axis, np.diag(cramer_rao_std(axis, rec) ** 2))
    assert band_problem(tight) is None
    # 60 % on a2 reaches a1 + a2 poles on the unit circle for some model in the band.
    wide = _uncertainty(axis, np.diag(np.array([0.3, 0.3, 1e-4, 1e-4, 1e-4]) ** 2))
    problem = band_problem(wide, axis=axis.name)
    assert problem is not None
    assert "sigma along the direction of" in problem
