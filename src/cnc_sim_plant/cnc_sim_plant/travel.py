"""Refusing a program that leaves the soft travel limits, before any motion (no ROS).

The latched /cnc/program carries the program as plain data (cnc_interpolator's program format:
segments ``line`` and ``arc`` with ``start``, ``end`` and, for arcs, ``center`` and
``direction``, coordinates in the run's ``axes`` order, mm). The extent of a line is its two end
points; that of an arc adds every point of the circle at 0, 90, 180 and 270 degrees that lies on
its sweep (a full circle when start and end coincide). The interpolator's path only blends
between these points, so a program whose extents lie inside the limits stays inside them.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from cnc_sim_plant.safety import AxisLimits

__all__ = ["program_travel_fault", "segment_extent"]

Point = tuple[float, float]


def _point(value: Any) -> Point:
    return float(value[0]), float(value[1])


def _on_sweep(angle: float, start: float, sweep: float, *, clockwise: bool) -> bool:
    turned = (start - angle) if clockwise else (angle - start)
    return turned % math.tau <= sweep


def segment_extent(segment: Mapping[str, Any]) -> tuple[Point, Point]:
    """Return ((min x, min y), (max x, max y)) of one segment of the program format, mm.

    Raises:
        KeyError, TypeError, ValueError: the segment is malformed.
    """
    start, end = _point(segment["start"]), _point(segment["end"])
    points = [start, end]
    if segment["type"] == "arc":
        cx, cy = _point(segment["center"])
        radius = math.hypot(start[0] - cx, start[1] - cy)
        clockwise = segment["direction"] == "cw"
        a0 = math.atan2(start[1] - cy, start[0] - cx)
        a1 = math.atan2(end[1] - cy, end[0] - cx)
        sweep = ((a0 - a1) if clockwise else (a1 - a0)) % math.tau
        if start == end:
            sweep = math.tau  # a full circle
        for i in range(4):
            angle = i * math.pi / 2
            if _on_sweep(angle, a0, sweep, clockwise=clockwise):
                points.append((cx + radius * math.cos(angle), cy + radius * math.sin(angle)))
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    return (min(xs), min(ys)), (max(xs), max(ys))


def program_travel_fault(program: Mapping[str, Any], axes: Sequence[str],
                         limits: Mapping[str, AxisLimits]) -> str | None:
    """Return why ``program`` leaves a soft limit (segment, axis, value, limit), or None.

    Args:
        program: The ``program`` entry of /cnc/program (the program format's dictionary).
        axes: The run's axes; the program's two coordinates are the first two.
        limits: Limits per axis of the machine (axes it lacks are not checked).

    Raises:
        KeyError, TypeError, ValueError: the program is malformed.
    """
    for index, segment in enumerate(program["segments"], start=1):
        low, high = segment_extent(segment)
        for column, axis in enumerate(axes[:2]):
            if axis not in limits:
                continue
            axis_limits = limits[axis]
            if high[column] > axis_limits.max_position:
                return (f"program segment {index} ({segment['type']}) takes axis {axis} to "
                        f"{high[column]:.6g} mm, beyond max_position "
                        f"{axis_limits.max_position:.6g} mm")
            if low[column] < axis_limits.min_position:
                return (f"program segment {index} ({segment['type']}) takes axis {axis} to "
                        f"{low[column]:.6g} mm, beyond min_position "
                        f"{axis_limits.min_position:.6g} mm")
    return None
