"""The simulated machine: axis models wrapped in the measurement chain of a real drive.

Per sample k the chain is

    y_meas(k) = BLU * round((y(k) + n(k)) / BLU)      encoder quantization (BLU > 0), noise n
    v_meas(k) = (y_meas(k) - y_meas(k-1)) / Ts          encoder velocity by backward difference
    u_applied(k) = clip(u(k), -u_sat, +u_sat)           DAC saturation
    y(k+1) = model(g * u_applied(k))                    g: drive gain factor (1: as modelled)

The gain factor g (``gain_scale``) stands for a drive whose gain drifted (an amplifier set
wrong, a changed load): the fault catalogue uses it to drive a law unstable. With g = 1 the
product is exact, so the default changes nothing bit for bit.

n(k) is white Gaussian noise with standard deviation ``noise_std`` (mm) from a seeded generator,
one per axis, so a run is reproducible bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from cnc_common.machine import SampledMachine
from cnc_sim_plant.errors import PlantError

if TYPE_CHECKING:
    from collections.abc import Mapping

    from cnc_sim_plant.dynamics import AxisDynamics

__all__ = ["Machine", "MachineBackend", "MeasurementChain"]


class MachineBackend(SampledMachine, Protocol):
    """What the plant node drives: the simulated :class:`Machine`, or a driver to real axes.

    Sample k: :meth:`measure` gives y(k); :meth:`advance` applies u(k) and moves to k+1.
    :meth:`enable` runs before sample 0 (a driver's enable handshake), :meth:`hold` keeps the
    enabled axes alive while sample 0 waits for the axis nodes, :meth:`safe_stop` puts every
    axis in a safe state (0 V, disabled) on a fault, and :meth:`close` releases the driver; a
    simulation has nothing to do in any of the four.
    """

    axis_names: tuple[str, ...]
    k: int

    def measure(self) -> tuple[list[float], list[float]]:
        """Return the measured positions (mm) and velocities (mm/s) of sample k."""
        ...

    def advance(self, commands: list[float]) -> list[float]:
        """Apply u(k) (V, axis order), move to sample k+1; return the commands applied."""
        ...

    def enable(self) -> None:
        """Bring the axes up before sample 0 (raises PlantError when they do not come up)."""
        ...

    def hold(self) -> None:
        """Keep the enabled axes alive between samples (raises PlantError on a drive fault)."""
        ...

    def safe_stop(self) -> None:
        """Command 0 V and disable every axis (idempotent)."""
        ...

    def outputs(self) -> list[float]:
        """Return the voltage each axis is commanded now (axis order; 0 after a safe stop)."""
        ...

    def close(self) -> None:
        """Leave the axes safe and release the driver (idempotent)."""
        ...


@dataclass(frozen=True)
class MeasurementChain:
    """DAC saturation, encoder quantization and measurement noise of one axis.

    Attributes:
        saturation: DAC limit |u| <= saturation in V; ``math.inf`` disables it.
        quantization: Encoder resolution (BLU) in mm; 0 disables quantization.
        noise_std: Standard deviation of white measurement noise in mm; 0 disables it.
        seed: Seed of the noise generator.
    """

    saturation: float = 10.0
    quantization: float = 0.001
    noise_std: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        """Reject non-physical settings."""
        if math.isnan(self.saturation) or self.saturation <= 0.0:
            raise PlantError(f"saturation={self.saturation} V must be > 0 (inf disables it)")
        if not math.isfinite(self.quantization) or self.quantization < 0.0:
            raise PlantError(f"quantization={self.quantization} mm must be >= 0 and finite")
        if not math.isfinite(self.noise_std) or self.noise_std < 0.0:
            raise PlantError(f"noise_std={self.noise_std} mm must be >= 0 and finite")


class _Axis:
    """One axis with its chain and measurement history."""

    def __init__(self, model: AxisDynamics, chain: MeasurementChain, ts: float) -> None:
        self.model = model
        self.chain = chain
        self.ts = ts
        self.rng = np.random.default_rng(chain.seed)
        self.last_measured = self.measure_position()

    def measure_position(self) -> float:
        y = self.model.position
        if self.chain.noise_std > 0.0:
            y += float(self.rng.normal(0.0, self.chain.noise_std))
        q = self.chain.quantization
        return q * round(y / q) if q > 0.0 else y


class Machine:
    """Several axes sampled together; the core of the plant node, free of ROS.

    Call :meth:`measure` to read y(k), then :meth:`advance` with u(k) for every axis.
    """

    def __init__(
        self,
        models: Mapping[str, AxisDynamics],
        *,
        chains: Mapping[str, MeasurementChain],
        ts: float,
    ) -> None:
        """Build the machine from per-axis models and chains (same keys), sample time ts (s)."""
        if set(models) != set(chains):
            raise PlantError(f"axes of models {sorted(models)} and chains {sorted(chains)} differ")
        if not models:
            raise PlantError("a machine needs at least one axis")
        self.ts = ts
        self.axis_names: tuple[str, ...] = tuple(models)
        self._axes = [_Axis(models[n], chains[n], ts) for n in self.axis_names]
        self.k = 0
        self._measured = [a.last_measured for a in self._axes]
        self._velocity = [0.0] * len(self._axes)
        self._output = [0.0] * len(self._axes)
        self._gain = [1.0] * len(self._axes)

    def measure(self) -> tuple[list[float], list[float]]:
        """Return the measured positions (mm) and velocities (mm/s) of sample k."""
        return list(self._measured), list(self._velocity)

    def enable(self) -> None:
        """Nothing to bring up in a simulation."""

    def hold(self) -> None:
        """Nothing to keep alive in a simulation."""

    def safe_stop(self) -> None:
        """The simulated DAC outputs 0 V from now on (what :meth:`outputs` reports)."""
        self._output = [0.0] * len(self._axes)

    def outputs(self) -> list[float]:
        """Return the voltage applied at the last sample (0 after a safe stop), V."""
        return list(self._output)

    def set_gain_scale(self, axis: str, scale: float) -> None:
        """Scale the drive gain of ``axis`` by ``scale`` from the next sample on.

        Raises:
            PlantError: the axis is unknown or the factor not finite and positive.
        """
        if axis not in self.axis_names:
            raise PlantError(f"gain_scale of unknown axis {axis!r}; axes are {self.axis_names}")
        if not math.isfinite(scale) or scale <= 0.0:
            raise PlantError(f"{axis}.gain_scale={scale} must be positive and finite")
        self._gain[self.axis_names.index(axis)] = scale

    def close(self) -> None:
        """Nothing to release in a simulation."""

    def true_positions(self) -> list[float]:
        """Return the true (unmeasured) positions of sample k in mm."""
        return [a.model.position for a in self._axes]

    def saturate(self, commands: list[float]) -> list[float]:
        """Return the commands clipped to each axis's DAC limit (V)."""
        return [
            min(max(u, -a.chain.saturation), a.chain.saturation)
            for u, a in zip(commands, self._axes, strict=True)
        ]

    def advance(self, commands: list[float]) -> list[float]:
        """Apply u(k) (V, axis order) and move to sample k+1; return the applied commands.

        Raises:
            PlantError: a command is NaN or the count does not match the axes.
        """
        if len(commands) != len(self._axes):
            raise PlantError(f"got {len(commands)} commands for {len(self._axes)} axes")
        for name, u in zip(self.axis_names, commands, strict=True):
            if not math.isfinite(u):
                raise PlantError(f"command of axis {name} at sample {self.k} is {u}")
        applied = self.saturate(commands)
        for i, (axis, u) in enumerate(zip(self._axes, applied, strict=True)):
            axis.model.advance(u * self._gain[i])
            measured = axis.measure_position()
            self._velocity[i] = (measured - axis.last_measured) / self.ts
            self._measured[i] = measured
            axis.last_measured = measured
        self.k += 1
        self._output = list(applied)
        return applied
