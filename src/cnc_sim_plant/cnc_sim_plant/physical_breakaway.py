"""The breakaway experiment of the physical axis: when a slow command ramp moves it.

Friction (:data:`cnc_sim_plant.physical_fit.DEFAULT_FRICTION`, both axes): Coulomb
Fc = 0.065 N m (5 % of the 1.3 N m rated torque; 82 N at the table), breakaway Fs = 0.085 N m
(1.3 Fc), Stribeck velocity vs = 0.2 pi rad/s (0.5 mm/s at the table), no extra viscous part
(it is in b); torque limit 3.9 N m (3x rated). Breakaway in command units
(:func:`breakaway_command`): Fs/(beta Kp g) = 30 mV (X), 26 mV (Y); under a 1 V/s command ramp
the PI breaks the X axis away at 18 mV after 18 ms (:func:`measure_breakaway`). With matched
P position control (Kp Kv = 100 1/s: 3.92 V/mm X, 4.28 V/mm Y) on a circle of radius 10 mm,
the peak radial error just after a velocity reversal, above the steady radial error, is
5.5 / 5.5 / 5.4 um after X reversals and 4.4 / 4.2 / 3.9 um after Y reversals at
1000 / 2000 / 4000 mm/min (1 um encoder quantization: 5.6 / 4.5 um at 1000 mm/min). The
height barely depends on the feed: while the axis sticks, the torque has to swing by about
Fc + Fs, and the part of it that the drive's proportional path delivers depends on the
following error reached, not on how fast it builds up (the integral part does depend on time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cnc_sim_plant.errors import PhysicalParameterError
from cnc_sim_plant.physical import DEFAULT_INTERNAL_STEP, PhysicalAxis
from cnc_sim_plant.physical_params import PhysicalAxisParams, require_positive

__all__ = ["BreakawayMeasurement", "breakaway_command", "measure_breakaway"]


def breakaway_command(params: PhysicalAxisParams) -> float:
    """Static breakaway torque Fs expressed as an analog command, V.

    This is the command step that makes the drive's proportional path alone produce the
    breakaway torque, Fs / (beta Kp g). The PI's integral action breaks the axis away for any
    persistent non-zero command eventually; what Fs decides is how long the axis sticks.

    Args:
        params: Physical parameters (with friction).

    Returns:
        Breakaway command in V (``0.0`` without friction, ``inf`` for beta = 0).

    """
    if params.friction is None:
        return 0.0
    per_volt = params.setpoint_weight * params.velocity_kp * params.velocity_gain
    return math.inf if per_volt == 0.0 else params.friction.static / per_volt


@dataclass(frozen=True)
class BreakawayMeasurement:
    """Result of :func:`measure_breakaway`.

    Attributes:
        command: Command at the sample in which the axis broke away, V.
        torque: Motor torque at the internal step of the breakaway, N m (just above Fs).
        time: Time from the start of the ramp to the breakaway sample, s.
        static_command: :func:`breakaway_command` for comparison, V.
    """

    command: float
    torque: float
    time: float
    static_command: float


def measure_breakaway(
    params: PhysicalAxisParams,
    *,
    ramp_rate: float = 1.0,
    sample_time: float = 1e-3,
    internal_step: float = DEFAULT_INTERNAL_STEP,
    max_time: float = 10.0,
) -> BreakawayMeasurement:
    """Simulate a slow command ramp from rest and report when the axis breaks away.

    Args:
        params: Physical parameters with friction.
        ramp_rate: Command ramp rate, V/s (> 0).
        sample_time: Sample period Ts, s.
        internal_step: Internal step h, s.
        max_time: Longest ramp to try, s.

    Returns:
        The breakaway measurement.

    Raises:
        PhysicalParameterError: No friction, a non-positive ramp rate, or no breakaway within
            ``max_time``.
    """
    if params.friction is None:
        raise PhysicalParameterError("friction must be set to measure breakaway, got None")
    require_positive("ramp rate", ramp_rate, "V/s")
    axis = PhysicalAxis(params, sample_time=sample_time, internal_step=internal_step)
    for k in range(math.ceil(max_time / sample_time)):
        command = ramp_rate * k * sample_time
        axis.advance(command)
        if not axis.stuck:
            return BreakawayMeasurement(
                command=command,
                torque=axis.breakaway_torque,
                time=k * sample_time,
                static_command=breakaway_command(params),
            )
    raise PhysicalParameterError(
        f"ramp of {ramp_rate!r} V/s must break the axis away within max_time = "
        f"{max_time!r} s, it did not"
    )
