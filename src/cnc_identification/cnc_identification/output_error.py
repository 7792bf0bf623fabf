r"""Output-error criterion of the direct closed-loop model: sensitivities, bound, refinement.

With white measurement noise :math:`n(k) \sim N(0, \sigma^2)` on the position and the
controller acting on the measured position, the *direct* model

.. math::

    y(k) = c + G_\theta(q^{-1})\, u(k) + n(k), \qquad
    G_\theta = \frac{q^{-d} B(q^{-1})}{A_1(q^{-1})(1 - q^{-1})},

    \theta = [a_1 \dots a_{n_A},\; b_0 \dots b_{n_B}],

driven by the *measured* command u is exact: the prediction error at the true θ is n, white,
whatever the feedback did to u (Ljung, "System Identification", 2nd ed., section 13.4, the
direct method). Its Gaussian likelihood gives the Fisher information and the Cramér-Rao
bound of any unbiased estimate from the record,

.. math::

    \mathcal I(\theta) = \frac{1}{\sigma^2}\sum_k \psi(k)\psi(k)^T, \qquad
    \psi(k) = \frac{\partial \hat y(k)}{\partial\theta}, \qquad
    \mathrm{cov}\,\hat\theta \succeq \mathcal I^{-1},

with the sensitivities in closed form (Ljung eq. 10.54 for the output-error model),

.. math::

    \frac{\partial\hat y}{\partial b_j} = \frac{q^{-d-j}}{A_1(1 - q^{-1})}\,u, \qquad
    \frac{\partial\hat y}{\partial a_i} = -\frac{q^{-i}}{A_1}\,\hat y_0, \qquad
    \hat y_0 = G_\theta u.

The output-error (maximum-likelihood) estimate reaches that bound asymptotically, and its
asymptotic covariance is :math:`\hat\sigma^2 (\sum\psi\psi^T)^{-1}` with
:math:`\hat\sigma^2` the residual variance (Ljung eq. 9.17). :func:`refine_output_error`
computes it by Gauss-Newton from a CLOE-family estimate (the CLOE criterion on the
differenced output is consistent but not efficient: its spread is 1.3-2.1 times the bound
on the Table A.2 experiment); :func:`output_error_covariance` is the covariance reported
with every model. The offset c (the position at the start) is estimated with θ, and the
first ``skip`` samples (the unknown initial state of :math:`A_1`) are left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy import signal

from .errors import ConfigurationError
from .polynomials import FloatArray

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = [
    "OutputErrorFit",
    "fisher_information",
    "output_error_covariance",
    "refine_output_error",
    "sensitivities",
    "simulate_output",
]

#: Samples left out at the start of the record (A1's initial state has decayed by then).
DEFAULT_SKIP = 50


def _split(theta: ArrayLike, n_a: int) -> tuple[FloatArray, FloatArray]:
    """(A1, B) of θ = [a_1 .. a_nA, b_0 .. b_nB]."""
    values = np.asarray(theta, dtype=np.float64)
    return np.concatenate([[1.0], values[:n_a]]), values[n_a:]


def simulate_output(theta: ArrayLike, u: ArrayLike, *, n_a: int, delay: int) -> FloatArray:
    r""":math:`\hat y_0 = G_\theta u` from rest [mm] (u in V)."""
    a1, b = _split(theta, n_a)
    den = np.convolve(a1, [1.0, -1.0])
    num = np.concatenate([np.zeros(int(delay)), b])
    return np.asarray(signal.lfilter(num, den, np.asarray(u, dtype=np.float64)),
                      dtype=np.float64)


def sensitivities(theta: ArrayLike, u: ArrayLike, *, n_a: int, delay: int) -> FloatArray:
    r""":math:`\psi(k)^T = \partial\hat y(k)/\partial\theta^T`, shape (N, nA + nB + 1)."""
    a1, b = _split(theta, n_a)
    u_arr = np.asarray(u, dtype=np.float64)
    y0 = simulate_output(theta, u_arr, n_a=n_a, delay=delay)
    den = np.convolve(a1, [1.0, -1.0])
    columns = [-signal.lfilter(np.concatenate([np.zeros(i), [1.0]]), a1, y0)
               for i in range(1, n_a + 1)]
    columns += [signal.lfilter(np.concatenate([np.zeros(int(delay) + j), [1.0]]), den, u_arr)
                for j in range(b.size)]
    return np.column_stack(columns).astype(np.float64)


def fisher_information(theta: ArrayLike, u: ArrayLike, *, n_a: int, delay: int,
                       noise_std: float, skip: int = 0) -> FloatArray:
    r""":math:`\mathcal I = \sum_{k \ge skip}\psi\psi^T/\sigma^2` of the direct model (no offset).

    Args:
        theta: [a_1 .. a_nA, b_0 .. b_nB] (A1 and B of Table A.2's form).
        u: Command of the experiment [V].
        n_a: Degree of A1.
        delay: d [samples].
        noise_std: σ of the measurement noise [mm].
        skip: Samples left out at the start.

    Returns:
        The information matrix [1/unit^2].
    """
    if not noise_std > 0.0:
        raise ConfigurationError("measurement noise sigma", noise_std, "> 0", unit="mm")
    psi = sensitivities(theta, u, n_a=n_a, delay=delay)[int(skip):]
    return np.asarray(psi.T @ psi / noise_std**2, dtype=np.float64)


@dataclass(frozen=True)
class OutputErrorFit:
    r"""Output-error estimate of the direct model with its asymptotic covariance.

    Attributes:
        theta: [a_1 .. a_nA, b_0 .. b_nB].
        covariance: :math:`\hat\sigma^2(\sum\psi\psi^T)^{-1}` of θ (offset marginalised).
        noise_std: :math:`\hat\sigma`, the residual standard deviation [mm].
        offset: c, the position the record starts from [mm].
        iterations: Gauss-Newton iterations run.
    """

    theta: tuple[float, ...]
    covariance: FloatArray
    noise_std: float
    offset: float
    iterations: int

    @property
    def std(self) -> FloatArray:
        """Standard deviations of θ (square roots of the covariance diagonal)."""
        return np.sqrt(np.diag(self.covariance))


def _residual_and_jacobian(theta: FloatArray, offset: float, u: FloatArray, y: FloatArray,
                           *, n_a: int, delay: int, skip: int) -> tuple[FloatArray, FloatArray]:
    """Residual y - c - G u and its sensitivity [psi, 1] over samples skip..N-1."""
    psi = sensitivities(theta, u, n_a=n_a, delay=delay)
    y0 = simulate_output(theta, u, n_a=n_a, delay=delay)
    residual = (y - offset - y0)[skip:]
    jac = np.column_stack([psi, np.ones(psi.shape[0])])[skip:]
    return residual, jac


def output_error_covariance(theta: ArrayLike, u: ArrayLike, y: ArrayLike, *, n_a: int,
                            delay: int, skip: int = DEFAULT_SKIP) -> OutputErrorFit:
    """Asymptotic covariance of θ from the record, at θ (the offset fitted by least squares).

    Args:
        theta: Estimate [a_1 .. a_nA, b_0 .. b_nB].
        u: Command [V].
        y: Measured position [mm].
        n_a: Degree of A1.
        delay: d [samples].
        skip: Samples left out at the start.

    Returns:
        The fit at θ (``iterations`` = 0).
    """
    th = np.asarray(theta, dtype=np.float64)
    u_arr, y_arr = _signals(u, y, skip=skip, n_parameters=th.size)
    y0 = simulate_output(th, u_arr, n_a=n_a, delay=delay)
    offset = float(np.mean((y_arr - y0)[skip:]))
    residual, jac = _residual_and_jacobian(th, offset, u_arr, y_arr, n_a=n_a, delay=delay,
                                           skip=skip)
    return _fit(th, offset, residual, jac, iterations=0)


def _signals(u: ArrayLike, y: ArrayLike, *, skip: int, n_parameters: int
             ) -> tuple[FloatArray, FloatArray]:
    """Checked float arrays u, y (same length, enough samples after ``skip``)."""
    u_arr = np.asarray(u, dtype=np.float64).reshape(-1)
    y_arr = np.asarray(y, dtype=np.float64).reshape(-1)
    if u_arr.size != y_arr.size:
        raise ConfigurationError("length of y", y_arr.size, u_arr.size,
                                 relation="differs from the length of u")
    needed = int(skip) + 10 * (n_parameters + 1)
    if u_arr.size < needed:
        raise ConfigurationError("number of samples N", u_arr.size, needed, relation="<",
                                 unit="samples")
    return u_arr, y_arr


def _fit(theta: FloatArray, offset: float, residual: FloatArray, jac: FloatArray, *,
         iterations: int) -> OutputErrorFit:
    """Covariance of θ from the residual and the Jacobian (offset marginalised)."""
    dof = max(residual.size - jac.shape[1], 1)
    sigma2 = float(residual @ residual) / dof
    full = sigma2 * np.linalg.inv(jac.T @ jac)
    n = theta.size
    return OutputErrorFit(theta=tuple(float(t) for t in theta),
                          covariance=np.asarray(full[:n, :n], dtype=np.float64),
                          noise_std=float(np.sqrt(sigma2)), offset=float(offset),
                          iterations=iterations)


def refine_output_error(theta: ArrayLike, u: ArrayLike, y: ArrayLike, *, n_a: int,
                        delay: int, skip: int = DEFAULT_SKIP, iterations: int = 20,
                        tolerance: float = 1e-10) -> OutputErrorFit:
    r"""Minimise :math:`\sum (y - c - G_\theta u)^2` by Gauss-Newton from θ (and c).

    Args:
        theta: Initial estimate (a CLOE-family estimate; it must make :math:`A_1` stable).
        u: Command [V].
        y: Measured position [mm].
        n_a: Degree of A1.
        delay: d [samples].
        skip: Samples left out at the start.
        iterations: Largest number of Gauss-Newton steps.
        tolerance: Stop when no step changes θ by more than this fraction of
            :math:`\|\theta\|_\infty`.

    Returns:
        The output-error estimate with its asymptotic covariance. A step that would not
        lower the criterion is halved (up to 10 times); the result is never worse than θ.
    """
    th = np.asarray(theta, dtype=np.float64).copy()
    u_arr, y_arr = _signals(u, y, skip=skip, n_parameters=th.size)
    offset = float(np.mean((y_arr - simulate_output(th, u_arr, n_a=n_a, delay=delay))[skip:]))
    residual, jac = _residual_and_jacobian(th, offset, u_arr, y_arr, n_a=n_a, delay=delay,
                                           skip=skip)
    cost = float(residual @ residual)
    done = 0
    for done in range(1, int(iterations) + 1):  # noqa: B007 - the count is reported
        step, *_ = np.linalg.lstsq(jac, residual, rcond=None)
        scale, improved = 1.0, False
        for _ in range(10):
            trial, trial_offset = th + scale * step[:-1], offset + scale * float(step[-1])
            if np.max(np.abs(np.roots(np.concatenate([[1.0], trial[:n_a]])))) < 1.0:
                res_t, jac_t = _residual_and_jacobian(trial, trial_offset, u_arr, y_arr,
                                                      n_a=n_a, delay=delay, skip=skip)
                if float(res_t @ res_t) <= cost:
                    improved = True
                    break
            scale *= 0.5
        if not improved:
            break
        change = float(np.max(np.abs(trial - th)) / max(float(np.max(np.abs(trial))), 1e-300))
        th, offset, residual, jac = trial, trial_offset, res_t, jac_t
        cost = float(residual @ residual)
        if change < tolerance:
            break
    return _fit(th, offset, residual, jac, iterations=done)
