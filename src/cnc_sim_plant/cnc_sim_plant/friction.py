"""Friction torque acting on the motor shaft of a physical axis.

All quantities are referred to the motor shaft: torque in N m, velocity in rad/s (for a
ball-screw of lead ``p`` mm/rev, a motor velocity of 1 rad/s is a table velocity of
``p / (2 pi)`` mm/s, i.e. 0.796 mm/s for p = 5 mm).

Model (static map, Stribeck curve with Coulomb, breakaway and viscous parts):

    slip (omega != 0):
        F(omega) = (Fc + (Fs - Fc) * exp(-(omega / vs)^2)) * sign(omega) + sigma2 * omega

    stick (omega = 0):
        F = T_applied            if |T_applied| <= Fs   (friction balances the load)
        F = Fs * sign(T_applied) otherwise              (breakaway)

with Fc the Coulomb torque, Fs >= Fc the static (breakaway) torque, vs the Stribeck velocity
and sigma2 the viscous coefficient. The stick branch is what makes an axis really stop and
hold at a velocity reversal; :class:`cnc_sim_plant.physical.PhysicalAxis` implements it as an
exact stick/slip switch, this module gives the reference map and the parameters.

The viscous coefficient sigma2 is linear, so the simulation folds it into the linear
mechanics (it adds to the damping of :class:`cnc_sim_plant.physical_params.PhysicalAxisParams`);
the default is 0 because the fitted mechanical damping already contains the viscous friction
of the machine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cnc_sim_plant.errors import PhysicalParameterError

__all__ = [
    "FrictionParams",
    "friction_torque",
    "slip_friction",
    "stribeck_magnitude",
]


def _require_finite_nonnegative(name: str, value: float, unit: str) -> None:
    """Raise unless ``value`` is a finite number >= 0."""
    if not math.isfinite(value) or value < 0.0:
        raise PhysicalParameterError(f"{name} must be finite and >= 0 {unit}, got {value!r}")


@dataclass(frozen=True)
class FrictionParams:
    """Friction on the motor shaft (Coulomb, breakaway, Stribeck and viscous parts).

    Attributes:
        coulomb: Coulomb (kinetic) friction torque Fc, N m.
        static: Static (breakaway) friction torque Fs >= Fc, N m.
        stribeck_velocity: Stribeck velocity vs at the motor, rad/s (> 0).
        viscous: Additional viscous friction sigma2, N m s/rad (>= 0, default 0).
    """

    coulomb: float
    static: float
    stribeck_velocity: float
    viscous: float = 0.0

    def __post_init__(self) -> None:
        """Validate the parameters.

        Raises:
            PhysicalParameterError: A torque is negative or not finite, Fs < Fc, vs <= 0 or
                sigma2 < 0.
        """
        _require_finite_nonnegative("coulomb friction Fc", self.coulomb, "N m")
        _require_finite_nonnegative("static friction Fs", self.static, "N m")
        _require_finite_nonnegative("viscous friction sigma2", self.viscous, "N m s/rad")
        if self.static < self.coulomb:
            raise PhysicalParameterError(
                f"static friction Fs must be >= coulomb friction Fc = {self.coulomb!r} N m, "
                f"got {self.static!r} N m"
            )
        if not math.isfinite(self.stribeck_velocity) or self.stribeck_velocity <= 0.0:
            raise PhysicalParameterError(
                "Stribeck velocity vs must be finite and > 0 rad/s, "
                f"got {self.stribeck_velocity!r}"
            )


def stribeck_magnitude(params: FrictionParams, velocity: float) -> float:
    """Magnitude of the Coulomb + Stribeck part, Fc + (Fs - Fc) exp(-(omega/vs)^2).

    Args:
        params: Friction parameters.
        velocity: Motor velocity omega, rad/s.

    Returns:
        Friction torque magnitude in N m (between Fc and Fs, without the viscous part).
    """
    ratio = velocity / params.stribeck_velocity
    return params.coulomb + (params.static - params.coulomb) * math.exp(-ratio * ratio)


def slip_friction(params: FrictionParams, velocity: float) -> float:
    """Signed friction torque while sliding, including the viscous part.

    Args:
        params: Friction parameters.
        velocity: Motor velocity omega, rad/s; at exactly 0 the Coulomb part is 0 (use
            :func:`friction_torque` for the stick branch).

    Returns:
        Friction torque in N m, opposing the motion when subtracted from the motor torque.
    """
    if velocity == 0.0:
        return 0.0
    return math.copysign(stribeck_magnitude(params, velocity), velocity) + (
        params.viscous * velocity
    )


def friction_torque(params: FrictionParams, velocity: float, applied_torque: float) -> float:
    """Friction torque including the stick branch at zero velocity.

    Args:
        params: Friction parameters.
        velocity: Motor velocity omega, rad/s.
        applied_torque: Net torque that the motor applies to the shaft, N m (only used at
            omega = 0).

    Returns:
        Friction torque in N m. At omega = 0 it balances the applied torque up to the
        breakaway torque Fs, so the shaft stays at rest while |T_applied| <= Fs.
    """
    if velocity != 0.0:
        return slip_friction(params, velocity)
    if abs(applied_torque) <= params.static:
        return applied_torque
    return math.copysign(params.static, applied_torque)
