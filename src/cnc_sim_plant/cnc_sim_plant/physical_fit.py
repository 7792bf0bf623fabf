"""Fit of the physical drive model to an identified discrete axis model (Table A.2).

The identified open-loop model is y/u = q^-d B(q^-1) / A(q^-1) with A = A1 (1 - q^-1), u in V,
y in mm. The fit has two stages (details and results in :mod:`cnc_sim_plant.physical`):

1. Analytic prototype. The two roots z1, z2 of A1 are mapped to continuous time,
   s = ln(z) / Ts, giving the natural frequency wn = sqrt(s1 s2) and the damping ratio
   zeta = -(s1 + s2) / (2 wn) of the velocity loop; the gain is Kv = B(1) / (A1(1) Ts); and the
   low-frequency group delay of the velocity response q^-d B / A1,
   tau_g = (d + sum k b_k / sum b_k - sum k a1_k / sum a1_k) Ts, equals
   Ts + tau + 2 zeta / wn (half a sample each from the ZOH and from the difference 1 - q^-1,
   the first moment 2 zeta / wn of the loop), which gives the transport delay tau.
2. Refinement. With the unidentifiable parameters fixed (inertia, lead, damping, integral
   time), the drive gain Kp, the setpoint weight beta, the torque lag Tc and the delay tau
   are refined by ``scipy.optimize.least_squares`` on the relative complex error of the
   exact sampled frequency response, H_phys / H_table - 1, from ``f_min`` to ``f_max``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.optimize
import scipy.signal

from cnc_common.table_a2 import TABLE_A2 as _RAW_TABLE_A2
from cnc_common.table_a2 import TABLE_A2_DELAY, TABLE_A2_TS
from cnc_sim_plant.errors import PlantError
from cnc_sim_plant.friction import FrictionParams
from cnc_sim_plant.physical_linear import frequency_response
from cnc_sim_plant.physical_params import PhysicalAxisParams

__all__ = [
    "DEFAULT_DAMPING",
    "DEFAULT_FRICTION",
    "DEFAULT_INERTIA",
    "DEFAULT_INTEGRAL_TIME",
    "DEFAULT_LEAD",
    "DEFAULT_TORQUE_LIMIT",
    "RATED_TORQUE",
    "REFINED",
    "TABLE_A2",
    "ContinuousPrototype",
    "FitError",
    "TableModel",
    "analytic_prototype",
    "default_axis_params",
    "fit_error",
    "fit_physical_to_model",
    "table_frequency_response",
]

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]

DEFAULT_INERTIA = 1.5e-4
"""Total inertia at the motor, kg m^2 (rotor 1.0e-4, 16 mm screw 0.3e-4, table + coupling)."""

DEFAULT_LEAD = 5.0
"""Ball-screw lead, mm/rev."""

DEFAULT_DAMPING = 1.0e-4
"""Viscous damping at the motor, N m s/rad (0.03 N m at 3000 rpm)."""

DEFAULT_INTEGRAL_TIME = 10e-3
"""Integral time Tvi of the drive's velocity PI, s (typical analog servo drive)."""

RATED_TORQUE = 1.3
"""Rated torque of the assumed motor (400 W, 3000 rpm class), N m; only for documentation."""

DEFAULT_TORQUE_LIMIT = 3.9
"""Limit of the torque command, N m (peak torque = 3x rated)."""

DEFAULT_FRICTION = FrictionParams(
    coulomb=0.065, static=0.085, stribeck_velocity=0.2 * math.pi, viscous=0.0
)
"""Default friction of both axes: Fc = 0.065 N m (5 % of rated), Fs = 0.085 N m (1.3 Fc),
vs = 0.2 pi rad/s (0.5 mm/s at the table); the viscous part is in the fitted damping."""


@dataclass(frozen=True)
class TableModel:
    """An identified open-loop axis model y/u = q^-d B(q^-1) / A(q^-1).

    Attributes:
        b: Coefficients of B for q^0 .. q^-m (after the delay), mm/V.
        a: Coefficients of A for q^0 .. q^-n, a[0] = 1, with A(1) = 0 (integrator).
        delay: Delay d, samples.
        sample_time: Sample period Ts, s.
    """

    b: tuple[float, ...]
    a: tuple[float, ...]
    delay: int
    sample_time: float


TABLE_A2: dict[str, TableModel] = {
    axis: TableModel(
        b=tuple(model["b"]), a=tuple(model["a"]), delay=TABLE_A2_DELAY, sample_time=TABLE_A2_TS
    )
    for axis, model in _RAW_TABLE_A2.items()
}
"""Table A.2 of the thesis (:mod:`cnc_common.table_a2`) as :class:`TableModel` per axis."""


@dataclass(frozen=True)
class ContinuousPrototype:
    """Continuous equivalent of a table model.

    G(s) = Kv wn^2 e^{-s tau} / (s (s^2 + 2 zeta wn s + wn^2)).

    Attributes:
        natural_frequency: wn, rad/s.
        damping_ratio: zeta.
        velocity_gain: Kv, mm/s/V.
        delay: tau, s.
    """

    natural_frequency: float
    damping_ratio: float
    velocity_gain: float
    delay: float


@dataclass(frozen=True)
class FitError:
    """Largest deviation of a physical model from a table model over a frequency band.

    Attributes:
        magnitude_percent: max | |H_phys / H_table| - 1 |, percent.
        phase_degrees: max |arg(H_phys / H_table)|, degrees.
    """

    magnitude_percent: float
    phase_degrees: float


def _strip_integrator(a: FloatArray) -> FloatArray:
    """A1 = A / (1 - q^-1); raises unless A(1) = 0."""
    if abs(float(np.sum(a))) > 1e-6 * float(np.sum(np.abs(a))):
        raise PlantError(f"A(1) of the table model must be 0 (integrator), got {np.sum(a)!r}")
    a1, _ = np.polydiv(a, np.array([1.0, -1.0]))
    return np.asarray(a1, dtype=np.float64)


def _continuous_poles(a1: FloatArray, sample_time: float) -> tuple[float, float]:
    """(wn, zeta) from the two roots of A1 mapped with s = ln(z) / Ts."""
    if a1.size != 3:
        raise PlantError(f"A1 = A / (1 - q^-1) must be of order 2, got order {a1.size - 1}")
    roots = np.roots(a1).astype(np.complex128)
    if np.any(np.abs(roots) >= 1.0):
        raise PlantError(f"poles of A1 must lie inside the unit circle, got {roots!r}")
    if np.any((np.abs(roots.imag) < 1e-12) & (roots.real <= 0.0)):
        raise PlantError(
            f"real poles of A1 must be > 0 to have a continuous equivalent, got {roots!r}"
        )
    s = np.log(roots) / sample_time
    wn = math.sqrt(float(np.real(s[0] * s[1])))
    zeta = -float(np.real(s[0] + s[1])) / (2.0 * wn)
    return wn, zeta


def analytic_prototype(
    b: npt.ArrayLike, a: npt.ArrayLike, delay: int, sample_time: float
) -> ContinuousPrototype:
    """Continuous second-order loop + integrator + delay equivalent to a table model.

    Args:
        b: Coefficients of B (after the delay), mm/V.
        a: Coefficients of A, with the integrator.
        delay: Delay d, samples.
        sample_time: Sample period Ts, s.

    Returns:
        The prototype (see the module docstring for the formulas).

    Raises:
        PlantError: A has no integrator, A1 is not a stable second-order polynomial with a
            continuous equivalent, or B(1) <= 0.
    """
    b_arr = np.asarray(b, dtype=np.float64)
    a1 = _strip_integrator(np.asarray(a, dtype=np.float64))
    wn, zeta = _continuous_poles(a1, sample_time)
    b_sum = float(np.sum(b_arr))
    if b_sum <= 0.0:
        raise PlantError(f"B(1) of the table model must be > 0 mm/V, got {b_sum!r}")
    kv = b_sum / (float(np.sum(a1)) * sample_time)
    k = np.arange(max(b_arr.size, a1.size), dtype=np.float64)
    group = (
        delay
        + float(np.dot(k[: b_arr.size], b_arr)) / b_sum
        - float(np.dot(k[: a1.size], a1)) / float(np.sum(a1))
    )
    tau = group * sample_time - sample_time - 2.0 * zeta / wn
    return ContinuousPrototype(wn, zeta, kv, max(tau, 0.0))


def table_frequency_response(
    b: npt.ArrayLike, a: npt.ArrayLike, delay: int, sample_time: float, frequencies: npt.ArrayLike
) -> ComplexArray:
    """Frequency response of q^-d B / A (``scipy.signal.freqz``), mm/V.

    Args:
        b: Coefficients of B (after the delay).
        a: Coefficients of A.
        delay: Delay d, samples.
        sample_time: Sample period Ts, s.
        frequencies: Frequencies, Hz (> 0: the integrator is infinite at DC).

    Returns:
        Complex response at each frequency.
    """
    num = np.concatenate([np.zeros(delay), np.asarray(b, dtype=np.float64)])
    _, h = scipy.signal.freqz(
        num, np.asarray(a, dtype=np.float64), worN=np.asarray(frequencies), fs=1.0 / sample_time
    )
    return np.asarray(h, dtype=np.complex128)


def fit_error(
    params: PhysicalAxisParams,
    table: TableModel,
    *,
    f_min: float = 0.5,
    f_max: float = 100.0,
    n_points: int = 400,
) -> FitError:
    """Largest magnitude and phase deviation of the sampled physical model from a table model.

    Args:
        params: Physical parameters.
        table: Identified table model.
        f_min: Lowest frequency, Hz.
        f_max: Highest frequency, Hz.
        n_points: Number of linearly spaced frequencies.

    Returns:
        The largest deviations over the band.
    """
    f = np.linspace(f_min, f_max, n_points)
    ratio = frequency_response(params, table.sample_time, f) / table_frequency_response(
        table.b, table.a, table.delay, table.sample_time, f
    )
    return FitError(
        magnitude_percent=100.0 * float(np.max(np.abs(np.abs(ratio) - 1.0))),
        phase_degrees=float(np.max(np.abs(np.angle(ratio, deg=True)))),
    )


REFINED = ("velocity_kp", "setpoint_weight", "torque_lag", "delay")
"""The fields the least-squares refinement sets (the rest come from the prototype or are fixed).

Its optimum is flat to about 1e-8 (relative) along some of them, so where it stops there
depends on floating-point rounding (two CPUs gave refits 2.5e-8 apart in the torque lag); what
the fit determines is the sampled frequency response, to within 3.5e-9 on both.
"""


def _params_from_vector(
    x: FloatArray,
    *,
    velocity_gain: float,
    base: dict[str, float],
    friction: FrictionParams | None,
) -> PhysicalAxisParams:
    """Physical parameters from the fit vector (crossover Kp/J, beta, Tc in ms, tau in ms)."""
    return PhysicalAxisParams(
        velocity_gain=velocity_gain,
        lead=base["lead"],
        inertia=base["inertia"],
        damping=base["damping"],
        velocity_kp=float(x[0]) * base["inertia"],
        integral_time=base["integral_time"],
        setpoint_weight=float(x[1]),
        torque_lag=float(x[2]) * 1e-3,
        delay=float(x[3]) * 1e-3,
        torque_limit=base["torque_limit"],
        friction=friction,
    )


def fit_physical_to_model(
    b: npt.ArrayLike,
    a: npt.ArrayLike,
    delay: int,
    ts: float,
    *,
    inertia: float = DEFAULT_INERTIA,
    lead: float = DEFAULT_LEAD,
    damping: float = DEFAULT_DAMPING,
    integral_time: float = DEFAULT_INTEGRAL_TIME,
    torque_limit: float = math.inf,
    friction: FrictionParams | None = None,
    f_min: float = 0.5,
    f_max: float = 100.0,
    n_points: int = 120,
) -> PhysicalAxisParams:
    """Physical parameters whose sampled linear response matches q^-d B / A.

    Args:
        b: Coefficients of B for q^0 .. q^-m after the delay, mm/V.
        a: Coefficients of A (a[0] = 1, contains the integrator 1 - q^-1).
        delay: Delay d of the table model, samples.
        ts: Sample period Ts, s.
        inertia: Fixed total inertia J at the motor, kg m^2.
        lead: Fixed ball-screw lead p, mm/rev.
        damping: Fixed viscous damping b, N m s/rad.
        integral_time: Fixed integral time Tvi of the velocity PI, s.
        torque_limit: Torque limit to put into the result, N m (not used by the fit).
        friction: Friction to put into the result; only its viscous part sigma2 is linear
            and enters the fit (as extra damping).
        f_min: Lowest frequency of the fit, Hz.
        f_max: Highest frequency of the fit, Hz.
        n_points: Number of log-spaced and of linearly spaced fit frequencies.

    Returns:
        Fitted parameters (velocity gain g = 2 pi Kv / p keeps the DC velocity gain exact).

    Raises:
        PlantError: The table model is not an integrator times a stable second-order loop.
    """
    proto = analytic_prototype(b, a, delay, ts)
    velocity_gain = 2.0 * math.pi * proto.velocity_gain / lead
    base = {
        "lead": lead,
        "inertia": inertia,
        "damping": damping,
        "integral_time": integral_time,
        "torque_limit": torque_limit,
    }
    f = np.unique(
        np.concatenate([np.geomspace(f_min, f_max, n_points), np.linspace(f_min, f_max, n_points)])
    )
    target = table_frequency_response(b, a, delay, ts, f)

    def residual(x: FloatArray) -> FloatArray:
        params = _params_from_vector(x, velocity_gain=velocity_gain, base=base, friction=friction)
        r = frequency_response(params, ts, f) / target - 1.0
        return np.concatenate([r.real, r.imag])

    wn, zeta = proto.natural_frequency, proto.damping_ratio
    tc0 = 1.0 / (2.0 * zeta * wn)
    crossover0 = wn * wn * tc0
    kp0 = crossover0 * inertia
    beta0 = min(max(1.0 + damping / kp0 - inertia / (kp0 * integral_time), 0.0), 1.0)
    x0 = np.array([crossover0, beta0, tc0 * 1e3, proto.delay * 1e3])
    upper_delay_ms = (delay + 1) * ts * 1e3
    lower = np.array([1.0, 0.0, 1e-3, 0.0])
    upper = np.array([1e6, 1.0, 10.0, upper_delay_ms])
    sol = scipy.optimize.least_squares(
        residual,
        np.clip(x0, lower, upper),
        bounds=(lower, upper),
        x_scale=np.array([100.0, 0.1, 0.1, 0.1]),
        xtol=1e-12,
        ftol=1e-12,
    )
    return _params_from_vector(sol.x, velocity_gain=velocity_gain, base=base, friction=friction)


def default_axis_params(axis: str) -> PhysicalAxisParams:
    """Default physical parameters of an axis: Table A.2 fit, default friction and limit.

    These are the values stored in ``config/physical_axes.yaml``.

    Args:
        axis: ``"x"`` or ``"y"``.

    Returns:
        The fitted parameters with :data:`DEFAULT_FRICTION` and :data:`DEFAULT_TORQUE_LIMIT`.

    Raises:
        PlantError: Unknown axis name.
    """
    table = TABLE_A2.get(axis)
    if table is None:
        raise PlantError(f"axis must be one of {sorted(TABLE_A2)!r}, got {axis!r}")
    return fit_physical_to_model(
        table.b,
        table.a,
        table.delay,
        table.sample_time,
        torque_limit=DEFAULT_TORQUE_LIMIT,
        friction=DEFAULT_FRICTION,
    )
