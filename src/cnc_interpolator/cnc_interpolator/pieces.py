"""What the feed planner needs of one piece of path, computed once: length, radius, end vectors."""

from __future__ import annotations

import math
from typing import NamedTuple

from .geometry import Arc, Line

__all__ = ["PieceGeometry", "Vector", "piece_geometry"]

Vector = tuple[float, float]


class PieceGeometry(NamedTuple):
    """What the planner needs of a piece, computed once (a named tuple: cheap to build).

    Attributes:
        length: Length in mm.
        radius: Arc radius in mm, 0 for a line.
        direction: Unit direction of a line (unused for arcs).
        t_start: Unit tangent at the start.
        k_start: Curvature vector (1/mm) at the start.
        t_end: Unit tangent at the end.
        k_end: Curvature vector (1/mm) at the end.
    """

    length: float
    radius: float
    direction: Vector
    t_start: Vector
    k_start: Vector
    t_end: Vector
    k_end: Vector


def piece_geometry(segment: Line | Arc) -> PieceGeometry:
    """Return the length, radius and end tangents/curvatures of a segment."""
    if isinstance(segment, Arc):
        radius, a0, sweep = segment.radius, segment.start_angle, segment.sweep
        sign = -1.0 if segment.clockwise else 1.0
        c0, s0 = math.cos(a0), math.sin(a0)
        c1, s1 = math.cos(a0 + sweep), math.sin(a0 + sweep)
        return PieceGeometry(radius * abs(sweep), radius, (0.0, 0.0), (-sign * s0, sign * c0),
                             (-c0 / radius, -s0 / radius), (-sign * s1, sign * c1),
                             (-c1 / radius, -s1 / radius))
    dx, dy = segment.end[0] - segment.start[0], segment.end[1] - segment.start[1]
    length = math.hypot(dx, dy)
    direction = (dx / length, dy / length)
    return PieceGeometry(length, 0.0, direction, direction, (0.0, 0.0), direction, (0.0, 0.0))
