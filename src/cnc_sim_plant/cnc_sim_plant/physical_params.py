"""Parameters of the physical drive model of one axis (:mod:`cnc_sim_plant.physical`).

The values are fitted to Table A.2 (:mod:`cnc_sim_plant.physical_linear` describes the fit,
:mod:`cnc_sim_plant.physical_fit` runs it); "the table" below is Table A.2.

Identifiability. The linear response depends only on g p, Kp/J, Ki/J, b/J, beta, Tc and tau,
and the table pins four to five numbers (wn, zeta, Kv, tau and a little of B's shape). Fixed
at plausible values for a small ball-screw table (400 W / 1.3 N m / 3000 rpm servo motor, 16
mm screw): lead p = 5 mm (g then gives 3060 rpm (X) / 2800 rpm (Y) at 10 V); total inertia
J = 1.5e-4 kg m^2 (rotor 1.0e-4, screw 0.3e-4, table 20 kg and coupling); damping b = 1e-4
N m s/rad (invisible: only b + Kp enters while b << Kp); integral time Tvi = 10 ms. Tvi is
not identifiable at all -- every Tvi fits to 0.08 % with its own beta and Tc (checked from
2 ms to 100 ms) -- but it decides how fast the drive integrates friction away, i.e. the stick
time and the quadrant glitch; 10 ms is a typical analog servo drive. Kp, Ki, b, the friction
torques and the torque limit all scale with the chosen J.

Fitted parameters (``config/physical_axes.yaml``):

    ====================  ==============  ==============
    parameter             X               Y
    ====================  ==============  ==============
    g, rad/s/V            32.0405         29.3773
    Kp, N m s/rad         0.104071        0.129663
    Kp/J, 1/s             693.8           864.4
    Ki, N m/rad           10.407          12.966
    beta                  0.84354         0.87509
    Tc, ms                0.66339         0.40448
    tau, ms               1.54925         1.68950
    ====================  ==============  ==============
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cnc_sim_plant.errors import PhysicalParameterError
from cnc_sim_plant.friction import FrictionParams

__all__ = ["PhysicalAxisParams", "require", "require_positive"]


def require(condition: bool, name: str, value: float, limit: str) -> None:
    """Raise :class:`PhysicalParameterError` naming the quantity, value and limit."""
    if not condition:
        raise PhysicalParameterError(f"{name} must be {limit}, got {value!r}")


def require_positive(name: str, value: float, unit: str, *, allow_inf: bool = False) -> None:
    """Raise unless ``value`` > 0 (and finite unless ``allow_inf``)."""
    finite = math.isfinite(value) or (allow_inf and value == math.inf)
    require(finite and value > 0.0, name, value, f"> 0 {unit}".rstrip())


@dataclass(frozen=True)
class PhysicalAxisParams:
    """Physical parameters of one axis (motor-side SI units, table position in mm).

    Attributes:
        velocity_gain: Velocity reference per volt of analog command g, rad/s/V.
        lead: Ball-screw lead p, mm/rev.
        inertia: Total inertia J reflected to the motor shaft, kg m^2.
        damping: Linear viscous damping b of the mechanics at the motor, N m s/rad.
        velocity_kp: Proportional gain Kp of the drive's velocity PI, N m s/rad.
        integral_time: Integral time Tvi of the velocity PI, s (``math.inf``: P only).
        setpoint_weight: Weight beta of the velocity reference in the proportional path
            (0..1; 1 is the textbook PI, see the module docstring).
        torque_lag: Time constant Tc of the current/torque loop, s.
        delay: Transport delay tau of the analog command, s (any fraction of a sample).
        torque_limit: Limit of the torque command, N m (``math.inf``: unlimited).
        friction: Friction on the motor shaft, or ``None`` for a frictionless axis.
    """

    velocity_gain: float
    lead: float
    inertia: float
    damping: float
    velocity_kp: float
    integral_time: float
    setpoint_weight: float
    torque_lag: float
    delay: float
    torque_limit: float = math.inf
    friction: FrictionParams | None = None

    def __post_init__(self) -> None:
        """Validate the parameters.

        Raises:
            PhysicalParameterError: A parameter is outside its admissible range.
        """
        require_positive("velocity gain g", self.velocity_gain, "rad/s/V")
        require_positive("lead p", self.lead, "mm/rev")
        require_positive("inertia J", self.inertia, "kg m^2")
        require(
            math.isfinite(self.damping) and self.damping >= 0.0,
            "damping b",
            self.damping,
            ">= 0 N m s/rad",
        )
        require_positive("velocity PI gain Kp", self.velocity_kp, "N m s/rad")
        require_positive("integral time Tvi", self.integral_time, "s", allow_inf=True)
        require(
            0.0 <= self.setpoint_weight <= 1.0,
            "setpoint weight beta",
            self.setpoint_weight,
            "in [0, 1]",
        )
        require_positive("torque lag Tc", self.torque_lag, "s")
        require(
            math.isfinite(self.delay) and self.delay >= 0.0, "delay tau", self.delay, ">= 0 s"
        )
        require_positive("torque limit", self.torque_limit, "N m", allow_inf=True)
        if self.friction is not None:
            require(
                self.friction.static < self.torque_limit,
                "static friction Fs (N m)",
                self.friction.static,
                f"< torque limit {self.torque_limit!r} N m (else the axis never breaks away)",
            )

    @property
    def integral_gain(self) -> float:
        """Integral gain Ki = Kp / Tvi of the velocity PI, N m/rad."""
        return self.velocity_kp / self.integral_time

    @property
    def total_damping(self) -> float:
        """Linear damping including the viscous friction, b + sigma2, N m s/rad."""
        viscous = 0.0 if self.friction is None else self.friction.viscous
        return self.damping + viscous

    @property
    def mm_per_rad(self) -> float:
        """Table travel per motor radian, p / (2 pi), mm/rad."""
        return self.lead / (2.0 * math.pi)

    @property
    def table_velocity_gain(self) -> float:
        """Steady-state table velocity per volt, Kv = g p / (2 pi), mm/s/V."""
        return self.velocity_gain * self.mm_per_rad
