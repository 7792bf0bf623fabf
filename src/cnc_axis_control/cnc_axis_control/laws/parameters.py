"""The parameters of every control law, each declared once, as typed frozen settings.

:class:`LawSettings` is the law table of the axis node: the shared P gain ``kp``, the handover
parameters ``handover.*`` and one group per law whose parameters carry the law's name
(``tseec.gain`` is ``settings.tseec.gain``). The node's ParamSpec table is derived from these
fields (:func:`cnc_axis_control.typed_settings.specs_of`), and a law is built from the typed
record that the node's parameter values are read into; a law reads ``settings.kp``, never a
value out of a mapping. A new law adds its group here and one line to the registry.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from cnc_axis_control.typed_settings import GROUP, setting, specs_of

if TYPE_CHECKING:
    from cnc_common.interface import ParamSpec

__all__ = [
    "DEFAULT_CUTOFF",
    "LAW_SPECS",
    "VARIANTS",
    "FeedforwardSettings",
    "HandoverSettings",
    "IsmcSettings",
    "LawSettings",
    "StictionSettings",
    "TseecSettings",
    "ZpetcSettings",
    "law_specs",
]

VARIANTS = ("displacement", "tracking_error", "torque_step")
"""The values of ``stiction.variant``."""

DEFAULT_CUTOFF = 50.0
"""Default ``tseec.filter_cutoff``, Hz: about three times the 16 Hz bandwidth of the K = 100/s
P loop."""


@dataclass(frozen=True)
class HandoverSettings:
    """The bumpless handover after a switch (``handover.*``, every law)."""

    blend_time: float = setting(
        1.0,
        "Time a handover after a switch should take at most: the new law starts from the "
        "previous law's last command and the axis is moved onto its path no faster than the "
        "steady command of the contour changes; after this time that rate bound grows every "
        "sample until the handover ends. Without an axis model the difference is blended out "
        "over this time (raised cosine); 0 switches without blending.", "s", 0.0, 10.0,
    )
    rate_floor: float = setting(
        0.5,
        "Lowest bound on the rate at which a handover changes the command: where the contour "
        "asks for a slower steady change (at rest, in cruise on a line), the handover proceeds "
        "at this rate so that it finishes.", "V/s", 1e-3, 1e3,
    )


@dataclass(frozen=True)
class FeedforwardSettings:
    """Radial feedforward (``feedforward.*``, :mod:`cnc_axis_control.laws.feedforward`)."""

    coefficient: float = setting(
        -1.0,
        "Radial feedforward coefficient c: the law adds -Kp c a(k) to P control; a negative "
        "value computes c from the axis model (second-order radial error of the P closed "
        "loop).", "s^2", -1.0, 1.0,
    )


@dataclass(frozen=True)
class StictionSettings:
    """Stiction compensation (``stiction.*``, :mod:`cnc_axis_control.laws.stiction`)."""

    variant: str = setting(
        "tracking_error",
        "How the stiction pulse is released after breakaway: linearly with the displacement "
        "(displacement), with the excess tracking error (tracking_error), or as torque steps "
        "through the drive's PI with the loop gain measured online (torque_step).",
        choices=VARIANTS,
    )
    d_b: float = setting(
        0.001,
        "Breakaway displacement d_b: the full pulse is held until the axis has moved this far "
        "in the new direction, then released.", "mm", 1e-6, 1.0,
    )
    u_max: float = setting(
        0.03,
        "Amplitude u_max of the stiction pulse added to the command in the new direction at a "
        "velocity reversal or start from standstill (measure it with "
        "procedures.calibrate_u_max); for torque_step the Coulomb torque step 2 Fc in command "
        "volts (procedures.calibrate_torque_step).", "V", 0.0, 10.0,
    )
    u_static: float = setting(
        0.03,
        "Static breakaway command Fs / (beta Kp g) of the drive; at a reversal torque_step "
        "holds the torque of u_static + u_max / 2 until breakaway (measure it with "
        "procedures.calibrate_u_max).",
        "V", 0.0, 10.0,
    )
    tau: float = setting(
        0.01,
        "Integral time beta Tvi of the drive's velocity PI: the time constant with which the "
        "torque_step command decays so that its torque holds (measure it with "
        "procedures.calibrate_torque_step).", "s", 1e-4, 1.0,
    )
    timing: float = setting(
        0.0,
        "Offset of the pulse start from the model-predicted reversal of the axis (positive: "
        "later).", "s", -0.05, 0.05,
    )
    timeout: float = setting(
        0.05,
        "Longest duration of one stiction pulse; it ends then even if the axis has not moved.",
        "s", 0.001, 1.0,
    )


@dataclass(frozen=True)
class TseecSettings:
    """Taylor series error compensation (``tseec.*``, :mod:`cnc_axis_control.laws.tseec`)."""

    gain: float = setting(
        1.0,
        "Compensation gain g of TSEEC: the fraction of the model-predicted correction that is "
        "applied (1 with an exact model, below 1 for robustness to model error).", "1",
        0.0, 2.0,
    )
    filter_cutoff: float = setting(
        DEFAULT_CUTOFF,
        "Cut-off frequency (-3 dB) of the zero-phase Gaussian low-pass filter on the TSEEC "
        "correction; at or above Nyquist the filter is off.", "Hz", 1.0, 1.0e5,
    )
    order: int = setting(
        2,
        "Truncation order n of the Taylor series: 1 velocity, 2 acceleration, 3 jerk, 4 snap "
        "(3 and 4 from central differences of the reference acceleration).", "1", 1, 4,
    )


@dataclass(frozen=True)
class ZpetcSettings:
    """Zero-phase error tracking control (``zpetc.*``, :mod:`cnc_axis_control.laws.zpetc`)."""

    zero_radius: float = setting(
        0.9,
        "Zeros of B with a modulus below this are cancelled by ZPETC; the others (unstable or "
        "near the unit circle) get the zero-phase compensation.", "1", 0.0, 1.0,
    )


@dataclass(frozen=True)
class IsmcSettings:
    """Integral sliding mode control (``ismc.*``, :mod:`cnc_axis_control.laws.ismc`)."""

    bandwidth: float = setting(
        200.0,
        "Bandwidth w_s of the sliding surface s = (1 - exp(-w_s Ts) q^-1) e: the rate at "
        "which the tracking error decays on the surface.", "rad/s", 1.0, 5000.0,
    )
    ki: float = setting(
        0.5,
        "Integral coefficient ki of the integral sliding mode: the disturbance estimate has "
        "the pole 1 - ki per sample (1 is deadbeat, 0.5 tolerates twice the model gain).", "1",
        0.0, 1.0,
    )
    switching_gain: float = setting(
        0.05,
        "Amplitude rho of the bounded switching term rho sat(s/phi) of the sliding mode "
        "control.", "V", 0.0, 10.0,
    )
    boundary_layer: float = setting(
        0.005,
        "Boundary layer phi of the switching term: inside |s| < phi it is linear, which avoids "
        "chattering.", "mm", 1e-6, 10.0,
    )
    u_limit: float = setting(
        10.0,
        "Limit of the ISMC command |u| (the DAC range); the integral stops winding up while "
        "the command is limited.", "V", 0.01, 100.0,
    )
    realtime_ki: float = setting(
        0.1,
        "Integral coefficient ki of the integral sliding mode in real time (axis node mode "
        "realtime), where some samples reach the machine one period late: 0.1 keeps every "
        "closed-loop pole damped at the model's delay d and at d + 1 (0.5 would leave a pole "
        "pair of damping ratio 0.03 at d + 1).", "1", 0.0, 1.0,
    )
    realtime_boundary_layer: float = setting(
        0.0125,
        "Boundary layer phi of the switching term in real time: with the switching gain of "
        "50 mV, 12.5 um gives its linear part the slope 4 V/mm, close to the P gain, which "
        "stays damped at delay d + 1 (the 5 um of ismc.boundary_layer, 10 V/mm, does not).",
        "mm", 1e-6, 10.0,
    )


@dataclass(frozen=True)
class LawSettings:
    """Every law's parameters: the shared ``kp`` and ``handover.*``, then one group per law."""

    kp: float = setting(
        4.0,
        "Proportional position gain Kp; the loop gain is Kp times the axis velocity gain.",
        "V/mm", 0.0, 100.0,
    )
    handover: HandoverSettings = field(default_factory=HandoverSettings, metadata=GROUP)
    feedforward: FeedforwardSettings = field(default_factory=FeedforwardSettings, metadata=GROUP)
    stiction: StictionSettings = field(default_factory=StictionSettings, metadata=GROUP)
    tseec: TseecSettings = field(default_factory=TseecSettings, metadata=GROUP)
    zpetc: ZpetcSettings = field(default_factory=ZpetcSettings, metadata=GROUP)
    ismc: IsmcSettings = field(default_factory=IsmcSettings, metadata=GROUP)


LAW_SPECS: dict[str, ParamSpec] = {spec.name: spec for spec in specs_of(LawSettings)}
"""The ParamSpec of every law parameter by name, derived from :class:`LawSettings`."""


def law_specs(*names: str) -> tuple[ParamSpec, ...]:
    """Return the specs of the parameters and groups ``names`` (``"kp"``, ``"tseec"``), in order.

    Raises:
        KeyError: a name is neither a parameter nor a group of :class:`LawSettings`.
    """
    picked: list[ParamSpec] = []
    for name in names:
        found = [spec for spec in LAW_SPECS.values()
                 if spec.name == name or spec.name.startswith(f"{name}.")]
        if not found:
            raise KeyError(f"{name!r} is no parameter or group of LawSettings")
        picked.extend(found)
    return tuple(picked)
