"""The standard test contours: segment factories and the thesis's experiment programs.

* :func:`circle` and :func:`line_at_angle` build single segments from polar descriptions;
* the test part of the main job: a 45 deg line of 20 mm, then a full CCW circle of radius 10 mm
  that starts at the line's end (exact stop between them), at 2000 mm/min;
* 45 deg and 30 deg lines and 10 mm circles at any feedrate, for the evaluation matrix.
"""

from __future__ import annotations

import math

from ._validation import check_positive
from .geometry import DEFAULT_SETTLE_TIME_S, Arc, Line, Point, Program

__all__ = [
    "DEFAULT_ACCELERATION",
    "circle",
    "circle_program",
    "line_at_angle",
    "line_program",
    "standard_test_part",
]

DEFAULT_ACCELERATION = 1000.0
"""Path acceleration (mm/s^2) of the standard programs."""


def circle(
    center: Point,
    radius: float,
    *,
    start_angle_deg: float = 0.0,
    clockwise: bool = False,
    feedrate: float | None = None,
) -> Arc:
    """Return a full circle (360 degree arc) starting at the given polar angle.

    Args:
        center: Centre in mm.
        radius: Radius in mm (> 0).
        start_angle_deg: Polar angle of the start (and end) point in degrees, CCW from +X.
        clockwise: Sweep direction.
        feedrate: Optional feedrate override in mm/min.

    Returns:
        An :class:`Arc` with ``start == end``.

    Raises:
        ParameterError: If ``radius`` is not finite and > 0.
    """
    r = check_positive(radius, name="circle radius", unit="mm")
    angle = math.radians(start_angle_deg)
    start = (center[0] + r * math.cos(angle), center[1] + r * math.sin(angle))
    return Arc(start=start, end=start, center=center, clockwise=clockwise, feedrate=feedrate)


def line_at_angle(
    start: Point, angle_deg: float, length: float, *, feedrate: float | None = None
) -> Line:
    """Return a line of the given length leaving ``start`` at ``angle_deg``.

    Args:
        start: Start point in mm.
        angle_deg: Direction in degrees, CCW from +X.
        length: Length in mm (> 0).
        feedrate: Optional feedrate override in mm/min.

    Returns:
        The :class:`Line`.

    Raises:
        ParameterError: If ``length`` is not finite and > 0.
    """
    ell = check_positive(length, name="line length", unit="mm")
    angle = math.radians(angle_deg)
    end = (start[0] + ell * math.cos(angle), start[1] + ell * math.sin(angle))
    return Line(start=start, end=end, feedrate=feedrate)


def line_program(angle_deg: float, feedrate: float, *, length: float = 30.0,
                 acceleration: float = DEFAULT_ACCELERATION) -> Program:
    """Return a straight line from the origin at ``angle_deg`` (deg) of ``length`` mm."""
    theta = math.radians(angle_deg)
    end = (length * math.cos(theta), length * math.sin(theta))
    return Program((Line((0.0, 0.0), end),), feedrate, acceleration, DEFAULT_SETTLE_TIME_S)


def circle_program(radius: float, feedrate: float, *, clockwise: bool = False,
                   acceleration: float = DEFAULT_ACCELERATION) -> Program:
    """Return a full circle of ``radius`` mm starting at the origin, centre at (radius, 0)."""
    arc = Arc((0.0, 0.0), (0.0, 0.0), (radius, 0.0), clockwise)
    return Program((arc,), feedrate, acceleration, DEFAULT_SETTLE_TIME_S)


def standard_test_part(
    feedrate: float = 2000.0, *, acceleration: float = DEFAULT_ACCELERATION
) -> Program:
    """Return the main job's part: a 45 deg line of 20 mm, then a circle of radius 10 mm."""
    end = (20.0 / math.sqrt(2.0), 20.0 / math.sqrt(2.0))
    line = Line((0.0, 0.0), end)
    full = Arc(end, end, (end[0] + 10.0, end[1]), False)
    return Program((line, full), feedrate, acceleration, DEFAULT_SETTLE_TIME_S)
