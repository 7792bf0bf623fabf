"""Linear part of the physical axis and its exact sampled (ZOH) model.

The model is that of :mod:`cnc_sim_plant.physical`; here friction other than the viscous part
and the torque limit are left out, and the state-space parts are discretised exactly with
matrix exponentials (also used by the simulation of :class:`cnc_sim_plant.physical.
PhysicalAxis`).

Fit to Table A.2 (:func:`cnc_sim_plant.physical_fit.fit_physical_to_model`). The table
model is y/u = q^-3 B/A with A = A1 (1 - q^-1) and second-order A1:

1. Analytic. The roots of A1 are complex pairs; s = ln(z)/Ts gives s = -686 +/- 657j 1/s
   (X: wn = 950 rad/s = 151 Hz, zeta = 0.722) and s = -1088 +/- 666j 1/s (Y: wn = 1276 rad/s =
   203 Hz, zeta = 0.853); Kv = B(1)/(A1(1) Ts) = 25.497 (X), 23.378 (Y) mm/s/V; the
   low-frequency group delay of q^-3 B/A1 minus Ts and 2 zeta/wn gives tau = 1.61 ms (both).
   A second-order loop with a zero, Kv wn^2 (1 + Tz s) e^{-s tau}/(s (s^2 + 2 zeta wn s +
   wn^2)), reproduces the table almost exactly (0.05 %, Y 3e-5 %) only with Tz < 0, i.e. a
   right-half-plane zero at +7.9e3 (X) / +4.3e3 (Y) rad/s: the table holds more
   high-frequency lag than a pure delay. A textbook drive (beta = 1, Tc = 0) with a
   physically small damping (b/J <= 10 1/s) cannot match it (best 2.4 % / 1.8 deg X,
   0.64 % / 0.45 deg Y): its PI zero -Ki/Kp lies near the loop poles and is not in the table.
   With a torque lag added, the PI zero at -1/Tvi leaves a slow pole-zero doublet that the
   table does not have either, unless Tvi > 0.2 s or the zero cancels a mechanical pole
   b/J = 1/Tvi (b some 100x too large for a current-driven motor).
2. Physical structure. The torque lag Tc supplies the extra lag (it makes the loop
   second-order: wn^2 = Kp/(J Tc), 2 zeta wn = 1/Tc), and the setpoint weight beta cancels
   the PI doublet (beta = 1 + b/Kp - J/(Kp Tvi) to first order), leaving
   Kv e^{-s tau} wn^2/(s (s^2 + 2 zeta wn s + wn^2)). Starting from these values,
   ``scipy.optimize.least_squares`` refines (Kp, beta, Tc, tau) on the relative complex
   error of the exact sampled frequency response, 0.5..100 Hz; g = 2 pi Kv/p keeps the DC
   velocity gain exact.

Error of the sampled linear model against Table A.2 (``scipy.signal.freqz``), 0.5..100 Hz:
X 0.078 % / 0.011 deg, Y 0.064 % / 0.023 deg (the tolerance is 0.5 % / 0.5 deg); step of
1 V: at most 0.29 um (X) / 0.18 um (Y) off ``scipy.signal.lfilter`` of the table. Above 100 Hz
the two models part: at 150 Hz 1.5 % / 0.35 deg (X), 0.56 % / 0.43 deg (Y), at 250 Hz
7 % / 8 deg (X). The sampled physical model is of order 4 (the cancelled PI doublet leaves a
pole and a zero at z = 0.888 (X), 0.892 (Y)) and, with tau < 2 Ts, has a small q^-2 term.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
import scipy.linalg
import scipy.signal

if TYPE_CHECKING:
    from cnc_sim_plant.physical_params import PhysicalAxisParams

__all__ = [
    "ComplexArray",
    "FloatArray",
    "frequency_response",
    "linear_discrete_model",
    "saturated_system",
    "slip_system",
    "split_delay",
    "stick_system",
    "two_piece_map",
    "zoh",
]

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]


def slip_system(params: PhysicalAxisParams) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Linear part while sliding, states (omega, xi, T, y), inputs u_d (V) and F (N m).

    Returns:
        ``(A, B_u, B_f)`` of x' = A x + B_u u_d + B_f F.
    """
    j, b, kp, ki = params.inertia, params.total_damping, params.velocity_kp, params.integral_gain
    g, beta, tc = params.velocity_gain, params.setpoint_weight, params.torque_lag
    a = np.array(
        [
            [-b / j, 0.0, 1.0 / j, 0.0],
            [-1.0, 0.0, 0.0, 0.0],
            [-kp / tc, ki / tc, -1.0 / tc, 0.0],
            [params.mm_per_rad, 0.0, 0.0, 0.0],
        ]
    )
    b_u = np.array([0.0, g, kp * beta * g / tc, 0.0])
    b_f = np.array([-1.0 / j, 0.0, 0.0, 0.0])
    return a, b_u, b_f


def stick_system(params: PhysicalAxisParams) -> tuple[FloatArray, FloatArray]:
    """Linear part while stuck (omega = 0), states (xi, T), input u_d (V)."""
    kp, ki, tc = params.velocity_kp, params.integral_gain, params.torque_lag
    g, beta = params.velocity_gain, params.setpoint_weight
    a = np.array([[0.0, 0.0], [ki / tc, -1.0 / tc]])
    b_u = np.array([g, kp * beta * g / tc])
    return a, b_u


def saturated_system(params: PhysicalAxisParams) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Linear part with a saturated torque command, states (omega, T, y), inputs T_sat, F."""
    j, b, tc = params.inertia, params.total_damping, params.torque_lag
    a = np.array([[-b / j, 1.0 / j, 0.0], [0.0, -1.0 / tc, 0.0], [params.mm_per_rad, 0.0, 0.0]])
    return a, np.array([0.0, 1.0 / tc, 0.0]), np.array([-1.0 / j, 0.0, 0.0])


def zoh(a: FloatArray, b: FloatArray, duration: float) -> tuple[FloatArray, FloatArray]:
    """Exact discretisation over ``duration`` s: (e^{A t}, integral_0^t e^{A s} ds B)."""
    n = a.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = a * duration
    aug[:n, n] = b * duration
    e = scipy.linalg.expm(aug)
    return e[:n, :n], e[:n, n]


def two_piece_map(
    a: FloatArray, b: FloatArray, duration: float, switch: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Exact map over [0, duration) with input u_a on [0, switch) and u_b afterwards.

    Returns:
        ``(Phi, G_a, G_b)`` with x(duration) = Phi x(0) + G_a u_a + G_b u_b.
    """
    switch = min(max(switch, 0.0), duration)
    phi_rest, g_b = zoh(a, b, duration - switch)
    _, g_first = zoh(a, b, switch)
    phi, _ = zoh(a, b, duration)
    return phi, phi_rest @ g_first, g_b


def split_delay(delay: float, sample_time: float) -> tuple[int, float]:
    """Split tau = n Ts + eps (0 <= eps < Ts); returns (n, eps), eps rounded to 1e-12 s."""
    n = math.floor(delay / sample_time + 1e-9)
    eps = delay - n * sample_time
    if eps < 1e-12:
        eps = 0.0
    return n, eps


def _sampled_slip_model(
    params: PhysicalAxisParams, sample_time: float
) -> tuple[FloatArray, FloatArray, FloatArray, int]:
    """Sampled linear model x(k+1) = Phi x(k) + G_a u(k-n-1) + G_b u(k-n), y = x[3].

    Returns:
        ``(Phi, G_a, G_b, n)``; friction other than the viscous part is ignored.
    """
    n, eps = split_delay(params.delay, sample_time)
    a, b_u, _ = slip_system(params)
    phi, g_a, g_b = two_piece_map(a, b_u, sample_time, eps)
    return phi, g_a, g_b, n


def linear_discrete_model(
    params: PhysicalAxisParams, sample_time: float
) -> tuple[FloatArray, FloatArray]:
    """Exact sampled (ZOH) linear model y/u = B(q^-1)/A(q^-1) of the physical axis.

    Coulomb, breakaway and Stribeck friction and the torque limit are left out; the
    viscous friction is part of the linear model.

    Args:
        params: Physical parameters.
        sample_time: Sample period Ts, s.

    Returns:
        ``(b, a)``: coefficients of q^0, q^-1, ... of B (the delay is included as leading
        zeros) and of A (a[0] = 1; A contains the integrator 1 - q^-1), for u in V and y in mm.
    """
    phi, g_a, g_b, n = _sampled_slip_model(params, sample_time)
    c = np.array([[0.0, 0.0, 0.0, 1.0]])
    num_a, den = scipy.signal.ss2tf(phi, g_a[:, None], c, np.zeros((1, 1)))
    num_b, _ = scipy.signal.ss2tf(phi, g_b[:, None], c, np.zeros((1, 1)))
    order = phi.shape[0]
    b = np.zeros(n + order + 2)
    b[n : n + order + 1] += num_b[0]
    b[n + 1 : n + order + 2] += num_a[0]
    return b, np.asarray(den, dtype=np.float64)


def frequency_response(
    params: PhysicalAxisParams, sample_time: float, frequencies: npt.ArrayLike
) -> ComplexArray:
    """Exact frequency response y/u of the sampled linear physical model.

    Args:
        params: Physical parameters (friction other than viscous ignored).
        sample_time: Sample period Ts, s.
        frequencies: Frequencies, Hz (below the Nyquist frequency).

    Returns:
        Complex response in mm/V at each frequency (same convention as
        ``scipy.signal.freqz(b, a, worN=frequencies, fs=1/Ts)``).
    """
    phi, g_a, g_b, n = _sampled_slip_model(params, sample_time)
    z = np.exp(2j * np.pi * np.asarray(frequencies, dtype=np.float64) * sample_time)
    eye = np.eye(phi.shape[0])
    lhs = z[:, None, None] * eye[None, :, :] - phi[None, :, :]
    rhs = g_b[None, :] * z[:, None] ** (-n) + g_a[None, :] * z[:, None] ** (-n - 1)
    x = np.linalg.solve(lhs, rhs[:, :, None])[:, :, 0]
    return np.asarray(x[:, 3], dtype=np.complex128)
