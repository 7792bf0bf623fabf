"""The machine's interface, free of ROS: topic names, sample stamps and parameter declarations.

Every node of the graph plugs into the machine through this contract, so it lives in the machine
package (simulated or driver-backed alike):

* ``/cnc/joint_states`` (sensor_msgs/JointState): encoder positions (mm) and velocities (mm/s) of
  all axes at sample k, stamped ``k * Ts``.
* ``/cnc/<axis>/command`` (sensor_msgs/JointState): ``effort = [u]`` in V for sample k, stamped
  ``k * Ts``; ``position = [y]`` echoes the measurement it was computed from.
* ``/cnc/<axis>/display`` (sensor_msgs/JointState, best effort): the same message as the
  command, for the samples with ``k % display_every(Ts, rate) == 0`` only (about 50 a second):
  what a live view reads instead of every command.
* ``/cnc/reference`` (trajectory_msgs/JointTrajectory): a chunk of future samples; the header
  stamp is the first sample's time and ``time_from_start = i * Ts`` for the i-th point.
* ``/cnc/program`` (std_msgs/String, latched): the running program as JSON.

A sample index travels as a stamp; :func:`stamp_of` and :func:`sample_of` convert exactly (integer
nanoseconds, so no rounding drift over long runs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from cnc_common.errors import ConfigError

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = [
    "COMMAND_TOPIC",
    "DISPLAY_TOPIC",
    "JOINT_STATES_TOPIC",
    "PROGRAM_TOPIC",
    "REFERENCE_TOPIC",
    "ParamSpec",
    "SampleGrid",
    "check_in_range",
    "command_topic",
    "display_every",
    "display_topic",
    "merge_specs",
    "sample_of",
    "stamp_of",
]

JOINT_STATES_TOPIC = "/cnc/joint_states"
REFERENCE_TOPIC = "/cnc/reference"
PROGRAM_TOPIC = "/cnc/program"
COMMAND_TOPIC = "/cnc/{axis}/command"
DISPLAY_TOPIC = "/cnc/{axis}/display"
NANOSECONDS_PER_SECOND = 1_000_000_000


def command_topic(axis: str) -> str:
    """Return the command topic of ``axis``."""
    return COMMAND_TOPIC.format(axis=axis)


def display_topic(axis: str) -> str:
    """Return the display topic of ``axis`` (its command at the display rate)."""
    return DISPLAY_TOPIC.format(axis=axis)


def display_every(ts: float, rate_hz: float) -> int:
    """Return the samples between two displayed samples at sample time ``ts`` (s), ``rate_hz``.

    A sample ``k`` is displayed when ``k % display_every(ts, rate_hz) == 0``; at least 1 (every
    sample) when the rate reaches the sample rate.

    Raises:
        ConfigError: ``ts`` or ``rate_hz`` is not positive and finite.
    """
    if not (math.isfinite(ts) and ts > 0.0):
        raise ConfigError(f"sample time ts={ts!r} s must be positive")
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ConfigError(f"display rate {rate_hz!r} Hz must be positive")
    return max(1, round(1.0 / (ts * rate_hz)))


def sample_period_ns(ts: float) -> int:
    """Return the sample time ``ts`` (s) as integer nanoseconds, rejecting non-integral values.

    Raises:
        ConfigError: ``ts`` is not positive, not finite or not a whole number of nanoseconds.
    """
    if not math.isfinite(ts) or ts <= 0.0:
        raise ConfigError(f"sample time ts={ts!r} s must be positive and finite")
    period = round(ts * NANOSECONDS_PER_SECOND)
    if abs(period - ts * NANOSECONDS_PER_SECOND) > 1e-3:
        raise ConfigError(f"sample time ts={ts!r} s must be a whole number of nanoseconds")
    return period


def stamp_of(k: int, ts: float) -> tuple[int, int]:
    """Return the stamp ``(sec, nanosec)`` of sample ``k`` at sample time ``ts`` (s)."""
    total = k * sample_period_ns(ts)
    return total // NANOSECONDS_PER_SECOND, total % NANOSECONDS_PER_SECOND


def sample_of(sec: int, nanosec: int, ts: float) -> int:
    """Return the sample index whose stamp is ``(sec, nanosec)``; the stamp must be on the grid.

    Raises:
        ConfigError: the stamp does not lie on the sample grid of ``ts``.
    """
    total = sec * NANOSECONDS_PER_SECOND + nanosec
    k, rest = divmod(total, sample_period_ns(ts))
    if rest != 0:
        raise ConfigError(f"stamp {sec}.{nanosec:09d} s is not a multiple of ts={ts} s")
    return k


class SampleGrid:
    """Stamps of the sample grid of one sample time, with the period computed once."""

    def __init__(self, ts: float) -> None:
        """Validate ``ts`` (s) and precompute its period in integer nanoseconds."""
        self.ts = ts
        self.period_ns = sample_period_ns(ts)

    def stamp(self, k: int) -> tuple[int, int]:
        """Return the stamp (sec, nanosec) of sample ``k``."""
        return divmod(k * self.period_ns, NANOSECONDS_PER_SECOND)

    def sample(self, sec: int, nanosec: int) -> int:
        """Return the sample index of a stamp on the grid.

        Raises:
            ConfigError: the stamp is not on the grid.
        """
        k, rest = divmod(sec * NANOSECONDS_PER_SECOND + nanosec, self.period_ns)
        if rest:
            raise ConfigError(f"stamp {sec}.{nanosec:09d} s is not a multiple of ts={self.ts} s")
        return k


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter: the single place its type, default, range and unit are stated.

    Attributes:
        name: Parameter name (dots allowed, e.g. ``model.delay``).
        default: Default value; its Python type is the parameter type (bool, int, float, str,
            list[float], list[str]).
        description: A full sentence that says what the parameter does.
        unit: Physical unit, or ``""`` for dimensionless values.
        minimum: Lower bound for numbers (inclusive), or None.
        maximum: Upper bound for numbers (inclusive), or None.
        read_only: True when it may only be set at start-up.
        choices: Allowed values for strings, if restricted.
    """

    name: str
    default: bool | int | float | str | list[float] | list[str]
    description: str
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    read_only: bool = False
    choices: tuple[str, ...] = field(default_factory=tuple)

    def full_description(self) -> str:
        """Return the description with the unit appended, as shown by the parameter tool."""
        return f"{self.description} [{self.unit}]" if self.unit else self.description


def check_in_range(spec: ParamSpec, value: object) -> str | None:
    """Return why ``value`` violates ``spec``'s range or choices, or None when it is fine."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        if spec.choices and isinstance(value, str) and value not in spec.choices:
            return f"{spec.name}={value!r} is not one of {', '.join(spec.choices)}"
        return None
    if not math.isfinite(value):
        return f"{spec.name}={value!r} must be finite"
    if spec.minimum is not None and value < spec.minimum:
        return f"{spec.name}={value} {spec.unit} is below the minimum {spec.minimum} {spec.unit}"
    if spec.maximum is not None and value > spec.maximum:
        return f"{spec.name}={value} {spec.unit} is above the maximum {spec.maximum} {spec.unit}"
    return None


def merge_specs(groups: Sequence[Sequence[ParamSpec]]) -> dict[str, ParamSpec]:
    """Merge declaration tables; a name declared twice must be declared identically.

    Raises:
        ConfigError: two tables declare the same name differently.
    """
    merged: dict[str, ParamSpec] = {}
    for group in groups:
        for spec in group:
            known = merged.setdefault(spec.name, spec)
            if known != spec:
                raise ConfigError(f"parameter {spec.name!r} is declared twice, differently")
    return merged

