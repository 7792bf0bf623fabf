"""A program's axis speeds against the machine's limits: exact peaks, refused beyond them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cnc_interpolator.errors import PathError
from cnc_interpolator.geometry import Arc, Line, Program
from cnc_interpolator.limits import axis_speed_peaks, check_axis_speeds

RNG = np.random.default_rng(11)


def _sampled_peaks(program: Program) -> list[tuple[float, float]]:
    """Brute force: the largest |T_x|, |T_y| over 20,001 points of each segment, times feed."""
    peaks = []
    for index, segment in enumerate(program.segments):
        s = np.linspace(0.0, segment.length(), 20001)
        tangent = np.abs(segment.tangent_at(s))
        feed = program.segment_feedrate(index) / 60.0
        peaks.append((feed * float(tangent[:, 0].max()), feed * float(tangent[:, 1].max())))
    return peaks


def test_peaks_equal_the_sampled_tangents_on_random_arcs_and_lines() -> None:
    segments = []
    for _ in range(40):
        center = RNG.uniform(-5.0, 5.0, 2)
        radius = RNG.uniform(0.5, 10.0)
        a0, sweep = RNG.uniform(-math.pi, math.pi), RNG.uniform(0.05, 2.0 * math.pi - 0.05)
        clockwise = bool(RNG.integers(2))
        a1 = a0 - sweep if clockwise else a0 + sweep
        start = tuple(center + radius * np.array([math.cos(a0), math.sin(a0)]))
        end = tuple(center + radius * np.array([math.cos(a1), math.sin(a1)]))
        segments.append(Arc(start=start, end=end, center=tuple(center), clockwise=clockwise))
    segments += [Line(start=(0.0, 0.0), end=tuple(RNG.uniform(-9.0, 9.0, 2))) for _ in range(10)]
    for segment in segments:
        program = Program(segments=(segment,), feedrate=3000.0, acceleration=1000.0)
        exact, sampled = axis_speed_peaks(program)[0], _sampled_peaks(program)[0]
        # 20,001 samples miss a peak of |cos| by at most (sweep / 20,000)^2 / 2 of the feed.
        np.testing.assert_allclose(exact, sampled, rtol=0.0, atol=50.0 * 1e-7)
        assert exact[0] >= sampled[0] - 1e-12
        assert exact[1] >= sampled[1] - 1e-12


def test_a_full_circle_drives_both_axes_at_the_feed() -> None:
    circle = Arc(start=(0.0, 0.0), end=(0.0, 0.0), center=(5.0, 0.0), clockwise=False)
    program = Program(segments=(circle,), feedrate=6000.0, acceleration=1000.0)
    assert axis_speed_peaks(program) == [(100.0, 100.0)]


def test_an_override_beyond_the_limit_names_segment_axis_speed_and_limit() -> None:
    line = Line(start=(0.0, 0.0), end=(0.0, 10.0))
    arc = Arc(start=(0.0, 10.0), end=(2.0, 12.0), center=(2.0, 10.0), clockwise=True,
              feedrate=20000.0)
    program = Program(segments=(line, arc), feedrate=2000.0, acceleration=1000.0)
    check_axis_speeds(program, (400.0, 400.0))  # 333 mm/s is within
    # The quarter arc from angle pi to pi/2 (cw) turns its tangent from +y to +x: both axes
    # reach the feed, 20,000 / 60 mm/s; the limit allows 15,000 mm/min.
    with pytest.raises(PathError, match=(
            r"^segment 1 \(arc\): feedrate 20000 mm/min drives axis x at 333.333 mm/s, above its "
            r"speed limit 250 mm/s \(max_velocity; this segment allows at most 15000 mm/min\)$")):
        check_axis_speeds(program, (250.0, 250.0))
