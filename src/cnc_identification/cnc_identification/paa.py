r"""Parameter adaptation algorithm (PAA) of the CLOE family (thesis eqs. A-8 ... A-11).

With regressor (observation) vector :math:`\Phi(k)` and a priori prediction error
:math:`\varepsilon^\circ(k+1)`:

.. math::

    \hat\theta(k+1) = \hat\theta(k) + F(k)\Phi(k)\,\varepsilon(k+1)          \quad (A\text{-}8)

    F(k+1)^{-1} = \lambda_1(k) F(k)^{-1} + \lambda_2(k) \Phi(k)\Phi(k)^T,
    \quad 0 < \lambda_1(k) \le 1,\; 0 \le \lambda_2(k) < 2                    \quad (A\text{-}9)

    \varepsilon(k+1) = \frac{\varepsilon^\circ(k+1)}{1 + \Phi(k)^T F(k) \Phi(k)}
                                                                              \quad (A\text{-}10)

with :math:`F(0) = f_0 I`. Eq. A-9 is applied through the matrix inversion lemma,

.. math::

    F(k+1) = \frac{1}{\lambda_1(k)}\left[F(k) -
             \frac{F(k)\Phi(k)\Phi(k)^T F(k)}{\lambda_1(k)/\lambda_2(k)
             + \Phi(k)^T F(k)\Phi(k)}\right].

Gain profiles (:class:`GainProfile`, Landau et al. "Adaptive Control" section 3.2):

* **decreasing gain**: :math:`\lambda_1 = \lambda_2 = 1` (stationary plant, off-line);
* **constant forgetting**: :math:`\lambda_1 = \lambda_0 < 1`, :math:`\lambda_2 = 1`;
* **variable forgetting**: :math:`\lambda_1(k) = \lambda_0 \lambda_1(k-1) + 1 - \lambda_0`,
  :math:`\lambda_1(k) \to 1` (fast start, then decreasing gain), :math:`\lambda_2 = 1`;
* **constant trace**: decreasing gain until :math:`\mathrm{tr} F` reaches
  :math:`n\, t_F`, then :math:`\lambda_1(k) = \lambda_2(k)` chosen each sample so that
  :math:`\mathrm{tr} F(k+1) = \mathrm{tr} F(k) = n\, t_F`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from .errors import ConfigurationError

if TYPE_CHECKING:
    from .polynomials import FloatArray


class GainProfile(StrEnum):
    r"""Choice of :math:`\lambda_1(k), \lambda_2(k)` in eq. A-9."""

    DECREASING = "decreasing"
    CONSTANT_FORGETTING = "constant_forgetting"
    VARIABLE_FORGETTING = "variable_forgetting"
    CONSTANT_TRACE = "constant_trace"


@dataclass(frozen=True)
class AdaptationGain:
    r"""Adaptation gain settings of the PAA.

    Attributes:
        profile: The :math:`\lambda_1/\lambda_2` profile.
        initial_gain: :math:`f_0` in :math:`F(0) = f_0 I` (identification-domain units;
            the A.4 scaling makes every regressor entry O(0.1), so 1000 is "large").
        forgetting: :math:`\lambda_0` of the constant/variable forgetting profiles.
        initial_forgetting: :math:`\lambda_1(0)` of the variable forgetting profile.
        trace_per_parameter: :math:`t_F`, constant trace target per parameter.
    """

    profile: GainProfile = GainProfile.DECREASING
    initial_gain: float = 1000.0
    forgetting: float = 0.99
    initial_forgetting: float = 0.95
    trace_per_parameter: float = 1.0

    def __post_init__(self) -> None:
        """Check the admissible ranges of eq. A-9."""
        object.__setattr__(self, "profile", GainProfile(self.profile))
        if not self.initial_gain > 0.0:
            raise ConfigurationError("initial adaptation gain f0", self.initial_gain, "> 0")
        if not 0.0 < self.forgetting <= 1.0:
            raise ConfigurationError("forgetting factor lambda0", self.forgetting, "(0, 1]")
        if not 0.0 < self.initial_forgetting <= 1.0:
            raise ConfigurationError("initial forgetting factor lambda1(0)",
                                     self.initial_forgetting, "(0, 1]")
        if not self.trace_per_parameter > 0.0:
            raise ConfigurationError("constant trace per parameter", self.trace_per_parameter,
                                     "> 0")


class GainSchedule:
    r"""Mutable per-pass state: :math:`\lambda_1(k)` and the constant-trace phase.

    :meth:`coefficients` returns ``(c, l)`` such that the update of eq. A-9 reads
    :math:`F(k+1) = l\,[F(k) - c\, g g^T]` with :math:`g = F(k)\Phi(k)`.
    """

    __slots__ = ("_lam0", "_lam1", "_mode", "_reached", "_target")

    def __init__(self, gain: AdaptationGain, *, n_parameters: int) -> None:
        r"""Start the schedule at :math:`F(0) = f_0 I`, :math:`\lambda_1(0)`."""
        self._mode = gain.profile
        self._lam0 = gain.forgetting
        self._lam1 = (gain.initial_forgetting if gain.profile is GainProfile.VARIABLE_FORGETTING
                      else gain.forgetting)
        self._reached = False
        self._target = gain.trace_per_parameter * n_parameters

    @property
    def lambda1(self) -> float:
        r"""Current :math:`\lambda_1(k)` (1 for the decreasing gain)."""
        if self._mode is GainProfile.DECREASING:
            return 1.0
        return self._lam1

    def coefficients(
        self, gphi: float, gg: float = 0.0, trace: float = 0.0
    ) -> tuple[float, float]:
        r"""``(c, l)`` of one step of eq. A-9 (advances :math:`\lambda_1(k)`).

        Args:
            gphi: :math:`\Phi(k)^T F(k) \Phi(k)`.
            gg: :math:`g^T g = \Phi^T F^2 \Phi` (constant trace only).
            trace: :math:`\mathrm{tr} F(k)` of the actual matrix (constant trace only; using
                the matrix' own trace keeps rounding errors from compounding).

        Returns:
            The factors c and l of the rank-one update.
        """
        mode = self._mode
        if mode is GainProfile.DECREASING:
            return 1.0 / (1.0 + gphi), 1.0
        if mode is GainProfile.CONSTANT_TRACE:
            c = 1.0 / (1.0 + gphi)
            reduced = trace - c * gg
            if self._reached or reduced <= self._target:
                self._reached = True
                return c, self._target / reduced
            return c, 1.0
        lam = self._lam1
        if mode is GainProfile.VARIABLE_FORGETTING:
            self._lam1 = self._lam0 * lam + 1.0 - self._lam0
        return 1.0 / (lam + gphi), 1.0 / lam

    @property
    def lambda_profile_is_decreasing(self) -> bool:
        """Whether the profile is the plain decreasing gain (the kernels' fast path)."""
        return self._mode is GainProfile.DECREASING

    @property
    def needs_trace(self) -> bool:
        """Whether :meth:`coefficients` needs ``gg`` and ``trace``."""
        return self._mode is GainProfile.CONSTANT_TRACE


def update_gain(
    gain_matrix: FloatArray, g: FloatArray, *, c: float, scale: float
) -> FloatArray:
    r"""Rank-one update :math:`F(k+1) = l\,[F(k) - c\, g g^T]` (eq. A-9).

    Args:
        gain_matrix: F(k), n x n.
        g: :math:`F(k)\Phi(k)`.
        c: Factor of the rank-one term, :math:`1/(\lambda_1/\lambda_2 + \Phi^T F \Phi)`.
        scale: Factor l = :math:`1/\lambda_1` (1 for the decreasing gain).

    Returns:
        F(k+1) (a new array).
    """
    out = gain_matrix - np.multiply.outer(g, g * c)
    if scale != 1.0:
        out *= scale
    return out


def paa_step(
    theta: FloatArray,
    gain_matrix: FloatArray,
    phi: FloatArray,
    error_a_priori: float,
    *,
    schedule: GainSchedule,
) -> tuple[FloatArray, FloatArray, float]:
    r"""One step of eqs. A-8 ... A-10 (the estimators inline exactly the same algebra).

    Args:
        theta: :math:`\hat\theta(k)`.
        gain_matrix: F(k).
        phi: :math:`\Phi(k)`.
        error_a_priori: :math:`\varepsilon^\circ(k+1)`.
        schedule: The :math:`\lambda` schedule (advanced by one step).

    Returns:
        :math:`(\hat\theta(k+1), F(k+1), \varepsilon(k+1))`.
    """
    g = gain_matrix @ phi
    gphi = float(g @ phi)
    error = error_a_priori / (1.0 + gphi)
    if schedule.needs_trace:
        c, scale = schedule.coefficients(gphi, float(g @ g), float(np.trace(gain_matrix)))
    else:
        c, scale = schedule.coefficients(gphi)
    return theta + g * error, update_gain(gain_matrix, g, c=c, scale=scale), error
