"""The plant's parameter table and the machine it builds, free of ROS.

Parameters (all declared once here; per-axis entries repeat for every name in ``axes``):
``axes``, ``ts``, ``mode``, ``backend``, ``model``, ``<axis>.b``, ``<axis>.a``, ``<axis>.delay``,
``<axis>.initial_position``, ``<axis>.gain_scale``, the safety limits ``<axis>.min_ferror``,
``<axis>.ferror``, ``<axis>.max_velocity``, ``<axis>.min_position``, ``<axis>.max_position``,
``<axis>.max_command`` (:mod:`cnc_sim_plant.safety`), ``saturation``, ``quantization``,
``noise_std``, ``seed``,
``peer_timeout``, ``startup_timeout``, ``resend_period``, ``program_wait``, ``exit_at_end``,
``publish_clock``,
``command_timeout``, ``max_consecutive_misses``; with ``backend: hal`` also ``hal.component``,
``hal.nets_file``, ``hal.enable_timeout``, ``hal.velocity_feedback``, ``hal.servo_clock``
(:func:`backend_specs`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Final

from cnc_common.errors import ConfigError
from cnc_common.interface import ParamSpec
from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY, TABLE_A2_TS
from cnc_sim_plant.discrete import DiscreteAxis
from cnc_sim_plant.hal_backend import HalMachine, HalSettings, load_hal_file, open_component
from cnc_sim_plant.machine import Machine, MachineBackend, MeasurementChain
from cnc_sim_plant.physical import MAX_INTERNAL_STEP
from cnc_sim_plant.physical_ros import ROS_PARAMETER_UNITS, axis_from_ros_parameters
from cnc_sim_plant.safety import safety_specs

if TYPE_CHECKING:
    from cnc_sim_plant.dynamics import AxisDynamics

__all__ = [
    "BACKENDS",
    "MODEL_BUILDERS",
    "MODES",
    "PHYSICAL_DEFAULTS",
    "PlantSettings",
    "axis_specs",
    "backend_specs",
    "build_machine",
    "physical_specs",
    "plant_specs",
]

MODES = ("lockstep", "realtime")
def _simulated(settings: PlantSettings) -> MachineBackend:
    return build_machine(settings)


def _hal(settings: PlantSettings) -> MachineBackend:
    """The axes on a loaded HAL machine: the component, then its nets (hal.nets_file)."""
    if settings.mode != "realtime":
        raise ConfigError(f"backend hal runs on the wall clock: mode={settings.mode!r} must be "
                          "'realtime'")
    scaled = [a for a in settings.axes if float(settings.axis_params[a]["gain_scale"]) != 1.0]
    if scaled:
        raise ConfigError(f"backend hal drives real gains: {scaled[0]}.gain_scale="
                          f"{settings.axis_params[scaled[0]]['gain_scale']} must be 1.0 (it "
                          "scales the simulated drive only)")
    hal = hal_settings(settings.values)
    component = open_component(hal.component, settings.axes)
    try:
        if hal.nets_file:
            load_hal_file(hal.nets_file)
        return HalMachine(component, settings.axes, settings.ts,
                          saturation=settings.chain.saturation,
                          velocity_feedback=hal.velocity_feedback,
                          enable_timeout=hal.enable_timeout, servo_clock=hal.servo_clock,
                          hold_limits=tuple(float(settings.values[f"{a}.min_ferror"])
                                            for a in settings.axes),
                          on_close=component.exit)
    except Exception:
        component.exit()
        raise


# The plant's backends (the `backend` parameter).
BACKENDS: dict[str, Callable[[PlantSettings], MachineBackend]] = {"sim": _simulated, "hal": _hal}


def hal_settings(values: Mapping[str, Any]) -> HalSettings:
    """Return the ``hal.*`` parameters of a plant with ``backend: hal``."""
    return HalSettings(
        component=str(values["hal.component"]),
        nets_file=str(values["hal.nets_file"]),
        enable_timeout=float(values["hal.enable_timeout"]),
        velocity_feedback=bool(values["hal.velocity_feedback"]),
        servo_clock=bool(values["hal.servo_clock"]),
    )


def backend_specs(backend: str) -> list[ParamSpec]:
    """Return the parameters of ``backend`` (none for sim)."""
    if backend != "hal":
        return []
    return [
        ParamSpec("hal.component", "cnc_plant", "HAL: name of the plant's userspace component "
                  "(pins <name>.<axis>.command, .position-fb, ...; docs/hal.md).",
                  read_only=True),
        ParamSpec("hal.nets_file", "", "HAL: file of nets wiring the component's pins, loaded "
                  "with halcmd -f once the component is ready (empty: wired elsewhere).",
                  read_only=True),
        ParamSpec("hal.enable_timeout", 1.0, "HAL: time for every drive to report ready "
                  "(<axis>.enabled) after enable.", "s", 0.001, 60.0, read_only=True),
        ParamSpec("hal.velocity_feedback", False, "HAL: take velocities from "
                  "<axis>.velocity-fb instead of differencing the positions.", read_only=True),
        ParamSpec("hal.servo_clock", True, "HAL: the servo thread is the sample clock: a sample "
                  "is taken only when servo-count (wired to the thread's threadtest count) has "
                  "advanced, the timer locked half a period behind the thread (false: the "
                  "wall clock alone).", read_only=True),
    ]


def plant_specs() -> list[ParamSpec]:
    """Return the axis-independent parameters of the plant node."""
    return [
        ParamSpec(
            "axes", ["x", "y"], "Names of the machine axes, in joint_states order.", read_only=True
        ),
        ParamSpec(
            "ts", TABLE_A2_TS, "Sample time of the position loop.", "s", 1e-5, 1.0, read_only=True
        ),
        ParamSpec(
            "mode",
            "lockstep",
            "Execution mode: lockstep waits for every axis command "
            "before advancing; realtime ticks on the wall clock.",
            choices=MODES,
            read_only=True,
        ),
        ParamSpec(
            "backend",
            "sim",
            "Where the axes live: sim simulates them; hal drives a LinuxCNC HAL machine "
            "(real drives or HAL's own simulation; realtime mode).",
            choices=tuple(BACKENDS),
            read_only=True,
        ),
        ParamSpec(
            "model",
            "identified",
            "Axis model: identified uses <axis>.a/.b/.delay.",
            choices=tuple(MODEL_BUILDERS),
            read_only=True,
        ),
        ParamSpec(
            "saturation",
            10.0,
            "DAC saturation limit of every axis command.",
            "V",
            1e-3,
            1e6,
            read_only=True,
        ),
        ParamSpec(
            "quantization",
            0.001,
            "Encoder resolution (BLU); 0 disables quantization.",
            "mm",
            0.0,
            1.0,
            read_only=True,
        ),
        ParamSpec(
            "noise_std",
            0.0,
            "Standard deviation of white measurement noise.",
            "mm",
            0.0,
            1.0,
            read_only=True,
        ),
        ParamSpec(
            "seed",
            0,
            "Seed of the measurement-noise generators (axis i uses seed+i).",
            minimum=0,
            maximum=2**31 - 1,
            read_only=True,
        ),
        ParamSpec(
            "peer_timeout",
            2.0,
            "Lockstep: time to wait for an axis command before the "
            "plant stops with a fault naming the peer.",
            "s",
            0.01,
            3600.0,
        ),
        ParamSpec(
            "startup_timeout",
            30.0,
            "Time to wait for every axis node to connect.",
            "s",
            0.1,
            3600.0,
        ),
        ParamSpec(
            "resend_period",
            0.1,
            "Lockstep: re-publish the waiting sample this often.",
            "s",
            0.001,
            60.0,
        ),
        ParamSpec(
            "min_subscribers",
            0,
            "Start only when /cnc/joint_states has at least this "
            "many subscribers (axis nodes count anyway; add monitors, recorders).",
            minimum=0,
            maximum=1000,
            read_only=True,
        ),
        ParamSpec(
            "command_timeout",
            0.5,
            "Realtime: an axis that sent no command for this long is a fault "
            "(commands forced to 0 V).",
            "s",
            0.001,
            3600.0,
        ),
        ParamSpec(
            "max_consecutive_misses",
            250,
            "Realtime: this many consecutive samples in which an axis answered neither the "
            "current nor the previous sample in time is a fault (commands forced to 0 V); an "
            "axis that answers every sample a period late counts as deadline misses only.",
            "samples",
            1,
            1_000_000,
        ),
        ParamSpec(
            "program_wait",
            1.0,
            "Once every peer is connected, wait this long for a published /cnc/program before "
            "sample 0, so that a program beyond the soft limits is refused before any motion "
            "(0: start at once; a run without a program publisher never waits).",
            "s",
            0.0,
            60.0,
        ),
        ParamSpec("exit_at_end", True, "Exit cleanly after the last sample of the program."),
        ParamSpec("publish_clock", True, "Publish /clock with the sample time.",
                  read_only=True),
    ]


# The physical drive fitted to Table A.2 (physical_fit.default_axis_params; a test checks that a
# fresh fit and config/physical_axes.yaml agree with these numbers). SI units at the motor.
PHYSICAL_DEFAULTS: Final[dict[str, dict[str, float]]] = {
    "x": {"velocity_gain": 32.04049499720136, "lead": 5.0, "inertia": 0.00015,
          "damping": 0.0001, "velocity_kp": 0.10407125488268122, "integral_time": 0.01,
          "setpoint_weight": 0.8435403089093153, "torque_lag": 0.0006633907016057865,
          "delay": 0.0015492500392692357, "torque_limit": 3.9, "coulomb_friction": 0.065,
          "static_friction": 0.085, "stribeck_velocity": 0.6283185307179586,
          "viscous_friction": 0.0, "internal_step": 2.5e-05},
    "y": {"velocity_gain": 29.37729541369501, "lead": 5.0, "inertia": 0.00015,
          "damping": 0.0001, "velocity_kp": 0.12966347566329162, "integral_time": 0.01,
          "setpoint_weight": 0.8750851279084646, "torque_lag": 0.00040448280685845397,
          "delay": 0.0016894977912155658, "torque_limit": 3.9, "coulomb_friction": 0.065,
          "static_friction": 0.085, "stribeck_velocity": 0.6283185307179586,
          "viscous_friction": 0.0, "internal_step": 2.5e-05},
}


def physical_specs(axis: str) -> list[ParamSpec]:
    """Return the physical-drive parameters ``physical.<axis>.<name>`` of ``axis``."""
    specs = []
    for name, default in PHYSICAL_DEFAULTS.get(axis, PHYSICAL_DEFAULTS["x"]).items():
        unit, _, meaning = ROS_PARAMETER_UNITS[name].partition(", ")
        maximum = MAX_INTERNAL_STEP if name == "internal_step" else 1e6
        specs.append(ParamSpec(f"physical.{axis}.{name}", default,
                               f"Physical drive of axis {axis}: {meaning}.", unit, 0.0, maximum,
                               read_only=True))
    return specs


def axis_specs(axis: str, model: str = "identified") -> list[ParamSpec]:
    """Return the per-axis parameters of ``axis`` (defaults: Table A.2 where it has the axis)."""
    table = TABLE_A2.get(axis, TABLE_A2["x"])
    extra = physical_specs(axis) if model == "physical" else []
    return [
        *extra,
        ParamSpec(
            f"{axis}.b",
            list(table["b"]),
            f"Numerator B of axis {axis}, coefficients of "
            "q^0..q^-nb after the delay (y/u in mm/V).",
            "mm/V",
            read_only=True,
        ),
        ParamSpec(
            f"{axis}.a",
            list(table["a"]),
            f"Monic denominator A of axis {axis} "
            "(with the integrator), coefficients of q^0..q^-na.",
            read_only=True,
        ),
        ParamSpec(
            f"{axis}.delay",
            TABLE_A2_DELAY,
            f"Input delay d of axis {axis}.",
            "samples",
            1,
            100,
            read_only=True,
        ),
        ParamSpec(
            f"{axis}.initial_position",
            0.0,
            f"Position of axis {axis} at start.",
            "mm",
            -1e4,
            1e4,
            read_only=True,
        ),
        ParamSpec(
            f"{axis}.gain_scale",
            1.0,
            f"Sim backend: factor on the drive gain of axis {axis} (1: as modelled; the fault "
            "catalogue sets 3 to drive a law unstable); changes act from the next sample.",
            "",
            0.01,
            100.0,
        ),
        *safety_specs(axis),
    ]


@dataclass(frozen=True)
class PlantSettings:
    """Validated settings of the plant node (see :func:`plant_specs` for meanings and units)."""

    axes: tuple[str, ...]
    ts: float
    mode: str
    model: str
    axis_params: Mapping[str, Mapping[str, Any]]
    chain: MeasurementChain
    values: Mapping[str, Any]

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> PlantSettings:
        """Build the settings from parameter values keyed by parameter name.

        Raises:
            ConfigError: an axis name is invalid or duplicated, or a value is out of range.
        """
        axes = tuple(str(a) for a in values["axes"])
        if not axes or len(set(axes)) != len(axes) or not all(a.isidentifier() for a in axes):
            raise ConfigError(f"axes={list(axes)} must be distinct identifiers, at least one")
        chain = MeasurementChain(
            saturation=float(values["saturation"]),
            quantization=float(values["quantization"]),
            noise_std=float(values["noise_std"]),
            seed=int(values["seed"]),
        )
        per_axis = {
            a: {s.name.split(".", 1)[1]: values[s.name] for s in axis_specs(a)}
            for a in axes
        }
        return cls(
            axes,
            float(values["ts"]),
            str(values["mode"]),
            str(values["model"]),
            per_axis,
            chain,
            dict(values),
        )


def _identified(axis: str, values: Mapping[str, Any], ts: float) -> AxisDynamics:
    del ts  # the discrete model is already sampled
    b = [float(c) for c in values[f"{axis}.b"]]
    a = [float(c) for c in values[f"{axis}.a"]]
    return DiscreteAxis(b, a, int(values[f"{axis}.delay"]))


def _physical(axis: str, values: Mapping[str, Any], ts: float) -> AxisDynamics:
    return axis_from_ros_parameters(values, axis, sample_time=ts)


MODEL_BUILDERS: dict[str, Callable[[str, Mapping[str, Any], float], AxisDynamics]] = {
    "identified": _identified,
    "physical": _physical,
}


def build_machine(settings: PlantSettings) -> Machine:
    """Build the simulated machine of ``settings``."""
    builder = MODEL_BUILDERS[settings.model]
    models: dict[str, AxisDynamics] = {}
    chains: dict[str, MeasurementChain] = {}
    for i, axis in enumerate(settings.axes):
        params = settings.axis_params[axis]
        model = builder(axis, settings.values, settings.ts)
        start = float(params["initial_position"])
        if not math.isfinite(start):
            raise ConfigError(f"{axis}.initial_position={start} mm must be finite")
        model.reset(start)
        models[axis] = model
        c = settings.chain
        chains[axis] = MeasurementChain(c.saturation, c.quantization, c.noise_std, c.seed + i)
    machine = Machine(models, chains=chains, ts=settings.ts)
    for axis in settings.axes:
        machine.set_gain_scale(axis, float(settings.axis_params[axis]["gain_scale"]))
    return machine
