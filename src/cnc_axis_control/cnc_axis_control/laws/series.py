"""Series algebra of the model-based laws: the P closed loop and its Taylor coefficients.

The closed loop of an axis model y/u = q^-d B/A under P control u = Kp (r - y) is

    Gcl(q^-1) = q^-d Kp B / Acl,        Acl = A + q^-d Kp B                      (1)

(thesis ch. 3, §6.2; Appendix A: "the closed loop model of the axial drive can be easily
derived from the open loop model"). Evaluated on z = e^{sT} a discrete transfer function is an
analytic function of s near s = 0, so it has a Taylor series

    H(e^{sT}) = sum_i h_i s^i,                                                    (2)

and for a smooth reference r(t) the filtered signal is H r = sum_i h_i r^(i)(t) (the classical
*generalized error coefficients*, e.g. Dorf & Bishop, *Modern Control Systems*). For the
tracking error E = 1 - Gcl the first coefficient is 1/K with the loop gain K = Kp Kv (a ramp
lags by v/K), and the coefficients of 1/Gcl give the reference correction that makes the loop
track r exactly up to the truncation order (TSEEC, :mod:`cnc_axis_control.laws.tseec`).

Each polynomial P(q^-1) = sum_k p_k q^-k with a shift q^m becomes, with sigma = sT,

    e^{m sigma} P(e^{sigma}) = sum_j sigma^j / j! sum_k p_k (m - k)^j,            (3)

and quotients and logarithms of such series follow from the usual power-series recurrences.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from cnc_axis_control.model import AxisModel

__all__ = [
    "closed_loop",
    "error_coefficients",
    "inverse_coefficients",
    "log_series",
    "plant_inverse_coefficients",
    "radial_curvature",
    "series_of",
    "series_quotient",
    "to_time_units",
    "trimmed",
]


def trimmed(coefficients: npt.ArrayLike) -> np.ndarray:
    """Return ``coefficients`` without trailing zeros (at least one coefficient)."""
    values = np.asarray(coefficients, dtype=float)
    nonzero = np.nonzero(values)[0]
    return values[: int(nonzero[-1]) + 1] if nonzero.size else values[:1]


def closed_loop(model: AxisModel, kp: float) -> tuple[np.ndarray, np.ndarray]:
    """Return (num, den) of Gcl = q^-d Kp B / (A + q^-d Kp B), coefficients of q^0, q^-1, ...

    Args:
        model: Open-loop axis model.
        kp: Proportional gain, V/mm.

    Returns:
        ``num`` (with d leading zeros) and monic ``den`` of equal length.
    """
    tf = model.tf.trimmed()
    den = tf.closed_loop_polynomial(r=(kp,))  # A + q^-d Kp B
    num = np.zeros(den.size)
    num[tf.delay : tf.delay + len(tf.b)] = kp * np.asarray(tf.b)
    return num, den


def series_of(poly: npt.ArrayLike, order: int, *, shift: int = 0) -> np.ndarray:
    """Return the Taylor coefficients in sigma = sT of q^shift P(q^-1) at q = e^sigma, eq. (3)."""
    p = np.asarray(poly, dtype=float)
    powers = float(shift) - np.arange(p.size)
    return np.array([float(np.sum(p * powers**j)) / math.factorial(j) for j in range(order + 1)])


def series_quotient(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """Return the power series num/den (same length; den[0] != 0)."""
    out = np.zeros(len(num))
    for i in range(len(num)):
        out[i] = (num[i] - float(np.dot(out[:i], den[i:0:-1]))) / den[0]
    return out


def log_series(series: np.ndarray) -> np.ndarray:
    """Return the power series of log(series) (series[0] must be 1)."""
    out = np.zeros(len(series))
    for n in range(1, len(series)):
        acc = sum(k * out[k] * series[n - k] for k in range(1, n))
        out[n] = series[n] - acc / n
    return out


def to_time_units(sigma_coefficients: np.ndarray, ts: float) -> np.ndarray:
    """Convert coefficients of sigma^i = (sT)^i to coefficients of s^i (units s^i)."""
    return np.asarray(sigma_coefficients * ts ** np.arange(len(sigma_coefficients)))


def inverse_coefficients(model: AxisModel, kp: float, order: int) -> np.ndarray:
    """Return phi_0..phi_order (s^i) with 1/Gcl(e^{sT}) = sum_i phi_i s^i; phi_0 = 1."""
    num, den = closed_loop(model, kp)
    sigma = series_quotient(series_of(den, order), series_of(num, order))
    return to_time_units(sigma, model.ts)


def plant_inverse_coefficients(model: AxisModel, order: int) -> np.ndarray:
    """Return psi_0..psi_order (s^i) with 1/G(e^{sT}) = sum_i psi_i s^i, G = q^-d B/A.

    The steady command that makes the axis follow a smooth path y(t) is
    u = sum_i psi_i y^(i)(t); psi_0 = 0 for an integrating axis and psi_1 = 1/Kv.
    """
    num = series_of(model.a, order, shift=model.delay)
    sigma = series_quotient(num, series_of(trimmed(model.b), order))
    return to_time_units(sigma, model.ts)


def error_coefficients(model: AxisModel, kp: float, order: int) -> np.ndarray:
    """Return eps_0..eps_order (s^i) of the tracking error 1 - Gcl(e^{sT}); eps_1 = 1/K."""
    num, den = closed_loop(model, kp)
    ratio = series_quotient(series_of(num, order), series_of(den, order))
    ratio[0] -= 1.0
    return to_time_units(-ratio, model.ts)


def radial_curvature(model: AxisModel, kp: float) -> float:
    """Return c0 (s^2) with 1/|Gcl(j w)| = 1 + c0 w^2 + O(w^4).

    ln(1/Gcl(e^{sT})) = sum_i l_i s^i has a real part -l_2 w^2 + l_4 w^4 - ... on s = j w,
    so c0 = -l_2 (thesis §4.5.3: the radial error of a circle is R (1 - |Gcl(j w)|)).
    """
    num, den = closed_loop(model, kp)
    inverse = series_quotient(series_of(den, 4), series_of(num, 4))
    return float(-to_time_units(log_series(inverse), model.ts)[2])
