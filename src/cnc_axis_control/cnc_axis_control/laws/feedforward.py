"""P control plus radial-error feedforward for circular contours (Xi 2008, §4.5; IJMTM 2009).

With matched loop gains a circle r(t) = R e^{j w t} is traced by both axes through the same
closed loop Gcl (:mod:`cnc_axis_control.laws.series`, eq. 1); in steady state the measured
circle has the radius R |Gcl(e^{j w T})| < R, i.e. the radial error

    dR(w) = R (1 - |Gcl(j w)|) = R c0 w^2 + O(w^4),   1/|Gcl(j w)| = 1 + c0 w^2 + O(w^4),   (1)

caused only by the limited bandwidth (for a first-order loop K/(s + K), c0 = 1/(2 K^2)). On a
circle the reference acceleration is a = -w^2 (r - centre), so feeding the acceleration
forward scales the commanded radius by (1 + c w^2) without knowing w or the centre:

    u(k) = Kp (r(k) - c a(k) - y(k))                                             [V]   (2)

and c = c0 cancels the radial error to second order (§4.5.2-4.5.3, the feedforward
compensation coefficient). On lines a = 0 during cruise, so matched lines stay perfect; in
the acceleration phases the term shifts the reference back along the path by c |a| (14 um
at 1000 mm/s^2), which shows as a transient contour error only at a segment's start.

c is computed from the model (``feedforward.coefficient`` < 0) as c0 = -l_2, the s^2
coefficient of ln(1/Gcl(e^{sT})), or given explicitly; §4.5.4 finds it by experiment from a
measured steady-state radial error dR at angular velocity w with the coefficient c_used in
effect: under (2) the measured radius is R |Gcl| (1 + c_used w^2), hence

    c = (R (1 + c_used w^2) / (R - dR) - 1) / w^2                                      (3)

(:func:`coefficient_from_radial_error`). §4.5.1, the achievable angular velocity: the largest
w with dR(w) <= tolerance under P alone (:func:`achievable_angular_velocity`; the first-order
estimate is w = K sqrt(1/(1 - tol/R)^2 - 1)).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import brentq

from cnc_axis_control.errors import ControllerError
from cnc_axis_control.gains import check_kp
from cnc_axis_control.laws.base import AxisSample, Handover, LawContext, LawSpec
from cnc_axis_control.laws.handover import CommandBlend
from cnc_axis_control.laws.p import proportional_feedback
from cnc_axis_control.laws.parameters import LAW_SPECS, law_specs
from cnc_axis_control.laws.series import closed_loop, radial_curvature

if TYPE_CHECKING:
    from cnc_axis_control.model import AxisModel

__all__ = [
    "COEFFICIENT",
    "SPEC",
    "FeedforwardLaw",
    "achievable_angular_velocity",
    "achievable_angular_velocity_first_order",
    "check_feedforward",
    "closed_loop_magnitude",
    "coefficient_from_radial_error",
    "model_coefficient",
    "radial_error",
]

COEFFICIENT = LAW_SPECS["feedforward.coefficient"]
"""``feedforward.coefficient`` (s^2), declared in :class:`~cnc_axis_control.laws.parameters.
FeedforwardSettings`."""


class FeedforwardLaw:
    """u = Kp (r - c a - y), bumpless through a command blend."""

    def __init__(self, kp: float, coefficient: float, blend: CommandBlend) -> None:
        """Create the law with gain ``kp`` (V/mm) and coefficient ``coefficient`` (s^2)."""
        self.kp = kp
        self.coefficient = coefficient
        self._blend = blend

    def update(self, sample: AxisSample) -> float:
        """Return Kp (r(k) - c a(k) - y(k)), V."""
        sample = self._blend.shifted(sample)
        shifted = sample.error - self.coefficient * float(sample.acceleration[0])
        return self._blend.apply(self.kp * shifted, sample)

    @property
    def steady_lag(self) -> float:
        """How far the steady path lags the reference, s (the blend's)."""
        return self._blend.steady_lag

    def handover(self, previous: Handover) -> None:
        """Hand over from the previous law's last command (a gain change is not blended)."""
        self._blend.arm(previous)


def closed_loop_magnitude(model: AxisModel, kp: float, omega: float) -> float:
    """Return |Gcl(e^{j w Ts})| of the P loop at angular velocity ``omega`` (rad/s)."""
    num, den = closed_loop(model, kp)
    z_inv = np.exp(-1j * omega * model.ts)
    return float(abs(np.polyval(num[::-1], z_inv) / np.polyval(den[::-1], z_inv)))


def radial_error(model: AxisModel, kp: float, radius: float, omega: float, *,
                 coefficient: float = 0.0) -> float:
    """Return the steady-state radial error R - R |Gcl| (1 + c w^2) in mm (positive inside)."""
    gain = closed_loop_magnitude(model, kp, omega) * (1.0 + coefficient * omega**2)
    return radius * (1.0 - gain)


def model_coefficient(model: AxisModel, kp: float) -> float:
    """Return the feedforward coefficient c0 (s^2) of eq. (1) for ``model`` under ``kp``."""
    return radial_curvature(model, kp)


def coefficient_from_radial_error(radial: float, radius: float, omega: float, *,
                                  used: float = 0.0) -> float:
    """Return c (s^2) from a measured steady-state radial error, eq. (3).

    Args:
        radial: Measured radial error R - R_measured, mm (positive: the circle is too small).
        radius: Programmed radius R, mm.
        omega: Angular velocity w = v / R of the run, rad/s.
        used: Coefficient in effect during the run, s^2.

    Raises:
        ControllerError: non-positive radius or angular velocity, or |dR| >= R.
    """
    if radius <= 0.0 or omega <= 0.0 or abs(radial) >= radius:
        raise ControllerError(f"radial error {radial} mm of a circle of radius {radius} mm at "
                              f"w={omega} rad/s: need R > 0, w > 0 and |dR| < R")
    return (radius * (1.0 + used * omega**2) / (radius - radial) - 1.0) / omega**2


def achievable_angular_velocity(model: AxisModel, kp: float, radius: float,
                                tolerance: float) -> float:
    """Return the largest w (rad/s) whose P-loop radial error R (1 - |Gcl|) is <= tolerance.

    Solved on the exact discrete closed loop by bracketing up to the first w where the error
    exceeds the tolerance (thesis §4.5.1). Returns ``inf`` when it never does below Nyquist.

    Raises:
        ControllerError: radius or tolerance not positive, or tolerance >= radius.
    """
    if radius <= 0.0 or not 0.0 < tolerance < radius:
        raise ControllerError(f"radial tolerance {tolerance} mm must be in (0, R={radius} mm)")

    def excess(omega: float) -> float:
        return radial_error(model, kp, radius, omega) - tolerance

    grid = np.geomspace(1e-3, math.pi / model.ts, 2000)
    above = np.nonzero([excess(w) > 0.0 for w in grid])[0]
    if above.size == 0:
        return math.inf
    i = int(above[0])
    return float(brentq(excess, grid[i - 1], grid[i], xtol=1e-12)) if i else float(grid[0])


def achievable_angular_velocity_first_order(loop_gain: float, radius: float,
                                            tolerance: float) -> float:
    """Return w = K sqrt(1/(1 - tol/R)^2 - 1), the first-order-loop estimate (rad/s)."""
    if radius <= 0.0 or not 0.0 < tolerance < radius:
        raise ControllerError(f"radial tolerance {tolerance} mm must be in (0, R={radius} mm)")
    return loop_gain * math.sqrt(1.0 / (1.0 - tolerance / radius) ** 2 - 1.0)


def check_feedforward(context: LawContext) -> str | None:
    """Reject an unstable kp, and a model-computed coefficient without a model."""
    if context.settings.feedforward.coefficient < 0.0 and context.model is None:
        return (f"axis {context.axis}: feedforward.coefficient < 0 computes c from the axis "
                "model, but none is set; set model.* or give the coefficient in s^2")
    return check_kp(context.model, context.settings.kp, axis=context.axis)


def _build(context: LawContext) -> FeedforwardLaw:
    kp = context.settings.kp
    coefficient = context.settings.feedforward.coefficient
    if coefficient < 0.0:
        if context.model is None:
            raise ControllerError(f"axis {context.axis}: feedforward.coefficient < 0 needs "
                                  "an axis model")
        coefficient = model_coefficient(context.model, kp)
    return FeedforwardLaw(kp, coefficient, CommandBlend.of(context))


SPEC = LawSpec(
    name="feedforward",
    summary="P plus radial acceleration feedforward c a for circles (thesis §4.5)",
    params=law_specs("kp", "feedforward", "handover"),
    build=_build,
    feedback=proportional_feedback,
    validate=check_feedforward,
)
