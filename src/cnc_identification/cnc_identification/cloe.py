r"""Closed-loop output-error identification: CLOE, F-CLOE, AF-CLOE, X-CLOE (section A.3).

Landau & Karimi, "Recursive algorithms for identification in closed loop: a unified
approach and evaluation", Automatica 33(8), 1997; Landau, Lozano, M'Saad, Karimi,
"Adaptive Control", ch. 9. Everything here runs in the identification domain of
:mod:`.preprocess`: plant :math:`A_1 z = q^{-d} B_1 u` (z the scaled output variation),
loop :math:`S u = v - R z` with the *equivalent* controller (R/alpha, S(1-q^-1)).

**Plant model and parameters** (here :math:`B_1 = b_0 + \dots + b_{n_B} q^{-n_B}` sits
behind the delay d >= 1, as in Table A.2):

.. math::

    z(k+1) = \theta^T \phi_0(k), \quad
    \theta^T = [a_1 \dots a_{n_A},\; b_0 \dots b_{n_B}]                      \quad (A\text{-}12)

with :math:`\phi_0(k)` the regressor (A-13) built from the true, noise-free z and u.

**Closed-loop predictor** (eqs. A-3 ... A-5): it runs the known controller on the
*predicted* output, never the measured one,

.. math::

    \hat z^\circ(k+1) = \hat\theta(k)^T \phi(k), \qquad
    \hat z(k+1) = \hat\theta(k+1)^T \phi(k),

    \phi(k)^T = [-\hat z(k) \dots -\hat z(k-n_A+1),\;
                 \hat u(k+1-d) \dots \hat u(k+1-d-n_B)]                      \quad (A\text{-}13)

    S(q^{-1})\, \hat u(k) = v(k) - R(q^{-1})\, \hat z(k)                      \quad (A\text{-}5)

with the closed-loop output errors :math:`\varepsilon^\circ_{CL}(k+1) = z(k+1) - \hat
z^\circ(k+1)` (A-6) and :math:`\varepsilon_{CL}(k+1) = z(k+1) - \hat z(k+1)` (A-7), and the
PAA of :mod:`.paa` (A-8 ... A-11). The methods differ in the observation vector:

* **CLOE**: :math:`\Phi(k) = \phi(k)` (eq. A-11). Converges if
  :math:`S/P - \lambda_2/2` is strictly positive real (A-14), with
  :math:`P = A S + q^{-d} B R` (A-15).
* **F-CLOE**: :math:`\Phi(k) = \frac{S}{\hat P}\phi(k)` with a *fixed* estimate
  :math:`\hat P = \hat A S + q^{-d}\hat B R` (A-16, A-17), which relaxes the SPR condition
  to :math:`\hat P / P - \lambda_2/2`. Here :math:`\hat P` is frozen during a pass and
  computed from the estimate available when the pass starts (pass 1: the initial estimate,
  by default zero, i.e. :math:`\hat P = S` and pass 1 is a CLOE pass, as Landau & Karimi
  recommend for obtaining :math:`\hat P`; later passes: the previous pass' estimate).
* **AF-CLOE**: the same filter with :math:`\hat P(k) = \hat A(k) S + q^{-d}\hat B(k) R`
  recomputed from the current estimate at every sample (A-18, A-19).
* **X-CLOE**: ARMAX noise :math:`A y = q^{-d}B u + C e` (A-20); the predictor and the
  regressor are extended with the filtered closed-loop error (A-22 ... A-29), and
  :math:`\hat u` is computed from this extended :math:`\hat z` (A-24)

  .. math::

      \hat z^\circ(k+1) = \hat\theta_e(k)^T\phi_e(k), \quad
      \phi_e(k)^T = [\phi(k)^T, \varepsilon_{CLf}(k) \dots \varepsilon_{CLf}(k-n_H+1)],
      \quad \varepsilon_{CLf} = \varepsilon_{CL} / S,

  with :math:`\hat\theta_e^T = [\hat\theta^T, h_1 \dots h_{n_H}]`,
  :math:`\Phi = \phi_e` (A-30); the h are a by-product (not part of the plant model).
  In the identification domain :math:`S' = S(1 - q^{-1})`, so :math:`\varepsilon_{CLf}` is
  the (scaled) closed-loop *position* error. By default :math:`n_H = \deg \hat P`
  (:func:`default_noise_order`). Measurement noise on y makes the identification-domain
  C equal to :math:`A_1 (1 - q^{-1})`, with a zero on the unit circle, which violates the
  X-CLOE convergence condition (1/C - λ2/2 strictly positive real): X-CLOE is then slow
  and less accurate than F-CLOE/AF-CLOE, as the thesis found (Table A.1).

Filtering is implemented on the two scalar signals :math:`-\hat z` and :math:`\hat u`
whose delayed copies make up :math:`\phi`, i.e. :math:`\Phi(k)` is assembled from the
histories of :math:`\frac{S}{\hat P}(-\hat z)` and :math:`\frac{S}{\hat P}\hat u`
(exact for F-CLOE; the usual slowly-time-varying approximation for AF-CLOE).

**Passes.** The data can be swept several times; each pass restarts the predictor from
the measured data and the PAA from the previous estimate. Pass 1 starts from
:math:`F(0) = f_0 I`; later passes re-initialise F according to :class:`GainReset`
(default: :math:`\kappa F_{end}` of the previous pass, κ = 10). Sweeping stops when the
largest parameter change of a pass, relative to :math:`\|\hat\theta\|_\infty`, falls
below ``tolerance``.

**Cost.** The per-sample loop is plain Python floats in short lists plus three small
numpy operations for the n x n gain (about 5.5 µs per sample for CLOE with 5
parameters, 7 µs for F-CLOE, 9 µs for AF-CLOE; 22-35 ms per 4000-sample pass);
:func:`least_squares_arx` is vectorised.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from operator import mul
from typing import TYPE_CHECKING, Any

import numpy as np

from . import cloe_kernel
from .errors import (
    ConfigurationError,
    DataTooShortError,
    PredictorDivergedError,
    UnstableEstimateError,
)
from .paa import AdaptationGain, GainProfile, GainSchedule, update_gain
from .polynomials import FloatArray, closed_loop_polynomial, max_root_magnitude

if TYPE_CHECKING:
    from collections.abc import Sequence

    from .preprocess import IdentificationData

#: Minimum number of samples per estimated parameter.
MIN_SAMPLES_PER_PARAMETER = 50
#: The predictor is declared diverged when |z_hat| exceeds this multiple of max |z|.
DIVERGENCE_FACTOR = 1.0e3


class Method(StrEnum):
    """Closed-loop output-error method (Table A.1)."""

    CLOE = "cloe"
    FCLOE = "fcloe"
    AFCLOE = "afcloe"
    XCLOE = "xcloe"


ALL_METHODS: tuple[Method, ...] = (Method.CLOE, Method.FCLOE, Method.AFCLOE, Method.XCLOE)


@dataclass(frozen=True)
class Estimate:
    r"""Result of one estimator run, in the identification domain.

    Attributes:
        method: "cloe", "fcloe", "afcloe", "xcloe" or "ls".
        orders: (nA, nB): degree of :math:`A_1` and of :math:`B_1`.
        delay: Delay d [samples].
        theta: :math:`[a_1 \dots a_{n_A}, b_0 \dots b_{n_B}]` of :math:`A_1, B_1`.
        noise: X-CLOE noise-model parameters :math:`h_1 \dots h_{n_H}` (else empty).
        passes: Passes over the data that were run.
        change: Largest relative parameter change over the last pass.
        converged: Whether ``change`` fell below the tolerance.
        history: Estimate after each pass (plant parameters only).
    """

    method: str
    orders: tuple[int, int]
    delay: int
    theta: tuple[float, ...]
    noise: tuple[float, ...] = ()
    passes: int = 0
    change: float = float("nan")
    converged: bool = False
    history: tuple[tuple[float, ...], ...] = ()

    @property
    def a1(self) -> tuple[float, ...]:
        r""":math:`A_1 = (1, a_1, \dots, a_{n_A})`."""
        return (1.0, *self.theta[: self.orders[0]])

    @property
    def b1(self) -> tuple[float, ...]:
        r""":math:`B_1 = (b_0, \dots, b_{n_B})` (identification domain, scaled by alpha)."""
        return self.theta[self.orders[0]:]


@dataclass(frozen=True)
class _Layout:
    """Sizes of the regressor: nA, nB (degree), d, nH."""

    n_a: int
    n_b: int
    delay: int
    n_h: int = 0

    @property
    def n_plant(self) -> int:
        """Number of plant parameters nA + nB + 1."""
        return self.n_a + self.n_b + 1

    @property
    def n(self) -> int:
        """Total number of adapted parameters."""
        return self.n_plant + self.n_h


@dataclass(frozen=True, eq=False)
class _Filter:
    r"""Observation filter :math:`\mathrm{num}/\hat P` of F-CLOE / AF-CLOE.

    ``mode`` 0: no filter (CLOE, X-CLOE); 1: fixed :math:`\hat P` (F-CLOE); 2: adaptive,
    :math:`\hat P(\theta) = P_c + M\theta` (AF-CLOE; P is affine in θ).
    """

    mode: int
    num: tuple[float, ...] = (1.0,)
    p_tail: tuple[float, ...] = ()
    p0: float = 1.0
    pc_tail: FloatArray | None = None
    m_tail: FloatArray | None = None


@dataclass
class _PassOutput:
    """Raw result of one pass of the kernel."""

    theta: list[float]
    gain_matrix: FloatArray
    prediction: list[float]


def check_structure(orders: tuple[int, int], delay: int, *, n_h: int = 0) -> _Layout:
    """Validate (nA, nB), d >= 1 and nH >= 0 and return the regressor layout."""
    n_a, n_b = int(orders[0]), int(orders[1])
    if n_a < 1:
        raise ConfigurationError("order nA of A1", n_a, ">= 1")
    if n_b < 0:
        raise ConfigurationError("degree nB of B", n_b, ">= 0")
    if int(delay) != delay or delay < 1:
        raise ConfigurationError("delay d", delay, ">= 1 (integer)", unit="samples")
    if n_h < 0:
        raise ConfigurationError("noise-model order nH", n_h, ">= 0")
    return _Layout(n_a, n_b, int(delay), n_h)


def check_length(n_samples: int, n_parameters: int, *, per_parameter: int) -> None:
    """Raise :class:`DataTooShortError` unless N >= per_parameter * n_parameters."""
    needed = per_parameter * n_parameters
    if n_samples < needed:
        raise DataTooShortError(
            "number of samples N", n_samples, needed, unit="samples",
            hint=f"{per_parameter} samples per parameter x {n_parameters} parameters")


def plant_polynomial(
    theta: Sequence[float], layout: _Layout, data: IdentificationData
) -> list[float]:
    r""":math:`\hat P = \hat A_1 S' + q^{-d}\hat B_1 R'` of the identification loop."""
    a1 = (1.0, *theta[: layout.n_a])
    b1 = tuple(theta[layout.n_a: layout.n_plant])
    ctrl = data.controller
    p = closed_loop_polynomial(a1, b=b1, delay=layout.delay, r=ctrl.r, s=ctrl.s)
    return [float(c) for c in p]


def _check_filter_stable(theta: Sequence[float], layout: _Layout, p: list[float]) -> None:
    r"""Raise :class:`PredictorDivergedError` when the filter :math:`S/\hat P` is unstable.

    With :math:`\hat B_1 = 0` (the default initial estimate) :math:`\hat P = \hat A_1 S`,
    the filter reduces to :math:`1/\hat A_1` and :math:`\hat A_1` is checked instead.
    """
    b_zero = not any(theta[layout.n_a: layout.n_plant])
    radius = max_root_magnitude([1.0, *theta[: layout.n_a]] if b_zero else p)
    if radius >= 1.0:
        raise PredictorDivergedError(
            "spectral radius of the estimated closed-loop polynomial P_hat", radius, 1.0,
            hint="the filter S/P_hat would be unstable")


def _fixed_filter(theta: Sequence[float], layout: _Layout, data: IdentificationData) -> _Filter:
    r"""F-CLOE filter :math:`S/\hat P` from a frozen estimate (:math:`1/\hat A_1` if B = 0)."""
    p = plant_polynomial(theta, layout, data)
    _check_filter_stable(theta, layout, p)
    if not any(theta[layout.n_a: layout.n_plant]):
        a1 = [1.0, *theta[: layout.n_a]]
        if not any(a1[1:]):
            return _Filter(mode=0)
        return _Filter(mode=1, num=(1.0,), p_tail=tuple(a1[1:]), p0=1.0)
    return _Filter(mode=1, num=data.controller.s, p_tail=tuple(p[1:]), p0=p[0])


def _adaptive_filter(
    theta: Sequence[float], layout: _Layout, data: IdentificationData
) -> _Filter:
    r"""AF-CLOE filter, starting from θ, with the map :math:`\hat P(\theta) = P_c + M\theta`."""
    p = plant_polynomial(theta, layout, data)
    _check_filter_stable(theta, layout, p)
    base = plant_polynomial([0.0] * layout.n_plant, layout, data)
    size = len(plant_polynomial([1.0] * layout.n_plant, layout, data))
    m = np.zeros((size, layout.n_plant))
    for j in range(layout.n_plant):
        unit = [0.0] * layout.n_plant
        unit[j] = 1.0
        column = plant_polynomial(unit, layout, data)
        m[: len(column), j] += column
        m[: len(base), j] -= base
    pc = np.zeros(size)
    pc[: len(base)] = base
    p_full = list(p) + [0.0] * (size - len(p))
    return _Filter(mode=2, num=data.controller.s, p_tail=tuple(p_full[1:]), p0=base[0],
                   pc_tail=pc[1:].copy(), m_tail=m[1:].copy())


@dataclass
class _Registers:
    r"""Shift registers of the predictor at the start of a pass (most recent first).

    ``ny``/``uh``/``eh`` hold :math:`-\hat z(k-i)`, :math:`\hat u(k-i)`,
    :math:`\varepsilon_{CLf}(k-i)`; ``nyf``/``ufh`` the filtered :math:`-\hat z`,
    :math:`\hat u`. They start from the measured z, u at ``k_first - 1``; the filter
    states start from the unfiltered values (exact when the filter is 1, i.e. θ = 0).
    """

    k_first: int
    ny: list[float]
    uh: list[float]
    eh: list[float]
    nyf: list[float]
    ufh: list[float]


def _registers(data: IdentificationData, layout: _Layout, filt: _Filter) -> _Registers:
    """Initial shift registers for one pass."""
    n_s, n_r = len(data.controller.s), len(data.controller.r)
    u_end = layout.delay + layout.n_b
    ly, lu = max(layout.n_a, n_r, n_s), max(u_end, n_s)
    k_first = max(ly, lu)
    ny = [-float(data.z[k_first - 1 - i]) for i in range(ly)]
    uh = [float(data.u[k_first - 1 - i]) for i in range(lu)]
    lf = len(filt.p_tail)
    return _Registers(
        k_first=k_first, ny=ny, uh=uh, eh=[0.0] * max(layout.n_h, n_s),
        nyf=(ny + [ny[-1]] * lf)[: max(layout.n_a, lf)],
        ufh=(uh + [uh[-1]] * lf)[: max(u_end, lf)])


def _run_pass_python(
    data: IdentificationData,
    *,
    layout: _Layout,
    theta: list[float],
    gain_matrix: FloatArray,
    schedule: GainSchedule,
    filt: _Filter,
    limit: float,
) -> _PassOutput:
    """One sweep of the closed-loop predictor + PAA over the data, in pure Python.

    This is the reference implementation (the loop before :mod:`.cloe_kernel` compiled
    it); :attr:`Kernel.PYTHON` selects it, for the benchmark and the agreement tests.
    Signals are Python floats in short lists (``insert(0, x)``/``pop()`` shift registers,
    see :class:`_Registers`); only the n x n gain algebra uses numpy.
    """
    z, v = data.z.tolist(), data.v.tolist()
    rc, s_tail, s0 = list(data.controller.r), list(data.controller.s[1:]), data.controller.s[0]
    n_a, d, n_h, u_end = layout.n_a, layout.delay, layout.n_h, layout.delay + layout.n_b
    regs = _registers(data, layout, filt)
    ny, uh, eh, nyf, ufh = regs.ny, regs.uh, regs.eh, regs.nyf, regs.ufh
    mode, num, p0, p_tail = filt.mode, list(filt.num), filt.p0, list(filt.p_tail)
    pc_tail, m_tail = filt.pc_tail, filt.m_tail
    th = list(theta)
    fm = np.array(gain_matrix, dtype=np.float64)  # private copy, updated in place
    decreasing = schedule.lambda_profile_is_decreasing
    needs_trace, coefficients = schedule.needs_trace, schedule.coefficients
    prediction = list(z)
    array, dot, outer = np.array, np.dot, np.multiply.outer
    for k in range(regs.k_first - 1, len(z) - 1):
        phi = ny[:n_a] + uh[d - 1:u_end]  # eq. A-13
        if n_h:
            phi += eh[:n_h]  # eq. A-26
        obs = nyf[:n_a] + ufh[d - 1:u_end] if mode else phi
        obs_arr = array(obs)
        z_next = z[k + 1]
        z_prior = sum(map(mul, th, phi))  # a priori output, eq. A-3
        g_arr = dot(fm, obs_arr)
        gphi = float(dot(g_arr, obs_arr))
        e_post = (z_next - z_prior) / (1.0 + gphi)  # eqs.
        g = g_arr.tolist()
        th = [t + gi * e_post for t, gi in zip(th, g, strict=True)]  # eq. A-8
        if decreasing:  # eq. A-9 with lambda1 = lambda2 = 1
            fm -= outer(g_arr, g_arr * (1.0 / (1.0 + gphi)))
        else:
            c, scale = (coefficients(gphi, float(dot(g_arr, g_arr)), float(fm.trace()))
                        if needs_trace else coefficients(gphi))
            fm = update_gain(fm, g_arr, c=c, scale=scale)
        # a posteriori output theta(k+1)^T phi(k), eq. A-4
        z_hat = z_prior + e_post * (sum(map(mul, g, phi)) if mode else gphi)
        if not abs(z_hat) < limit:
            raise PredictorDivergedError("closed-loop predictor output |z_hat|", abs(z_hat),
                                         limit, hint=f"at sample {k + 1}")
        prediction[k + 1] = z_hat
        ny.insert(0, -z_hat)
        ny.pop()
        uh.insert(0, (v[k + 1] + sum(map(mul, rc, ny)) - sum(map(mul, s_tail, uh))) / s0)
        uh.pop()  # controller on the prediction, eq. A-5
        if n_h:
            eh.insert(0, (z_next - z_hat - sum(map(mul, s_tail, eh))) / s0)  # eq. A-27
            eh.pop()
        if mode:
            if pc_tail is not None and m_tail is not None:  # AF-CLOE: P_hat(k), eq. A-18
                p_tail = (pc_tail + dot(m_tail, array(th))).tolist()
            nyf.insert(0, (sum(map(mul, num, ny)) - sum(map(mul, p_tail, nyf))) / p0)
            nyf.pop()
            ufh.insert(0, (sum(map(mul, num, uh)) - sum(map(mul, p_tail, ufh))) / p0)
            ufh.pop()
    return _PassOutput(theta=th, gain_matrix=fm, prediction=prediction)


_PROFILE_CODES = {
    GainProfile.DECREASING: cloe_kernel.PROFILE_DECREASING,
    GainProfile.CONSTANT_FORGETTING: cloe_kernel.PROFILE_FORGETTING,
    GainProfile.VARIABLE_FORGETTING: cloe_kernel.PROFILE_VARIABLE_FORGETTING,
    GainProfile.CONSTANT_TRACE: cloe_kernel.PROFILE_CONSTANT_TRACE,
}


def _schedule_tuple(gain: AdaptationGain, n_parameters: int) -> tuple[int, float, float, float]:
    """(profile code, lambda0, lambda1(0), trace target) as :class:`GainSchedule` starts."""
    lam1 = (gain.initial_forgetting if gain.profile is GainProfile.VARIABLE_FORGETTING
            else gain.forgetting)
    return (_PROFILE_CODES[gain.profile], float(gain.forgetting), float(lam1),
            float(gain.trace_per_parameter * n_parameters))


def _floats(values: Sequence[float] | FloatArray | None) -> FloatArray:
    """A contiguous float64 copy (empty for None)."""
    if values is None:
        return np.zeros(0, dtype=np.float64)
    return np.array(values, dtype=np.float64).reshape(-1)


def _run_pass_compiled(
    data: IdentificationData,
    *,
    layout: _Layout,
    theta: list[float],
    gain_matrix: FloatArray,
    gain: AdaptationGain,
    filt: _Filter,
    limit: float,
) -> _PassOutput:
    """One sweep through :func:`.cloe_kernel.run_pass` (same result as the Python loop)."""
    regs = _registers(data, layout, filt)
    th = _floats(theta)
    fm = np.array(gain_matrix, dtype=np.float64, order="C")
    prediction = np.array(data.z, dtype=np.float64)
    m_tail = (np.zeros((0, 0)) if filt.m_tail is None
              else np.ascontiguousarray(filt.m_tail, dtype=np.float64))
    status, value = cloe_kernel.run_pass(
        (_floats(data.z), _floats(data.v)),
        (_floats(data.controller.r), _floats(data.controller.s[1:]),
         float(data.controller.s[0])),
        (regs.k_first, layout.n_a, layout.delay, layout.n_h, layout.n_b),
        (_floats(regs.ny), _floats(regs.uh), _floats(regs.eh), _floats(regs.nyf),
         _floats(regs.ufh)),
        (filt.mode, _floats(filt.num), _floats(filt.p_tail), float(filt.p0),
         _floats(filt.pc_tail), m_tail),
        _schedule_tuple(gain, layout.n), (th, fm, prediction), float(limit))
    if status != cloe_kernel.OK:
        raise PredictorDivergedError("closed-loop predictor output |z_hat|", value,
                                     limit, hint=f"at sample {status}")
    return _PassOutput(theta=th.tolist(), gain_matrix=fm, prediction=prediction.tolist())


class Kernel(StrEnum):
    """Implementation of the per-sample loop (both give the same numbers)."""

    COMPILED = "compiled"
    PYTHON = "python"


def _run_pass(
    data: IdentificationData,
    *,
    kernel: Kernel,
    layout: _Layout,
    theta: list[float],
    gain_matrix: FloatArray,
    gain: AdaptationGain,
    filt: _Filter,
    limit: float,
) -> _PassOutput:
    """One pass with the chosen :class:`Kernel`."""
    if kernel is Kernel.COMPILED:
        return _run_pass_compiled(data, layout=layout, theta=theta, gain_matrix=gain_matrix,
                                  gain=gain, filt=filt, limit=limit)
    return _run_pass_python(data, layout=layout, theta=theta, gain_matrix=gain_matrix,
                            schedule=GainSchedule(gain, n_parameters=layout.n), filt=filt,
                            limit=limit)


def default_noise_order(orders: tuple[int, int], delay: int, data: IdentificationData) -> int:
    r"""X-CLOE :math:`n_H = \deg \hat P = \max(n_A + \deg S, d + n_B + \deg R)`.

    The extended predictor has to represent :math:`H^* = (C S - P)/q^{-1}` (Landau &
    Karimi), of degree :math:`\max(n_C + \deg S, \deg P) - 1`; for measurement noise on y
    the identification-domain C is :math:`A_1(1 - q^{-1})` and :math:`\deg P` dominates.
    (On the Table A.2 data :math:`n_H = 2` leaves X-CLOE biased, 1.5-2 % in frequency
    response, while :math:`n_H = \deg P = 5` brings it to 0.4-1 %.)
    """
    ctrl = data.controller
    return max(int(orders[0]) + len(ctrl.s) - 1, int(delay) + int(orders[1]) + len(ctrl.r) - 1)


def _relative_change(new: Sequence[float], old: Sequence[float]) -> float:
    r""":math:`\|\theta_{new} - \theta_{old}\|_\infty / \|\theta_{new}\|_\infty`."""
    scale = max(*(abs(x) for x in new), np.finfo(np.float64).tiny)
    return max(abs(a - b) for a, b in zip(new, old, strict=True)) / scale


def check_stable_a1(a1: Sequence[float], *, method: str) -> None:
    """Raise :class:`UnstableEstimateError` when :math:`A_1` has a root with |z| >= 1."""
    radius = max_root_magnitude(list(a1))
    if radius >= 1.0:
        raise UnstableEstimateError(
            f"largest root magnitude of the estimated A1 ({method})", radius, 1.0,
            hint="the axis model without integrator must be stable; check orders and delay")


def _initial_theta(initial: Sequence[float] | None, layout: _Layout) -> list[float]:
    """Initial estimate (plant part), zero when not given; noise parameters start at 0."""
    if initial is None:
        return [0.0] * layout.n
    values = [float(x) for x in initial]
    if len(values) != layout.n_plant:
        raise ConfigurationError("length of the initial estimate", len(values),
                                 layout.n_plant, relation="differs from the required")
    return values + [0.0] * layout.n_h


class GainReset(StrEnum):
    r"""How F is re-initialised at the start of passes 2, 3, ...

    * ``scaled`` (default): :math:`F \leftarrow \kappa F_{end}` (``reset_factor`` κ = 10):
      keeps the shape of the previous pass' gain (≈ the parameter covariance, well
      conditioned) while restoring adaptation capacity; the pass then moves θ by about
      :math:`\kappa/(1+\kappa)` of a Gauss-Newton step towards the method's fixed point;
    * ``initial``: :math:`F \leftarrow F(0) = f_0 I` (the estimate jumps during the first
      samples, which corrupts the predictor/filter states for a closed-loop settling time);
    * ``none``: F carried over (decreasing gain across passes; slow).
    """

    SCALED = "scaled"
    INITIAL = "initial"
    NONE = "none"


def _reset_gain(
    gain_matrix: FloatArray, *, reset: GainReset, factor: float, initial: float
) -> FloatArray:
    """Gain matrix for the next pass according to the reset policy."""
    if reset is GainReset.INITIAL:
        return _identity(gain_matrix.shape[0], initial)
    if reset is GainReset.SCALED:
        return np.asarray(0.5 * factor * (gain_matrix + gain_matrix.T), dtype=np.float64)
    return gain_matrix


def estimate(
    data: IdentificationData,
    method: Method | str = Method.AFCLOE,
    *,
    orders: tuple[int, int] = (2, 2),
    delay: int = 3,
    gain: AdaptationGain | None = None,
    passes: int = 12,
    tolerance: float = 1e-4,
    reset: GainReset | str = GainReset.SCALED,
    reset_factor: float = 10.0,
    initial: Sequence[float] | None = None,
    noise_order: int | None = None,
    require_stable: bool = True,
    min_samples_per_parameter: int = MIN_SAMPLES_PER_PARAMETER,
    kernel: Kernel | str = "compiled",
) -> Estimate:
    r"""Run one closed-loop output-error method over the data (see the module docstring).

    Args:
        data: Pre-processed training data (:func:`.preprocess.preprocess`).
        method: "cloe", "fcloe", "afcloe" or "xcloe".
        orders: (nA, nB): degree of :math:`A_1` and of B (nB + 1 coefficients).
        delay: Pure delay d >= 1 [samples].
        gain: PAA gain settings (decreasing gain, :math:`F(0) = 1000 I` if None).
        passes: Maximum number of passes over the data (>= 1).
        tolerance: Stop when a pass changes no parameter by more than this fraction of
            :math:`\|\hat\theta\|_\infty`; 0 runs all ``passes``.
        reset: Re-initialisation of F between passes (:class:`GainReset`).
        reset_factor: κ of the ``scaled`` reset (> 0).
        initial: Initial plant estimate :math:`[a_1 .. a_{n_A}, b_0 .. b_{n_B}]` (zero).
        noise_order: nH of X-CLOE (ignored by the other methods); None: the degree of
            :math:`\hat P = \hat A_1 S + q^{-d}\hat B_1 R` (:func:`default_noise_order`).
        require_stable: Raise when the final :math:`A_1` is unstable.
        min_samples_per_parameter: Data-length requirement per parameter.
        kernel: Per-sample loop: "compiled" (:mod:`.cloe_kernel`) or "python" (the
            reference loop; same numbers, 10-20 times slower).

    Returns:
        The estimate with its pass history.

    Raises:
        ConfigurationError: Bad method, orders, delay, passes or initial estimate.
        DataTooShortError: N < min_samples_per_parameter x number of parameters.
        PredictorDivergedError: The closed-loop predictor or the filter diverged.
        UnstableEstimateError: The final :math:`A_1` has roots outside the unit circle.
    """
    meth = _method(method)
    n_h = 0
    if meth is Method.XCLOE:
        n_h = default_noise_order(orders, delay, data) if noise_order is None else noise_order
    layout = check_structure(orders, delay, n_h=n_h)
    check_length(data.n_samples, layout.n, per_parameter=min_samples_per_parameter)
    if int(passes) != passes or passes < 1:
        raise ConfigurationError("number of passes", passes, ">= 1 (integer)")
    if not reset_factor > 0.0:
        raise ConfigurationError("gain reset factor kappa", reset_factor, "> 0")
    policy = GainReset(reset)
    engine = _kernel(kernel)
    settings = AdaptationGain() if gain is None else gain
    theta = _initial_theta(initial, layout)
    limit = DIVERGENCE_FACTOR * max(float(np.max(np.abs(data.z))), 1e-300)
    gain_matrix = _identity(layout.n, settings.initial_gain)
    history: list[tuple[float, ...]] = []
    change = float("inf")
    for index in range(int(passes)):
        if index:
            gain_matrix = _reset_gain(gain_matrix, reset=policy, factor=reset_factor,
                                      initial=settings.initial_gain)
        out = _run_pass(data, kernel=engine, layout=layout, theta=theta,
                        gain_matrix=gain_matrix, gain=settings,
                        filt=_pass_filter(meth, theta, layout, data), limit=limit)
        change = _relative_change(out.theta[: layout.n_plant], theta[: layout.n_plant])
        theta, gain_matrix = out.theta, out.gain_matrix
        history.append(tuple(theta[: layout.n_plant]))
        if change < tolerance:
            break
    result = Estimate(method=str(meth), orders=(layout.n_a, layout.n_b), delay=layout.delay,
                      theta=tuple(theta[: layout.n_plant]), noise=tuple(theta[layout.n_plant:]),
                      passes=len(history), change=change, converged=change < tolerance,
                      history=tuple(history))
    if require_stable:
        check_stable_a1(result.a1, method=str(meth))
    return result


def _pass_filter(
    meth: Method, theta: Sequence[float], layout: _Layout, data: IdentificationData
) -> _Filter:
    """Observation filter for the next pass (none, frozen P_hat, or adaptive map)."""
    if meth is Method.FCLOE:
        return _fixed_filter(theta, layout, data)
    if meth is Method.AFCLOE:
        return _adaptive_filter(theta, layout, data)
    return _Filter(mode=0)


def _kernel(kernel: Kernel | str) -> Kernel:
    """Parse a kernel name."""
    try:
        return Kernel(str(kernel))
    except ValueError:
        raise ConfigurationError("kernel", str(kernel), ", ".join(k.value for k in Kernel),
                                 relation="is not one of") from None


def _identity(n: int, value: float) -> FloatArray:
    """``value`` times the n x n identity."""
    return np.eye(n, dtype=np.float64) * value


def _method(method: Method | str) -> Method:
    """Parse a method name."""
    try:
        return Method(str(method).lower().replace("-", ""))
    except ValueError:
        raise ConfigurationError("method", str(method), ", ".join(m.value for m in Method),
                                 relation="is not one of") from None


def cloe(data: IdentificationData, **options: Any) -> Estimate:
    r"""CLOE: :func:`estimate` with :math:`\Phi = \phi` (eq. A-11)."""
    return estimate(data, Method.CLOE, **options)


def fcloe(data: IdentificationData, **options: Any) -> Estimate:
    r"""F-CLOE: :func:`estimate` with :math:`\Phi = (S/\hat P)\phi`, P_hat frozen (A-17)."""
    return estimate(data, Method.FCLOE, **options)


def afcloe(data: IdentificationData, **options: Any) -> Estimate:
    r"""AF-CLOE: :func:`estimate` with :math:`\Phi = (S/\hat P(k))\phi` (A-19)."""
    return estimate(data, Method.AFCLOE, **options)


def xcloe(data: IdentificationData, **options: Any) -> Estimate:
    r"""X-CLOE: :func:`estimate` with the extended regressor :math:`\phi_e` (A-30)."""
    return estimate(data, Method.XCLOE, **options)


def least_squares_arx(
    data: IdentificationData, *, orders: tuple[int, int] = (2, 2), delay: int = 3
) -> Estimate:
    r"""Equation-error (ARX) least squares on the same pre-processed data, for comparison.

    .. math::

        z(k) = -\sum_{i=1}^{n_A} a_i z(k-i) + \sum_{j=0}^{n_B} b_j u(k-d-j) + w(k),
        \qquad \hat\theta = \arg\min \sum_k w(k)^2.

    The regressor contains *measured* outputs :math:`z(k-i)`. In closed loop with
    measurement noise n(k) on y, :math:`z = \alpha(1 - q^{-1})(y_0 + n)` so the equation
    error is :math:`w = \alpha A_1 (1 - q^{-1}) n`, coloured and correlated with
    :math:`z(k-1), z(k-2)` (they contain n(k-1), n(k-2)); hence
    :math:`E[\phi w] \ne 0` and LS is biased, even for N -> infinity (the CLOE family
    avoids it by regressing on the predictor's own noise-free :math:`\hat z`).

    Args:
        data: Pre-processed training data.
        orders: (nA, nB).
        delay: Delay d >= 1 [samples].

    Returns:
        The LS estimate (``method="ls"``, one "pass").
    """
    layout = check_structure(orders, delay)
    check_length(data.n_samples, layout.n, per_parameter=1)
    first = max(layout.n_a, layout.delay + layout.n_b)
    z, u = np.asarray(data.z), np.asarray(data.u)
    rows = z.size - first
    columns = [-z[first - i: first - i + rows] for i in range(1, layout.n_a + 1)]
    columns += [u[first - layout.delay - j: first - layout.delay - j + rows]
                for j in range(layout.n_b + 1)]
    solution, *_ = np.linalg.lstsq(np.column_stack(columns), z[first:], rcond=None)
    theta = tuple(float(x) for x in solution)
    return Estimate(method="ls", orders=(layout.n_a, layout.n_b), delay=layout.delay,
                    theta=theta, passes=1, change=0.0, converged=True, history=(theta,))
