r"""Validation of closed-loop models (thesis section A.5, Table A.1).

The estimated model :math:`(\hat A_1, \hat B_1, d)` is frozen and the closed-loop predictor
is simulated on the training data with the known (equivalent) controller,

.. math::

    \hat P(q^{-1})\, \hat z(k) = q^{-d}\hat B_1(q^{-1})\, v(k), \qquad
    \hat P = \hat A_1 S + q^{-d}\hat B_1 R, \qquad
    \varepsilon_{CL}(k) = z(k) - \hat z(k),

started from the measured history. The uncorrelation test then uses

.. math::

    R(0) = \frac1N \sum_{k=1}^{N} \varepsilon_{CL}^2(k), \qquad
    R(i) = \frac1N \sum_{k=1}^{N} \varepsilon_{CL}(k)\,\hat z(k-i),

    R_N(i) = \frac{R(i)}{\left[\frac1N\sum \hat z^2(k)\;
             \frac1N\sum \varepsilon_{CL}^2(k)\right]^{1/2}},
    \qquad i = 1 \dots i_{max} = \max(n_A, n_B + d),

and a model is validated when :math:`|R_N(i)| \le \beta/\sqrt N` for every
:math:`i \ge 1` (eq. A-3 of A.5; :math:`\beta = 2.17` is the 97 % confidence level).
Candidates are ranked as in Table A.1: lowest :math:`\max_i |R_N(i)|`, then lowest R(0).

Everything is in the identification domain (z in V after the alpha scaling), as in the
thesis; the equivalent position error :math:`y - \hat y = \sum \varepsilon_{CL} / \alpha`
[mm] is reported as well. The test is statistical: on noise-free data
:math:`\varepsilon_{CL}` is only the deterministic convergence residual and
:math:`R_N` is not meaningful (exact models may "fail" it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy import signal

from .errors import ConfigurationError, PredictorDivergedError
from .polynomials import FloatArray, closed_loop_polynomial, max_root_magnitude, poly_shift

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import ArrayLike

    from .preprocess import IdentificationData

#: 97 % confidence level of the uncorrelation test.
BETA_97 = 2.17


@dataclass(frozen=True)
class ValidationResult:
    r"""Statistics of the uncorrelation test.

    Attributes:
        r0: R(0), mean square closed-loop output error [V^2, identification domain].
        rn: :math:`R_N(1) \dots R_N(i_{max})`.
        rn_max: :math:`\max_i |R_N(i)|`.
        threshold: :math:`\beta / \sqrt N`.
        passed: Whether :math:`\max_i |R_N(i)|` <= threshold.
        n_samples: N (samples used by the statistics).
        rms_position_error: RMS of the closed-loop position error :math:`y - \hat y` [mm].
    """

    r0: float
    rn: tuple[float, ...]
    rn_max: float
    threshold: float
    passed: bool
    n_samples: int
    rms_position_error: float = float("nan")

    @property
    def sort_key(self) -> tuple[float, float]:
        """Ranking key of Table A.1: (max |R_N|, R(0))."""
        return (self.rn_max, self.r0)


def validation_lags(orders: tuple[int, int], delay: int) -> int:
    r""":math:`i_{max} = \max(n_A, n_B + d)`."""
    return max(int(orders[0]), int(orders[1]) + int(delay))


def closed_loop_prediction(
    data: IdentificationData, *, a1: ArrayLike, b1: ArrayLike, delay: int
) -> tuple[FloatArray, int]:
    r"""Simulate the frozen closed-loop predictor of the identification loop.

    The loop :math:`A_1 \hat z = q^{-d}\hat B_1 \hat u`,
    :math:`S(1-q^{-1})\hat u = v - R'\hat z` is simulated in its *summed* form
    (:math:`p = \sum z`, the scaled position) so that the controller's integrator state,
    which :math:`(1 - q^{-1})` removes from v, is taken from the measured data:

    .. math::

        W(k) = S\,u(k) + R'\,p(k) \;(= T r + \mathrm{const}), \qquad
        \hat P\,\hat p = q^{-d}\hat B_1 W, \qquad \hat z = (1 - q^{-1})\hat p,

    with W from the measured u, p only for the initial state and
    :math:`W(k) = W(k-1) + v(k)` afterwards, started from the measured p (the same
    characteristic polynomial
    :math:`\hat P = \hat A_1 S' + q^{-d}\hat B_1 R'`). Starting the differenced equation
    :math:`\hat P \hat z = q^{-d}\hat B_1 v` from noisy measured values instead would leave
    a permanent position offset (the integral of its initial transient).

    Args:
        data: Pre-processed data (provides u, z and the controllers).
        a1: :math:`\hat A_1` (monic).
        b1: :math:`\hat B_1`.
        delay: d [samples].

    Returns:
        (z_hat, first): the prediction (equal to the measured z before ``first``) and the
        index of the first predicted sample.

    Raises:
        PredictorDivergedError: :math:`\hat P` has roots on or outside the unit circle.
    """
    ctrl = data.controller
    p_hat = closed_loop_polynomial(a1, b=b1, delay=delay, r=ctrl.r, s=ctrl.s)
    radius = max_root_magnitude(p_hat)
    if radius >= 1.0:
        raise PredictorDivergedError(
            "spectral radius of the estimated closed-loop polynomial P_hat", radius, 1.0,
            hint="the closed-loop predictor diverges")
    num = poly_shift(b1, delay)
    s_orig = np.asarray(data.original_controller.s)
    # First predicted sample: enough history for the initial state (same as the estimators).
    first = max(p_hat.size - 1, num.size - 1 + max(s_orig.size, len(ctrl.r)) - 1, 1)
    z = np.asarray(data.z)
    if z.size <= first + 1:
        raise ConfigurationError("number of samples N", int(z.size), first + 2,
                                 relation="is below the minimum")
    position = np.cumsum(z)
    drive = (signal.lfilter(s_orig, [1.0], np.asarray(data.u)[:first])
             + signal.lfilter(np.asarray(ctrl.r), [1.0], position[:first]))
    # After the initial state only the excitation v = (1 - q^-1) W enters (never z).
    drive = np.concatenate([drive, drive[-1] + np.cumsum(np.asarray(data.v)[first:])])
    zi = signal.lfiltic(num, p_hat, y=position[first - 1::-1], x=drive[first - 1::-1])
    predicted, _ = signal.lfilter(num, p_hat, drive[first:], zi=zi)
    p_full = np.concatenate([position[:first], np.asarray(predicted, dtype=np.float64)])
    out = np.concatenate([z[:first], np.diff(p_full)[first - 1:]])
    return out, first


def cross_correlation_test(
    error: ArrayLike, prediction: ArrayLike, *, max_lag: int, beta: float = BETA_97
) -> ValidationResult:
    r"""R(0), :math:`R_N(i)` for i = 1..max_lag and the test :math:`|R_N| \le \beta/\sqrt N`.

    Args:
        error: :math:`\varepsilon_{CL}(k)`.
        prediction: :math:`\hat z(k)` (same length).
        max_lag: :math:`i_{max}` >= 1.
        beta: Confidence coefficient (2.17 for 97 %).

    Returns:
        The statistics (``rms_position_error`` left as NaN).
    """
    eps = np.asarray(error, dtype=np.float64)
    pred = np.asarray(prediction, dtype=np.float64)
    n = int(eps.size)
    if max_lag < 1 or n <= max_lag:
        raise ConfigurationError("maximum lag i_max", max_lag, f"1..{n - 1}")
    r0 = float(np.mean(eps**2))
    norm = float(np.sqrt(np.mean(pred**2) * r0))
    r = np.array([np.dot(eps[i:], pred[: n - i]) / n for i in range(1, max_lag + 1)])
    rn = r / norm if norm > 0.0 else np.zeros_like(r)
    rn_max = float(np.max(np.abs(rn)))
    threshold = beta / np.sqrt(n)
    return ValidationResult(r0=r0, rn=tuple(float(x) for x in rn), rn_max=rn_max,
                            threshold=float(threshold), passed=bool(rn_max <= threshold),
                            n_samples=n)


def validate(
    data: IdentificationData,
    *,
    a1: Sequence[float],
    b1: Sequence[float],
    delay: int,
    max_lag: int | None = None,
    beta: float = BETA_97,
) -> ValidationResult:
    r"""Closed-loop validation of a frozen model on the data (section A.5).

    Args:
        data: Pre-processed data.
        a1: :math:`\hat A_1` (monic).
        b1: :math:`\hat B_1` (identification domain).
        delay: d [samples].
        max_lag: :math:`i_{max}`; :math:`\max(n_A, n_B + d)` if None.
        beta: Confidence coefficient.

    Returns:
        The statistics, including the RMS position error [mm].
    """
    lags = validation_lags((len(a1) - 1, len(b1) - 1), delay) if max_lag is None else max_lag
    predicted, first = closed_loop_prediction(data, a1=a1, b1=b1, delay=delay)
    eps = np.asarray(data.z)[first:] - predicted[first:]
    result = cross_correlation_test(eps, predicted[first:], max_lag=lags, beta=beta)
    position_error = np.cumsum(eps) / data.alpha
    rms = float(np.sqrt(np.mean(position_error**2)))
    return ValidationResult(r0=result.r0, rn=result.rn, rn_max=result.rn_max,
                            threshold=result.threshold, passed=result.passed,
                            n_samples=result.n_samples, rms_position_error=rms)
