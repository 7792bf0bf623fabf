"""Test cases: the Table A.2 axis models and the thesis identification experiment.

Experiment (section A.6): P position loop u = Kp (r - y), Kp = 1 V/mm (R = S = T = 1),
Ts = 1 ms, PRBS on the reference, amplitude +-0.1 mm, N = 4000 samples, white measurement
noise of 0.2 um on y. The PRBS is n = 9 bits with clock divider p = 2 (period 1022
samples, longest pulse 18 ms): among the designs that fit 4000 samples, p = 2..3 minimise
the Cramer-Rao bound of the frequency response up to 100 Hz (0.19 % vs 0.24 % for p = 1),
which is the quantity the acceptance tests check. Every noise realisation is seeded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY, TABLE_A2_TS
from cnc_identification import (
    ClosedLoopRecord,
    DiscreteModel,
    prbs,
    simulate_closed_loop_experiment,
)

TS = TABLE_A2_TS  # s
DELAY = TABLE_A2_DELAY  # samples
N_SAMPLES = 4000
AMPLITUDE = 0.1  # mm
NOISE = 2e-4  # mm = 0.2 um
SEED = 0


@dataclass(frozen=True)
class Axis:
    """True model of one axis."""

    name: str
    a: tuple[float, ...]
    b: tuple[float, ...]

    @property
    def model(self) -> DiscreteModel:
        return DiscreteModel(a=self.a, b=self.b, delay=DELAY, ts=TS)

    @property
    def a1(self) -> np.ndarray:
        """A1 = A / (1 - q^-1) (exact: A(1) = 0)."""
        quotient, remainder = np.polydiv(np.array(self.a), np.array([1.0, -1.0]))
        assert np.max(np.abs(remainder)) < 1e-12
        return quotient

    @property
    def b3(self) -> np.ndarray:
        """The three nonzero B coefficients b0..b2 (nB = 2)."""
        return np.array(self.b[:3])


# Table A.2 (cnc_common.table_a2): y/u = q^-3 B/A, A = A1 (1 - q^-1), B for q^0..q^-3.
AXES = {axis.upper(): Axis(axis.upper(), table["a"], table["b"])
        for axis, table in TABLE_A2.items()}


def reference(n_samples: int = N_SAMPLES) -> np.ndarray:
    """The PRBS reference of the experiment [mm]."""
    return prbs(9, divider=2, amplitude=AMPLITUDE, length=n_samples)


def record(axis: Axis, *, noise: float = NOISE, seed: int = SEED,
           n_samples: int = N_SAMPLES, quantization: float = 0.0) -> ClosedLoopRecord:
    """Closed-loop experiment on the true Table A.2 model."""
    return simulate_closed_loop_experiment(axis.a, axis.b, DELAY, reference(n_samples),
                                           kp=1.0, noise_std=noise, seed=seed,
                                           quantization=quantization, ts=TS)


def error_scale(axis: Axis) -> np.ndarray:
    """Denominators of the acceptance error of (a1, a2, b0, b1, b2).

    Relative (|true coefficient|) for coefficients above 5 % of the largest |coefficient|
    of their polynomial, absolute against that largest |coefficient| for the small ones
    (Y's b2). A1 = (1, a1, a2) includes its leading 1.
    """
    out = []
    for true, top in ((axis.a1[1:], 1.0), (axis.b3, float(np.max(np.abs(axis.b3))))):
        out.append(np.where(np.abs(true) > 0.05 * top, np.abs(true), top))
    return np.concatenate(out)


def true_coefficients(axis: Axis) -> np.ndarray:
    """(a1, a2, b0, b1, b2) of Table A.2."""
    return np.concatenate([axis.a1[1:], axis.b3])


def model_coefficients(model: DiscreteModel) -> np.ndarray:
    """(a1, a2, b0, b1, b2) of an identified model (A1 from A / (1 - q^-1))."""
    return np.concatenate([np.asarray(model.a1)[1:3], np.asarray(model.b)[:3]])


def coefficient_errors(model: DiscreteModel, axis: Axis) -> np.ndarray:
    """Acceptance errors of (a1, a2, b0, b1, b2) as fractions (see :func:`error_scale`)."""
    return np.abs(model_coefficients(model) - true_coefficients(axis)) / error_scale(axis)


def frequency_response_error(model: DiscreteModel, axis: Axis, *, f_max: float = 100.0):
    """max over 0.1..f_max Hz of |G_hat - G| / |G| (integrator included in both)."""
    freqs = np.linspace(0.1, f_max, 500)
    g_true = axis.model.frequency_response(freqs)
    g_hat = model.frequency_response(freqs)
    return float(np.max(np.abs(g_hat - g_true) / np.abs(g_true)))


def cramer_rao_std(axis: Axis, rec: ClosedLoopRecord, *, noise: float = NOISE) -> np.ndarray:
    """Cramer-Rao standard deviations of (a1, a2, b0, b1, b2) for this experiment.

    With white measurement noise n on y and the controller acting on the measured y, the
    direct model y = q^-d B/(A1 (1 - q^-1)) u + n is exact and n is white, so the Fisher
    information is I = sum psi psi^T / sigma^2 with psi = d(G u)/d theta: the smallest
    covariance of *any* unbiased estimator from these data (the CLOE family, which works
    on the differenced output, is not efficient and can only do worse).
    """
    theta = np.concatenate([axis.a1[1:], axis.b3])

    def simulate(t: np.ndarray) -> np.ndarray:
        a = np.convolve([1.0, *t[:2]], [1.0, -1.0])
        return signal.lfilter(np.concatenate([np.zeros(DELAY), t[2:]]), a, rec.u)

    base = simulate(theta)
    jac = np.zeros((rec.u.size, theta.size))
    for i in range(theta.size):
        step = 1e-7 * max(abs(theta[i]), 1e-3)
        shifted = theta.copy()
        shifted[i] += step
        jac[:, i] = (simulate(shifted) - base) / step
    return np.sqrt(np.diag(noise**2 * np.linalg.inv(jac.T @ jac)))

