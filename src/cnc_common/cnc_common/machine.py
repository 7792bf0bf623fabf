"""The sampled machine the control core drives, as a protocol: measure, then advance.

Sample k: :meth:`SampledMachine.measure` gives y(k) and :meth:`SampledMachine.advance` applies
u(k) and moves to k+1. The simulated machine, a driver-backed plant and a test double all fit;
the closed-loop core and the tuning procedures need nothing more, so they never import the
simulator.
"""

from __future__ import annotations

from typing import Protocol

__all__ = ["SampledMachine"]


class SampledMachine(Protocol):
    """A bi-axial machine sampled every ``ts`` seconds, axes in ``axis_names`` order."""

    axis_names: tuple[str, ...]
    ts: float

    def measure(self) -> tuple[list[float], list[float]]:
        """Return the measured positions (mm) and velocities (mm/s) of the current sample."""
        ...

    def advance(self, commands: list[float]) -> list[float]:
        """Apply the commands (V, axis order), move to the next sample; return those applied."""
        ...
