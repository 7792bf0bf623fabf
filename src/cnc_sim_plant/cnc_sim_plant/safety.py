"""Machine safety of one axis: following-error limit, soft travel limits, command limit (no ROS).

The following error of axis i at sample k is, as in LinuxCNC's motion controller,

    e(k) = r(k) - y(k)                                         mm (reference minus measurement)

and its limit grows with the commanded speed (LinuxCNC's ``MIN_FERROR`` / ``FERROR`` at
``MAX_VELOCITY``, motion/control.c):

    e_max(k) = max(min_ferror, ferror * |v_r(k)| / max_velocity)        mm

where v_r(k) is the reference velocity (mm/s). |e(k)| > e_max(k) trips. So does a measured or a
reference position outside the soft travel limits [min_position, max_position] (mm), and a
command u(k) that is not finite or exceeds ``max_command`` in magnitude (V; the DAC clips at the
saturation, a command far beyond it means the law has lost the axis).

A trip is a :class:`Trip` record: axis, quantity, value, limit and unit, and the sample. The
supervisor turns it into a safe stop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from cnc_common.errors import ConfigError
from cnc_common.interface import ParamSpec

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

__all__ = [
    "AxisLimits",
    "ReferenceWindow",
    "Trip",
    "check_command",
    "check_position",
    "check_reference_travel",
    "ferror_limit",
    "limits_from_values",
    "safety_specs",
]

TRIM_BATCH = 256  # samples: the window drops checked samples in batches of at least this

# Defaults that never trip a standard run (P at Kp Kv = 100/s and 1000 mm/min follows 0.17 mm
# behind) yet stop a runaway axis within a few samples of leaving the path.
DEFAULTS: Mapping[str, float] = {
    "min_ferror": 1.0,
    "ferror": 5.0,
    "max_velocity": 200.0,
    "min_position": -1000.0,
    "max_position": 1000.0,
    "max_command": 100.0,
}


def safety_specs(axis: str) -> list[ParamSpec]:
    """Return the safety parameters ``<axis>.min_ferror`` .. ``<axis>.max_command``."""
    d = DEFAULTS
    return [
        ParamSpec(f"{axis}.min_ferror", d["min_ferror"], f"Axis {axis}: following-error limit "
                  "at standstill and low speed (LinuxCNC MIN_FERROR).", "mm", 1e-6, 1e4),
        ParamSpec(f"{axis}.ferror", d["ferror"], f"Axis {axis}: following-error limit at "
                  "max_velocity; the limit grows linearly with the reference speed (LinuxCNC "
                  "FERROR).", "mm", 1e-6, 1e4),
        ParamSpec(f"{axis}.max_velocity", d["max_velocity"], f"Axis {axis}: the speed at which "
                  "the following-error limit is ferror (LinuxCNC MAX_VELOCITY).", "mm/s",
                  1e-3, 1e6),
        ParamSpec(f"{axis}.min_position", d["min_position"], f"Axis {axis}: lower soft travel "
                  "limit of the measured and the reference position.", "mm", -1e6, 1e6),
        ParamSpec(f"{axis}.max_position", d["max_position"], f"Axis {axis}: upper soft travel "
                  "limit of the measured and the reference position.", "mm", -1e6, 1e6),
        ParamSpec(f"{axis}.max_command", d["max_command"], f"Axis {axis}: a command of larger "
                  "magnitude (or not finite) trips; the DAC clips at the saturation anyway.", "V",
                  1e-3, 1e9),
    ]


@dataclass(frozen=True)
class AxisLimits:
    """The safety limits of one axis (see the module docstring for the formulas).

    Attributes:
        min_ferror: Following-error limit at low speed, mm.
        ferror: Following-error limit at ``max_velocity``, mm.
        max_velocity: Speed at which the limit is ``ferror``, mm/s.
        min_position: Lower soft travel limit, mm.
        max_position: Upper soft travel limit, mm.
        max_command: Largest admissible command magnitude, V.
    """

    min_ferror: float = DEFAULTS["min_ferror"]
    ferror: float = DEFAULTS["ferror"]
    max_velocity: float = DEFAULTS["max_velocity"]
    min_position: float = DEFAULTS["min_position"]
    max_position: float = DEFAULTS["max_position"]
    max_command: float = DEFAULTS["max_command"]

    def __post_init__(self) -> None:
        """Refuse an empty travel range and non-positive limits.

        Raises:
            ConfigError: names the quantity, its value and the bound.
        """
        for name in ("min_ferror", "ferror", "max_velocity", "max_command"):
            value = getattr(self, name)
            if not value > 0.0:
                raise ConfigError(f"{name}={value} must be > 0")
        if not self.min_position < self.max_position:
            raise ConfigError(f"min_position={self.min_position} mm must be below "
                              f"max_position={self.max_position} mm")


def limits_from_values(axis: str, values: Mapping[str, Any]) -> AxisLimits:
    """Return the limits of ``axis`` from parameter values keyed ``<axis>.<name>``.

    Raises:
        ConfigError: as :class:`AxisLimits` (the message names the axis).
    """
    try:
        return AxisLimits(**{n: float(values[f"{axis}.{n}"]) for n in DEFAULTS})
    except ConfigError as error:
        raise ConfigError(f"axis {axis}: {error}") from error


@dataclass(frozen=True)
class Trip:
    """A safety limit exceeded: what, where, by how much.

    Attributes:
        axis: Axis name.
        quantity: ``following error``, ``position``, ``reference position`` or ``command``.
        value: The offending value (mm or V).
        limit: The limit it exceeded (same unit).
        unit: ``mm`` or ``V``.
        k: Sample index.
    """

    axis: str
    quantity: str
    value: float
    limit: float
    unit: str
    k: int

    def describe(self) -> str:
        """Return the one-line reason, naming axis, quantity, value and limit."""
        return (f"axis {self.axis} {self.quantity} {self.value:.6g} {self.unit} exceeds its limit "
                f"{self.limit:.6g} {self.unit} at sample {self.k}")


def ferror_limit(limits: AxisLimits, velocity: float) -> float:
    """Return the following-error limit (mm) at reference velocity ``velocity`` (mm/s)."""
    return max(limits.min_ferror, limits.ferror * abs(velocity) / limits.max_velocity)


def check_command(axis: str, limits: AxisLimits, command: float, k: int) -> Trip | None:
    """Return the trip of a non-finite command or one beyond ``max_command``, else None."""
    if math.isfinite(command) and abs(command) <= limits.max_command:
        return None
    return Trip(axis, "command", command, limits.max_command, "V", k)


def check_position(
    axis: str, limits: AxisLimits, *, measured: float, reference: tuple[float, float] | None,
    k: int,
) -> Trip | None:
    """Check one sample of one axis: travel of y and r, then the following error.

    Args:
        axis: Axis name.
        limits: The axis's limits.
        measured: y(k), mm.
        reference: (r(k) in mm, v_r(k) in mm/s), or None when the reference is not known (a run
            without one, or a chunk still in flight): only the travel of y is checked.
        k: Sample index.

    Returns:
        The first limit exceeded, or None.
    """
    outside = _outside(limits, measured)
    if outside is not None:
        return Trip(axis, "position", measured, outside, "mm", k)
    if reference is None:
        return None
    position, velocity = reference
    outside = _outside(limits, position)
    if outside is not None:
        return Trip(axis, "reference position", position, outside, "mm", k)
    error = position - measured
    limit = ferror_limit(limits, velocity)
    if abs(error) > limit:
        return Trip(axis, "following error", error, limit, "mm", k)
    return None


def check_reference_travel(axes: Sequence[str], limits: Mapping[str, AxisLimits], start: int,
                           position: npt.NDArray[np.float64]) -> Trip | None:
    """Return the first sample of a reference chunk beyond a soft limit, or None.

    Args:
        axes: The columns' axes.
        limits: Limits per axis.
        start: Sample index of the first row.
        position: r, mm, one row per sample, one column per axis.
    """
    for column, axis in enumerate(axes):
        column_limits = limits[axis]
        r = position[:, column]
        outside = np.flatnonzero(~((r >= column_limits.min_position)
                                   & (r <= column_limits.max_position)))
        if outside.size:
            i = int(outside[0])
            value = float(r[i])
            limit = _outside(column_limits, value)
            return Trip(axis, "reference position", value,
                        column_limits.min_position if limit is None else limit, "mm", start + i)
    return None


def _outside(limits: AxisLimits, position: float) -> float | None:
    """Return the soft limit ``position`` is beyond (NaN is beyond both), or None."""
    if position > limits.max_position:
        return limits.max_position
    if not position >= limits.min_position:
        return limits.min_position
    return None


class ReferenceWindow:
    """The reference positions and velocities of samples not yet checked, by sample index.

    Chunks arrive ahead of the samples (the interpolator's lookahead); samples up to the last one
    checked are dropped, so the window holds about a lookahead of samples.
    """

    def __init__(self, axes: Sequence[str]) -> None:
        """Keep the reference of ``axes`` (the machine's axis order)."""
        self.axes = tuple(axes)
        self._start = 0
        self._position = np.empty((0, len(self.axes)))
        self._velocity = np.empty((0, len(self.axes)))

    def extend(self, start: int, names: Sequence[str], position: npt.NDArray[np.float64],
               velocity: npt.NDArray[np.float64]) -> None:
        """Add the chunk of samples start.. (columns named ``names``; other axes ignored).

        Rows before the window's start are dropped (already checked); a chunk that leaves a
        gap after the window replaces it.

        Raises:
            ConfigError: the chunk lacks an axis of the machine.
        """
        missing = [a for a in self.axes if a not in names]
        if missing:
            raise ConfigError(f"reference chunk at sample {start} lacks axis {', '.join(missing)}")
        columns = [list(names).index(a) for a in self.axes]
        pos, vel = position[:, columns], velocity[:, columns]
        end = self._start + self._position.shape[0]
        if start + pos.shape[0] <= self._start:
            return  # samples already checked (a chunk delivered again)
        if start < self._start:
            pos, vel, start = pos[self._start - start:], vel[self._start - start:], self._start
        if start > end:
            self._start, self._position, self._velocity = start, pos, vel
            return
        head, tail = start - self._start, start - self._start + pos.shape[0]
        self._position = np.vstack([self._position[:head], pos, self._position[tail:]])
        self._velocity = np.vstack([self._velocity[:head], vel, self._velocity[tail:]])

    def at(self, k: int) -> list[tuple[float, float]] | None:
        """Return (r, v_r) of every axis at sample ``k``, or None when ``k`` is not held."""
        i = k - self._start
        if not 0 <= i < self._position.shape[0]:
            return None
        return [(float(p), float(v)) for p, v in
                zip(self._position[i], self._velocity[i], strict=True)]

    def trim(self, k: int) -> None:
        """Drop the samples before ``k`` (in batches: a copy per sample would cost more)."""
        drop = min(max(k - self._start, 0), self._position.shape[0])
        if drop >= TRIM_BATCH or drop == self._position.shape[0] > 0:
            self._position = self._position[drop:]
            self._velocity = self._velocity[drop:]
            self._start += drop
