"""Circular-test figures on synthetic traces with known radial deviations."""

import math

import numpy as np
import pytest

from cnc_interpolator.circular import circle_figures
from cnc_interpolator.geometry import Arc

CENTRE = (10.0, 0.0)
RADIUS = 10.0


def _trace(radial_mm) -> tuple[Arc, np.ndarray]:
    theta = np.radians(np.linspace(180.0, 540.0, 3601))  # CCW full circle from the origin
    r = RADIUS + radial_mm(np.degrees(theta) % 360.0)
    points = np.column_stack([CENTRE[0] + r * np.cos(theta), CENTRE[1] + r * np.sin(theta)])
    return Arc((0.0, 0.0), (0.0, 0.0), CENTRE, False), points


def test_constant_radial_error_has_no_glitch() -> None:
    arc, points = _trace(lambda a: np.full_like(a, -0.002))  # 2 um inside everywhere
    figures = circle_figures(arc, points)
    assert figures.mean_radial_um == pytest.approx(-2.0, abs=1e-9)
    assert figures.circular_deviation_um == pytest.approx(0.0, abs=1e-9)
    assert figures.max_glitch_um == pytest.approx(0.0, abs=1e-9)
    assert sorted(figures.glitch_um) == [0.0, 90.0, 270.0]  # 180 deg is where it starts


def test_spike_after_a_reversal_is_measured_there_only() -> None:
    # A 5 um triangular spike peaking 5 deg after the X reversal at 90 deg, on a -2 um base.
    def radial(a):
        return -0.002 + 0.005 * np.clip(1.0 - np.abs(a - 95.0) / 5.0, 0.0, None)

    arc, points = _trace(radial)
    figures = circle_figures(arc, points)
    assert figures.glitch_um[90.0] == pytest.approx(5.0, abs=1e-6)
    assert figures.glitch_um[0.0] == pytest.approx(0.0, abs=1e-9)
    assert figures.glitch_um[270.0] == pytest.approx(0.0, abs=1e-9)
    assert figures.circular_deviation_um == pytest.approx(5.0, abs=1e-6)
    assert math.isclose(figures.max_glitch_um, figures.glitch_um[90.0])
