"""Two-stage static-friction (stiction) compensation on top of P control (Xi 2008, ch. 5).

The drive runs in velocity mode with a PI velocity loop (Appendix A, Fig. A.1): it integrates
any constant command offset away, so friction only costs accuracy where the motor velocity
passes through zero, at velocity reversals and when starting from standstill. There the
motor torque has to swing from the friction of the old direction (about +Fc) to the
breakaway torque of the new one (-Fs); until it has, the axis sticks while the reference
runs on, and the circle shows a quadrant glitch. The compensation adds a command pulse in
the new direction at the moment the axis reverses:

    u(k) = Kp (r(k) - y(k)) + dir u_c(k)                                            [V]   (1)

Timing (§5.2.1). A reversal of the reference at sample k_r (a sign change of r', or motion
from rest) is seen in the preview ahead of time. Under P control the axis follows the
reference with the lag eps_1 = 1/K of the closed-loop model (:mod:`cnc_axis_control.laws.
series`), and a command reaches the motor torque after the model delay d, so the
compensation starts at

    k_c = k_r + round(eps_1 / Ts) - d + round(t_off / Ts),                               (2)

with the timing offset t_off (``stiction.timing``, 0 by default).

Two-stage continuous compensation (§5.2.2). Let delta >= 0 be the displacement of the axis
in the new direction dir, measured from its turning point (the extreme position reached in
the old direction since k_c).

* Stage 1, breakaway: u_c = u_max while delta < d_b, the breakaway displacement (§5.3):
  the pulse u_max (§5.4) swings the torque across the friction band through the drive's
  proportional path at once, instead of waiting for the following error to build up.
* Stage 2, release, continuous, in one of two variants (``stiction.variant``):

  - ``displacement`` (§5.5): u_c = u_max (2 - delta / d_b), clipped to [0, u_max]: released
    linearly over the next d_b of travel;
  - ``tracking_error`` (§5.6, the default): with the excess lag e~ = dir (e - e^) over the
    model-predicted P-loop error e^ = eps_1 r' + eps_2 r'' and e~_1 its value when stage 1
    ended,

        u_c = u_max min(e~ / e~_1, 1 - (k - k_1) Ts / eps_1), clipped to [0, u_max],   (3)

    released as the axis catches up the lag the stiction cost, and at the latest within the
    P loop's own recovery time eps_1 = 1/K after stage 1 ended (k_1): after that the P loop
    alone removes any rest, and a model gain error (which biases e^) cannot hold the pulse.

  The compensation ends when u_c reaches 0 in stage 2, or after ``stiction.timeout``.

d_b and u_max come from experiments on the machine (:mod:`cnc_axis_control.procedures`):
d_b is the creep before gross breakaway from standstill plus the position resolution
(:func:`~cnc_axis_control.procedures.measure_breakaway`), u_max the pulse amplitude that
best removes the excess error of a single-axis reversal
(:func:`~cnc_axis_control.procedures.calibrate_u_max`); on the default physical drive it
comes out close to the static breakaway command Fs / (beta Kp g) of the drive.

Torque-step variant (``torque_step``). The two stages as torque steps through the drive's PI
velocity loop (Fig. A.1; :mod:`cnc_sim_plant.physical`): the drive makes the torque
T = Kp_v (beta g u_d - omega) + Ki int (g u_d - omega), Ki = Kp_v / Tvi, so by superposition a
command increment u_c adds

    T_c(t) = beta Kp_v g (u_c(t) + (1/tau) int_0^t u_c dt),   tau = beta Tvi.           (4)

A constant pulse is therefore a torque ramp, and how much torque the drive's integrator holds
when it ends depends on how long the axis took to move d_b; with a 1 um encoder the thesis
variants also end stage 2 on the sign of a sub-resolution excess error, so their result jumps
with changes of u_max far below 1 % (physical drive, 10 mm circle at 1000 mm/min: the glitch
is lowered by 58 % with u_max x 1.199 and by 67 % with x 1.200). The command of a torque step
U* (U* = T* / (beta Kp_v g) in command volts) is u_c = U* exp(-t / tau); per sample

    u_c(k) = theta U*(k) - (Ts / tau) sum_{j<k} u_c(j),                                 (5)

theta the loop-gain ratio below (a drive with rho times the model's gain makes rho times the
torque per volt). The friction torque swings from +Fc, held by the drive's integrator in the
old direction, to the breakaway torque -Fs and, once the axis slides, to -Fc (Armstrong-
Helouvry, Dupont & Canudas de Wit, Automatica 30(7), 1994):

* stage 1, until the axis has moved d_b: U* = u_static + u_max / 2 = (Fs + Fc) / (beta Kp_v g);
* stage 2: U* = u_max = 2 Fc / (beta Kp_v g), taken over by the drive's integrator with the
  time constant tau (u_c decays; the pulse ends after ``stiction.timeout``);
* from standstill no friction torque is held, so the steps are u_static (Fs) and u_max / 2
  (Fc);
* stuck: when the frictionless P loop (the position r - e^) has moved d_b from its turning
  point but the axis has not, the friction is larger than estimated and u_c is held, so the
  drive's integrator raises the torque at the rate of the thesis's constant pulse until the
  axis breaks away.

Loop gain measured online (``torque_step`` only; the thesis variants use the model). A drive
gain rho times the model's scales the loop gain K, and with it the lag eps_1 of the timing (2),
the P-loop error e^ and the torque per volt in (5). To second order the P loop is
K e^{-sT} / s, so eps_1 = 1/K, eps_2 = -eps_1^2 + T eps_1 with T = eps_1 + eps_2 / eps_1 of
the model, and with theta = 1 / rho

    e(k) = theta eps_1 (r'(k) + T r''(k)) - theta^2 eps_1^2 r''(k).                     (6)

theta is estimated from the measured following error by recursive least squares (Gauss-Newton
on (6), forgetting time ``GAIN_MEMORY``; samples while a pulse is scheduled or running are left
out) - the thesis's gain matching (§4.2.3, K = v / e_ss) run online. The variant uses theta
eps_1 in (2), the coefficients of (6) in e^, and (5).

u_static comes from :func:`~cnc_axis_control.procedures.calibrate_u_max` (the thesis's pulse
calibration, which lands near Fs / (beta Kp_v g)), u_max and tau from
:func:`~cnc_axis_control.procedures.calibrate_torque_step` on the same single-axis reversal.
On the default physical drive they come out at tau = 8.7 / 9.0 ms (X / Y; beta Tvi = 8.4 /
8.8 ms) and u_max = 45.9 / 39.2 mV (2 Fc / (beta Kp_v g) = 46.2 / 39.0 mV).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cnc_axis_control.errors import ControllerError
from cnc_axis_control.gains import check_kp
from cnc_axis_control.laws.base import AxisSample, Handover, LawContext, LawSpec
from cnc_axis_control.laws.handover import CommandBlend
from cnc_axis_control.laws.p import proportional_feedback
from cnc_axis_control.laws.parameters import LAW_SPECS, VARIANTS, law_specs
from cnc_axis_control.laws.series import error_coefficients

__all__ = [
    "BREAKAWAY",
    "GAIN_MEMORY",
    "SPEC",
    "TAU",
    "TIMEOUT",
    "TIMING",
    "U_MAX",
    "U_STATIC",
    "VARIANT",
    "VARIANTS",
    "LoopGainEstimate",
    "StictionDesign",
    "StictionLaw",
    "check_stiction",
    "design_stiction",
    "next_reversal",
]

# The parameters, declared in :class:`~cnc_axis_control.laws.parameters.StictionSettings`.
VARIANT = LAW_SPECS["stiction.variant"]
BREAKAWAY = LAW_SPECS["stiction.d_b"]
U_MAX = LAW_SPECS["stiction.u_max"]
U_STATIC = LAW_SPECS["stiction.u_static"]
TAU = LAW_SPECS["stiction.tau"]
TIMING = LAW_SPECS["stiction.timing"]
TIMEOUT = LAW_SPECS["stiction.timeout"]

GAIN_MEMORY = 1.0
"""Forgetting time of the online loop-gain estimate, s: long against a circle's quarter turn
(the motion in one direction), short against drift of the drive."""

THETA_RANGE = (0.5, 2.0)
"""Bounds of the estimated lag ratio theta = K_model / K (a drive gain off by 2x either way)."""


@dataclass(frozen=True)
class StictionDesign:
    """Constants of the law.

    Attributes:
        kp: P gain, V/mm.
        variant: ``displacement`` or ``tracking_error``.
        d_b: Breakaway displacement, mm.
        u_max: Pulse amplitude, V.
        ts: Sample time, s.
        shift: round(t_off / Ts) - d of eq. (2), samples.
        eps: eps_1 (s), eps_2 (s^2) of the P-loop error e^ = eps_1 r' + eps_2 r''.
        timeout: Longest pulse in samples.
        u_static: Static breakaway command (torque_step), V.
        tau: Integral time beta Tvi of the drive (torque_step), s.
    """

    kp: float
    variant: str
    d_b: float
    u_max: float
    ts: float
    shift: int
    eps: tuple[float, float]
    timeout: int
    u_static: float = 0.0
    tau: float = 0.01


def next_reversal(velocity: np.ndarray, direction: float) -> tuple[int, float] | None:
    """Return (index, new direction) of the first motion in a new direction, or None.

    Args:
        velocity: Reference velocities r'(k..k+P), mm/s.
        direction: Direction of motion before k: the sign of r'(k-1) (0 at rest).

    Returns:
        The first index whose velocity is nonzero with a sign other than that of the sample
        before it (a reversal, or a start from rest), and that sign.
    """
    current = direction
    for j, sign in enumerate(np.sign(velocity)):
        if sign not in (0.0, current):
            return j, float(sign)
        current = float(sign)
    return None


class LoopGainEstimate:
    """Online estimate of theta = K_model / K of the P loop from the following error, eq. (6).

    A scalar recursive Gauss-Newton (prediction-error) estimate with exponential forgetting
    (Ljung, *System Identification*, 2nd ed., 1999, §11.3); theta starts at 1 (the model).
    """

    def __init__(self, eps: tuple[float, float], ts: float, memory: float = GAIN_MEMORY
                 ) -> None:
        """Start from the model's eps_1 (s), eps_2 (s^2) at sample time ``ts`` (s)."""
        self._eps1 = eps[0]
        self._lag = eps[0] + eps[1] / eps[0] if eps[0] > 0.0 else 0.0
        self._forget = math.exp(-ts / memory)
        self._information = 0.0
        self.theta = 1.0

    def coefficients(self) -> tuple[float, float]:
        """Return eps_1 (s) and eps_2 (s^2) of the P loop with the estimated gain."""
        lag1 = self.theta * self._eps1
        return lag1, lag1 * self._lag - lag1 * lag1

    def update(self, error: float, velocity: float, acceleration: float) -> None:
        """Take the following error e (mm) of a sample at r' (mm/s) and r'' (mm/s^2)."""
        if self._eps1 <= 0.0:
            return  # no integrating loop: nothing to estimate
        linear = self._eps1 * (velocity + self._lag * acceleration)
        quadratic = -self._eps1 * self._eps1 * acceleration
        theta = self.theta
        residual = error - theta * linear - theta * theta * quadratic
        gradient = linear + 2.0 * theta * quadratic
        self._information = self._forget * self._information + gradient * gradient
        if self._information > 0.0:
            theta += gradient * residual / self._information
            self.theta = min(max(theta, THETA_RANGE[0]), THETA_RANGE[1])


class _Pulse:
    """State of one stiction pulse (stage 1, then stage 2)."""

    def __init__(self, direction: float, start_position: float, from_rest: bool) -> None:
        self.direction = direction
        self.from_rest = from_rest  # a start from standstill, not a reversal
        self.turning = start_position
        self.samples = 0
        self.stage = 1
        self.released = 0
        self.excess_at_release = 0.0
        self.integral = 0.0  # torque_step: Ts sum u_c(j), V s
        self.command = 0.0  # torque_step: last u_c, V
        self.model_turning: float | None = None  # torque_step: turning point of r - e^, mm

    def displacement(self, measured: float) -> float:
        """Track the turning point and return the displacement in the new direction, mm."""
        if self.direction * (measured - self.turning) < 0.0:
            self.turning = measured
        return self.direction * (measured - self.turning)

    def model_displacement(self, position: float) -> float:
        """Like :meth:`displacement`, for the frictionless P loop's position r - e^ (mm)."""
        if self.model_turning is None or self.direction * (position - self.model_turning) < 0:
            self.model_turning = position
        return self.direction * (position - self.model_turning)


class StictionLaw:
    """P control plus the two-stage stiction pulse (1)."""

    def __init__(self, design: StictionDesign, blend: CommandBlend) -> None:
        """Create the law at rest."""
        self.design = design
        self._direction: float | None = 0.0  # sign of r'(k-1); None: take r'(k)
        self._heading = 0.0  # last nonzero sign of r' before k (0: not moved yet)
        self._handled = -1  # sample index of the last reversal a pulse was scheduled for
        self._scheduled: tuple[int, float, bool] | None = None  # (start, direction, from rest)
        self._pulse: _Pulse | None = None
        self._blend = blend
        self._gain = (LoopGainEstimate(design.eps, design.ts)
                      if design.variant == "torque_step" else None)

    def update(self, sample: AxisSample) -> float:
        """Return Kp e(k) + dir u_c(k), V."""
        sample = self._blend.shifted(sample)
        self._schedule(sample)
        if self._scheduled is not None and sample.k >= self._scheduled[0]:
            self._pulse = _Pulse(self._scheduled[1], sample.measured, self._scheduled[2])
            self._scheduled = None
        pulse = self._pulse_command(sample)
        if self._gain is not None and self._pulse is None and self._scheduled is None:
            self._gain.update(sample.error, float(sample.velocity[0]),
                              float(sample.acceleration[0]))
        return self._blend.apply(self.design.kp * sample.error + pulse, sample)

    @property
    def steady_lag(self) -> float:
        """How far the steady path lags the reference, s (the blend's)."""
        return self._blend.steady_lag

    def handover(self, previous: Handover) -> None:
        """Blend out any command step; the reference is taken as moving already.

        The pulse is zero away from reversals; the direction of motion is taken from the
        first sample, so a switch mid-motion is not mistaken for a start from rest.
        """
        self._blend.arm(previous)
        self._direction = None

    def _schedule(self, sample: AxisSample) -> None:
        """Schedule a pulse for the next reversal seen in the preview."""
        if self._direction is None:
            self._direction = float(np.sign(sample.velocity[0]))
        velocity = np.asarray(sample.velocity)
        found = next_reversal(velocity, self._direction)
        self._direction = float(np.sign(velocity[0]))
        heading = self._heading
        if self._direction != 0.0:
            self._heading = self._direction
        if found is None or sample.k + found[0] == self._handled:
            return
        index, direction = found
        moving = np.sign(velocity[:index])
        if np.any(moving):
            heading = float(moving[np.nonzero(moving)[0][-1]])
        from_rest = heading != -direction  # not a reversal: a start or restart from standstill
        self._handled = sample.k + index
        lead = round(self._coefficients()[0] / self.design.ts) + self.design.shift
        self._scheduled = (self._handled + lead, direction, from_rest)

    def _coefficients(self) -> tuple[float, float]:
        """Return eps_1, eps_2 of the P loop: measured online (torque_step) or the model's."""
        return self.design.eps if self._gain is None else self._gain.coefficients()

    def _pulse_command(self, sample: AxisSample) -> float:
        """Return dir u_c(k) of the running pulse and advance its stages."""
        pulse = self._pulse
        if pulse is None:
            return 0.0
        if self._gain is not None:
            return self._torque_step(sample, pulse, self._gain.theta)
        d = self.design
        delta = pulse.displacement(sample.measured)
        excess = pulse.direction * (sample.error - self._predicted_error(sample))
        if pulse.stage == 1 and delta >= d.d_b:
            pulse.stage = 2
            pulse.released = pulse.samples
            pulse.excess_at_release = max(excess, 1e-12)
        level = self._level(delta, excess, pulse)
        pulse.samples += 1
        if (pulse.stage == 2 and level <= 0.0) or pulse.samples > d.timeout:
            self._pulse = None
            return 0.0
        return pulse.direction * d.u_max * level

    def _torque_step(self, sample: AxisSample, pulse: _Pulse, theta: float) -> float:
        """Return dir u_c(k) of eq. (5): the command of the stage's torque step."""
        d = self.design
        if pulse.samples > d.timeout:
            self._pulse = None
            return 0.0
        if pulse.stage == 1 and pulse.displacement(sample.measured) >= d.d_b:
            pulse.stage = 2
        held = 0.0 if pulse.from_rest else 0.5 * d.u_max  # Fc held in the old direction
        if pulse.stage == 1:
            frictionless = float(sample.position[0]) - self._predicted_error(sample)
            stuck = pulse.model_displacement(frictionless) >= d.d_b and pulse.samples > 0
            target = d.u_static + held
        else:
            stuck, target = False, 0.5 * d.u_max + held
        command = pulse.command if stuck else theta * target - pulse.integral / d.tau
        pulse.integral += command * d.ts
        pulse.command = command
        pulse.samples += 1
        return pulse.direction * command

    def _level(self, delta: float, excess: float, pulse: _Pulse) -> float:
        """Return u_c / u_max in [0, 1] for the running stage of the configured variant."""
        if pulse.stage == 1:
            return 1.0
        if self.design.variant == "displacement":
            level = 2.0 - delta / self.design.d_b
        else:
            bound = 1.0 - (pulse.samples - pulse.released) * self.design.ts / self.design.eps[0]
            level = min(excess / pulse.excess_at_release, bound)
        return min(1.0, max(0.0, level))

    def _predicted_error(self, sample: AxisSample) -> float:
        """Return the predicted P-loop error eps_1 r' + eps_2 r'', mm."""
        eps1, eps2 = self._coefficients()
        return eps1 * float(sample.velocity[0]) + eps2 * float(sample.acceleration[0])


def check_stiction(context: LawContext) -> str | None:
    """Reject a missing model, an unstable kp or an unknown variant."""
    if context.model is None:
        return f"axis {context.axis}: stiction needs an axis model (for the reversal timing)"
    variant = context.settings.stiction.variant
    if variant not in VARIANTS:
        return f"stiction.variant={variant!r} is not one of {', '.join(VARIANTS)}"
    return check_kp(context.model, context.settings.kp, axis=context.axis)


def design_stiction(context: LawContext) -> StictionDesign:
    """Return the law constants of ``context`` (eps_1, eps_2 and the shift of eq. (2)).

    Raises:
        ControllerError: no axis model.
    """
    model = context.model
    if model is None:
        raise ControllerError(f"axis {context.axis}: stiction needs an axis model")
    kp = context.settings.kp
    settings = context.settings.stiction
    eps = error_coefficients(model, kp, 2)
    shift = round(settings.timing / context.ts) - model.delay
    return StictionDesign(
        kp=kp,
        variant=settings.variant,
        d_b=settings.d_b,
        u_max=settings.u_max,
        ts=context.ts,
        shift=shift,
        eps=(float(eps[1]), float(eps[2])),
        timeout=max(1, round(settings.timeout / context.ts)),
        u_static=settings.u_static,
        tau=settings.tau,
    )


SPEC = LawSpec(
    name="stiction",
    summary="P plus two-stage static friction compensation at reversals (thesis ch. 5)",
    params=law_specs("kp", "stiction", "handover"),
    build=lambda context: StictionLaw(
        design_stiction(context), CommandBlend.of(context)),
    feedback=proportional_feedback,
    needs_model=True,
    validate=check_stiction,
)
