#!/usr/bin/env python3
"""Benchmark of two ROS-free cores against their speed targets, measured in this one run.

* The physical drive's simulation (``PhysicalAxis.advance``): samples per second of one axis
  on the command of a 10 mm circle at 1000 mm/min, open loop; target 20,000 samples/s on the
  default path (friction on or off), 10,000 with every sample forced through the internal
  steps (a diagnostic mode).
* The exact contour error (``contour_error``) of 100,000 points against 10 segments (lines and
  arcs); target well under 0.5 s (0.25 s).
* Sampling a program (``sample_program``): the 10 mm circle at 2000 mm/min at 1 ms; target well
  under 10 ms (5 ms).

Each figure is printed with its ratio to the target (above 1 meets it). Machines differ about
2x in speed between sessions: compare figures of one run only. Run::

    source scripts/env.sh && python scripts/bench_core.py
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from cnc_interpolator.contour import contour_error
from cnc_interpolator.geometry import Arc, Program, Segment
from cnc_interpolator.standard_parts import circle, line_at_angle
from cnc_interpolator.trajectory import sample_program
from cnc_sim_plant.physical import PhysicalAxis
from cnc_sim_plant.physical_fit import default_axis_params

TS = 1e-3
SIM_TARGETS = {"friction, one-step samples": 20000.0, "friction off": 20000.0,
               "friction, internal steps only": 10000.0}
CONTOUR_TARGET_S = 0.25
SAMPLING_TARGET_S = 5e-3


def samples_per_second(model: PhysicalAxis, commands: list[float]) -> float:
    """Samples per second of ``model.advance`` over ``commands`` (V)."""
    start = time.perf_counter()
    for u in commands:
        model.advance(u)
    return len(commands) / (time.perf_counter() - start)


def simulation_rates() -> dict[str, float]:
    """The X axis's rate in its three modes (the best of three runs each)."""
    p = default_axis_params("x")
    t = np.arange(20000) * TS
    commands = (16.67 / p.table_velocity_gain * np.cos(2 * np.pi * 0.265 * t)).tolist()
    makers = {
        "friction, one-step samples": lambda: PhysicalAxis(p),
        "friction, internal steps only": lambda: PhysicalAxis(p, fast_path=False),
        "friction off": lambda: PhysicalAxis(dataclasses.replace(p, friction=None)),
    }
    return {name: max(samples_per_second(make(), commands) for _ in range(3))
            for name, make in makers.items()}


def contour_seconds() -> float:
    """Seconds of ``contour_error`` on 100,000 points and 10 segments (best of three)."""
    rng = np.random.default_rng(3)
    path: list[Segment] = []
    point = (0.0, 0.0)
    for k in range(10):
        segment: Segment = (Arc(point, (point[0] + 10.0, point[1]), (point[0] + 5.0, point[1]),
                                clockwise=True) if k % 2
                            else line_at_angle(point, rng.uniform(-60.0, 60.0), 10.0))
        path.append(segment)
        point = segment.end
    points = rng.uniform(-10.0, 110.0, (100_000, 2))
    timings = []
    for _ in range(3):
        start = time.perf_counter()
        contour_error(path, points)
        timings.append(time.perf_counter() - start)
    return min(timings)


def sampling_seconds() -> float:
    """Seconds of ``sample_program`` on the 10 mm circle at 2000 mm/min (best of five)."""
    program = Program(segments=(circle((0.0, 0.0), 10.0),), feedrate=2000.0, acceleration=2000.0)
    timings = []
    for _ in range(5):
        start = time.perf_counter()
        sample_program(program, dt=TS)
        timings.append(time.perf_counter() - start)
    return min(timings)


def main() -> int:
    """Print every figure with its ratio to the target."""
    for name, rate in simulation_rates().items():
        target = SIM_TARGETS[name]
        print(f"physical drive, {name}: {rate:,.0f} samples/s (target {target:,.0f}; "
              f"ratio {rate / target:.2f})")
    seconds = contour_seconds()
    print(f"contour error, 100,000 points x 10 segments: {seconds:.3f} s (target "
          f"{CONTOUR_TARGET_S} s; ratio {CONTOUR_TARGET_S / seconds:.2f})")
    seconds = sampling_seconds()
    print(f"sampling the 10 mm circle at 1 ms: {seconds * 1e3:.2f} ms (target "
          f"{SAMPLING_TARGET_S * 1e3:g} ms; ratio {SAMPLING_TARGET_S / seconds:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
