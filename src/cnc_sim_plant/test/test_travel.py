"""Program extents for the soft-limit check, against densely sampled arcs."""

from __future__ import annotations

import math

import numpy as np

from cnc_sim_plant.safety import AxisLimits
from cnc_sim_plant.travel import program_travel_fault, segment_extent

SAMPLES = 50_001


def _sampled_extent(center: tuple[float, float], radius: float, a0: float, sweep: float,
                    clockwise: bool) -> tuple[np.ndarray, np.ndarray]:
    angles = a0 + (-1.0 if clockwise else 1.0) * np.linspace(0.0, sweep, SAMPLES)
    points = np.column_stack([center[0] + radius * np.cos(angles),
                              center[1] + radius * np.sin(angles)])
    return points.min(axis=0), points.max(axis=0)


def test_arc_extents_match_a_densely_sampled_arc() -> None:
    rng = np.random.default_rng(11)
    for _ in range(100):
        center = (float(rng.uniform(-50, 50)), float(rng.uniform(-50, 50)))
        radius = float(rng.uniform(0.5, 30.0))
        a0 = float(rng.uniform(-math.pi, math.pi))
        sweep = float(rng.uniform(0.01, math.tau - 0.01))
        clockwise = bool(rng.integers(2))
        a1 = a0 - sweep if clockwise else a0 + sweep
        segment = {"type": "arc", "direction": "cw" if clockwise else "ccw",
                   "center": list(center),
                   "start": [center[0] + radius * math.cos(a0), center[1] + radius * math.sin(a0)],
                   "end": [center[0] + radius * math.cos(a1), center[1] + radius * math.sin(a1)]}
        low, high = segment_extent(segment)
        s_low, s_high = _sampled_extent(center, radius, a0, sweep, clockwise)
        # The sampled extent misses a peak by at most the sagitta of one sampling step.
        step = sweep / (SAMPLES - 1)
        tolerance = radius * (1.0 - math.cos(step)) + 1e-9  # mm
        np.testing.assert_allclose(low, s_low, atol=tolerance)
        np.testing.assert_allclose(high, s_high, atol=tolerance)


def test_a_full_circle_and_a_line() -> None:
    circle = {"type": "arc", "start": [10.0, 0.0], "end": [10.0, 0.0], "center": [0.0, 0.0],
              "direction": "cw"}
    np.testing.assert_allclose(segment_extent(circle), [[-10.0, -10.0], [10.0, 10.0]],
                               atol=1e-12)
    line = {"type": "line", "start": [3.0, -1.0], "end": [-2.0, 4.0]}
    assert segment_extent(line) == ((-2.0, -1.0), (3.0, 4.0))


def test_the_fault_names_segment_axis_value_and_limit() -> None:
    program = {"segments": [{"type": "line", "start": [0.0, 0.0], "end": [5.0, 0.0]},
                            {"type": "line", "start": [5.0, 0.0], "end": [5.0, 20.0]}]}
    limits = {"x": AxisLimits(), "y": AxisLimits(max_position=10.0)}
    assert program_travel_fault(program, ("x", "y"), limits) == (
        "program segment 2 (line) takes axis y to 20 mm, beyond max_position 10 mm")
    assert program_travel_fault(program, ("x", "y"), {"x": AxisLimits()}) is None
