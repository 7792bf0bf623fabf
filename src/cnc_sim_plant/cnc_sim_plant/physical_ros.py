"""ROS parameters of the physical axes: flat dotted names ``physical.<axis>.<name>``."""

from __future__ import annotations

from typing import TYPE_CHECKING

from cnc_sim_plant.errors import PhysicalParameterError
from cnc_sim_plant.friction import FrictionParams
from cnc_sim_plant.physical import DEFAULT_INTERNAL_STEP, PhysicalAxis
from cnc_sim_plant.physical_params import PhysicalAxisParams

if TYPE_CHECKING:
    from collections.abc import Mapping

__all__ = [
    "ROS_PARAMETER_UNITS",
    "axis_from_ros_parameters",
    "params_from_ros_parameters",
    "params_to_ros_parameters",
]


ROS_PARAMETER_UNITS: dict[str, str] = {
    "velocity_gain": "rad/s per V, motor velocity reference per volt of command",
    "lead": "mm/rev, ball-screw lead",
    "inertia": "kg m^2, total inertia at the motor shaft",
    "damping": "N m s/rad, linear viscous damping of the mechanics",
    "velocity_kp": "N m s/rad, proportional gain of the drive's velocity PI",
    "integral_time": "s, integral time Tvi of the velocity PI",
    "setpoint_weight": "1, weight of the velocity reference in the P path",
    "torque_lag": "s, time constant of the current/torque loop",
    "delay": "s, transport delay of the analog command",
    "torque_limit": "N m, limit of the torque command",
    "coulomb_friction": "N m, Coulomb friction torque Fc (0 with static 0: no friction)",
    "static_friction": "N m, static/breakaway friction torque Fs",
    "stribeck_velocity": "rad/s, Stribeck velocity vs at the motor",
    "viscous_friction": "N m s/rad, extra viscous friction sigma2",
    "internal_step": "s, internal integration step (divides the sample time)",
}
"""Parameter names of :func:`params_to_ros_parameters` and the unit of each."""

_LINEAR_FIELDS = (
    "velocity_gain",
    "lead",
    "inertia",
    "damping",
    "velocity_kp",
    "integral_time",
    "setpoint_weight",
    "torque_lag",
    "delay",
    "torque_limit",
)


def params_to_ros_parameters(
    params: PhysicalAxisParams, axis: str, *, internal_step: float = DEFAULT_INTERNAL_STEP
) -> dict[str, float]:
    """Flat ROS parameters ``physical.<axis>.<name>`` of one axis.

    Args:
        params: Physical parameters.
        axis: Axis name, e.g. ``"x"``.
        internal_step: Internal step h to store, s.

    Returns:
        Mapping from dotted name to value (SI units, see :data:`ROS_PARAMETER_UNITS`).
    """
    prefix = f"physical.{axis}."
    out = {prefix + name: float(getattr(params, name)) for name in _LINEAR_FIELDS}
    fr = params.friction or FrictionParams(0.0, 0.0, 1.0, 0.0)
    out[prefix + "coulomb_friction"] = fr.coulomb
    out[prefix + "static_friction"] = fr.static
    out[prefix + "stribeck_velocity"] = fr.stribeck_velocity
    out[prefix + "viscous_friction"] = fr.viscous
    out[prefix + "internal_step"] = internal_step
    return out


def params_from_ros_parameters(parameters: Mapping[str, object], axis: str) -> PhysicalAxisParams:
    """Build the parameters of one axis from flat ROS parameters.

    Args:
        parameters: Mapping from ``physical.<axis>.<name>`` to a number (other keys ignored).
        axis: Axis name, e.g. ``"x"``.

    Returns:
        The physical parameters; friction is ``None`` when both friction torques are 0.

    Raises:
        PhysicalParameterError: A parameter is missing, not a number or out of range.
    """
    prefix = f"physical.{axis}."

    def number(name: str) -> float:
        value = parameters.get(prefix + name)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise PhysicalParameterError(f"{prefix + name} must be a number, got {value!r}")
        return float(value)

    linear = {name: number(name) for name in _LINEAR_FIELDS}
    fc, fs = number("coulomb_friction"), number("static_friction")
    friction = None
    if fc != 0.0 or fs != 0.0:
        friction = FrictionParams(
            coulomb=fc,
            static=fs,
            stribeck_velocity=number("stribeck_velocity"),
            viscous=number("viscous_friction"),
        )
    return PhysicalAxisParams(**linear, friction=friction)


def axis_from_ros_parameters(
    parameters: Mapping[str, object], axis: str, *, sample_time: float = 1e-3
) -> PhysicalAxis:
    """Build a :class:`PhysicalAxis` from flat ROS parameters (see the config file).

    Args:
        parameters: Mapping from ``physical.<axis>.<name>`` to a number.
        axis: Axis name, e.g. ``"x"``.
        sample_time: Sample period Ts, s.

    Returns:
        The axis at rest at 0 mm.
    """
    step = parameters.get(f"physical.{axis}.internal_step", DEFAULT_INTERNAL_STEP)
    if isinstance(step, bool) or not isinstance(step, int | float):
        raise PhysicalParameterError(
            f"physical.{axis}.internal_step must be a number, got {step!r}"
        )
    return PhysicalAxis(
        params_from_ros_parameters(parameters, axis),
        sample_time=sample_time,
        internal_step=float(step),
    )
