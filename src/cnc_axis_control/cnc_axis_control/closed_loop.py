"""The closed loop without ROS: the same per-sample computation the graph performs.

At every sample k: measure y(k), hand each law the reference window r(k..k+P) (the end point
held beyond the reference's end, as the interpolator does), compute u(k), apply it. The graph
(plant, axis and interpolator nodes) does exactly this over topics, so a lockstep graph run and
:func:`simulate` give the same numbers; tests use that, and the benchmark uses it as the
ROS-free ceiling.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from cnc_axis_control.laws.base import AxisController, AxisSample, Handover

if TYPE_CHECKING:
    from collections.abc import Mapping

    from cnc_common.machine import SampledMachine

__all__ = ["ClosedLoopRun", "Switch", "simulate"]


@dataclass(frozen=True)
class Switch:
    """Replace an axis's law from sample ``k`` on (bumpless handover), as a live switch does."""

    k: int
    axis: str
    law: AxisController


@dataclass(frozen=True)
class ClosedLoopRun:
    """Measured positions (N, axes) in mm and commands (N, axes) in V of a run."""

    measured: np.ndarray
    velocity: np.ndarray
    command: np.ndarray


def simulate(
    laws: Mapping[str, AxisController],
    machine: SampledMachine,
    reference: np.ndarray,
    *,
    preview: int = 20,
    switches: tuple[Switch, ...] = (),
) -> ClosedLoopRun:
    """Run the closed loop over a reference of shape (3, N, axes): position, velocity, accel.

    Axes are in ``machine.axis_names`` order; beyond N the end point is held with zero velocity
    and acceleration. Returns the measured positions/velocities and commands of samples 0..N-1.
    """
    names = machine.axis_names
    n = reference.shape[1]
    padded = np.concatenate([reference, np.repeat(reference[:, -1:], preview, axis=1)], axis=1)
    padded[1:, n:] = 0.0
    active = dict(laws)
    state = dict.fromkeys(names, Handover())
    pending = sorted(switches, key=lambda s: s.k)
    measured = np.empty((n, len(names)))
    velocity = np.empty((n, len(names)))
    command = np.empty((n, len(names)))
    for k in range(n):
        while pending and pending[0].k == k:
            switch = pending.pop(0)
            switch.law.handover(state[switch.axis]._replace(
                lag=active[switch.axis].steady_lag))
            active[switch.axis] = switch.law
        y, v = machine.measure()
        measured[k], velocity[k] = y, v
        window = padded[:, k : k + preview + 1]
        for i, axis in enumerate(names):
            sample = AxisSample(k, y[i], window[0, :, i], window[1, :, i], window[2, :, i])
            command[k, i] = active[axis].update(sample)
            state[axis] = state[axis].advanced(k, command[k, i], sample.error, y[i])
        machine.advance(command[k].tolist())
    return ClosedLoopRun(measured, velocity, command)
