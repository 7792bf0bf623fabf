"""Path geometry of a bi-axial (X/Y) contouring program: lines, circular arcs, programs.

Units: positions and lengths in mm, arc-length parameter ``s`` in mm, feedrates in mm/min
(as programmed), accelerations in mm/s^2, times in s.

Geometry conventions:

* ``Line(start, end)`` is the straight segment from ``start`` to ``end``.
* ``Arc(start, end, center, clockwise)`` sweeps from ``start`` to ``end`` around ``center``;
  counter-clockwise (``clockwise=False``) is the positive angular direction in the usual XY
  sense. ``start == end`` (within 1e-9 mm) is a full circle (360 degrees). The radius is
  ``|start - center|``; :func:`validate_program` rejects arcs whose ``|end - center|`` differs by
  more than the radius tolerance. Inside that tolerance the radius is blended linearly along the
  arc so that the arc starts and ends exactly at its declared points.
* Every segment offers ``length()``, ``point_at(s)``, ``tangent_at(s)``,
  ``curvature_normal_at(s)`` and ``distance(points)``. With ``s(t)`` the path parameter, the
  Cartesian motion is ``p = point_at(s)``, ``v = tangent_at(s) * s_dot`` and
  ``a = tangent_at(s) * s_ddot + curvature_normal_at(s) * s_dot**2``, where
  ``curvature_normal_at`` is the unit normal towards the centre divided by the radius (zero for
  lines).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np
import numpy.typing as npt

from ._validation import FloatArray, as_parameter, as_points
from .errors import GeometryError, ParameterError

__all__ = [
    "DEFAULT_RADIUS_TOLERANCE_MM",
    "DEFAULT_SETTLE_TIME_S",
    "MIN_LENGTH_MM",
    "Arc",
    "Line",
    "Point",
    "Program",
    "Segment",
]

Point = tuple[float, float]
"""An XY point in mm."""

MIN_LENGTH_MM = 1e-9
"""Shortest accepted segment length and radius (mm); also the full-circle tolerance."""

DEFAULT_RADIUS_TOLERANCE_MM = 1e-4
"""Default tolerance (mm) for arc radius mismatch and for gaps between segments."""

DEFAULT_SETTLE_TIME_S = 0.3
"""Default hold time (s) at the end point of a program."""

_TWO_PI = 2.0 * math.pi


def _as_point(value: Any, *, name: str) -> Point:
    """Convert a pair of numbers to an ``(x, y)`` tuple of floats (mm)."""
    try:
        x, y = value
        return (float(x), float(y))
    except (TypeError, ValueError) as exc:
        raise GeometryError(
            f"{name} must be a pair of numbers (x, y) in mm, got {value!r}"
        ) from exc


def _as_optional_feedrate(value: Any, *, name: str) -> float | None:
    """Convert a feedrate override to float, keeping ``None``."""
    if value is None:
        return None
    try:
        return float(value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be a number in mm/min or None, got {value!r}") from exc


def _vec(point: Point) -> FloatArray:
    """Return a point or vector as a float64 array of shape (2,)."""
    return np.asarray(point, dtype=np.float64)


def _hypot_rows(vectors: FloatArray) -> FloatArray:
    """Euclidean norm of each row of an (N, 2) array."""
    return np.hypot(vectors[:, 0], vectors[:, 1])


@dataclass(frozen=True)
class Line:
    """Straight segment from ``start`` to ``end``.

    Attributes:
        start: Start point (mm).
        end: End point (mm).
        feedrate: Feedrate override in mm/min; ``None`` uses the program default.
    """

    start: Point
    end: Point
    feedrate: float | None = None

    kind: ClassVar[Literal["line"]] = "line"

    def __post_init__(self) -> None:
        """Normalise points to float tuples and the feedrate to float."""
        object.__setattr__(self, "start", _as_point(self.start, name="Line.start"))
        object.__setattr__(self, "end", _as_point(self.end, name="Line.end"))
        object.__setattr__(
            self, "feedrate", _as_optional_feedrate(self.feedrate, name="Line.feedrate")
        )

    @classmethod
    def trusted(cls, start: Point, end: Point, feedrate: float | None) -> Line:
        """Return a line from values that are already floats, skipping their normalisation.

        For hot paths (the G64 blender builds one piece per programmed block); the caller
        guarantees float tuples and a float or ``None`` feedrate.
        """
        line = object.__new__(cls)
        vars(line).update(start=start, end=end, feedrate=feedrate)
        return line

    def length(self) -> float:
        """Return the segment length in mm."""
        return math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1])

    @property
    def direction(self) -> Point:
        """Unit direction vector from start to end (dimensionless)."""
        length = self.length()
        return ((self.end[0] - self.start[0]) / length, (self.end[1] - self.start[1]) / length)

    def point_at(self, s: npt.ArrayLike) -> FloatArray:
        """Return the points at arc length ``s`` (mm) from the start.

        ``s`` is clipped to ``[0, length]``; ``s <= 0`` returns ``start`` and ``s >= length``
        returns ``end`` exactly.

        Args:
            s: Arc-length parameter(s) in mm, scalar or shape (N,).

        Returns:
            Points in mm, shape (N, 2).
        """
        length = self.length()
        s_arr = np.clip(as_parameter(s), 0.0, length)
        start = _vec(self.start)
        delta = _vec(self.end) - start
        points = start + (s_arr / length)[:, None] * delta
        points[s_arr <= 0.0] = self.start
        points[s_arr >= length] = self.end
        return points

    def tangent_at(self, s: npt.ArrayLike) -> FloatArray:
        """Return the unit tangent (direction of travel) at ``s``, shape (N, 2)."""
        count = as_parameter(s).size
        return np.tile(_vec(self.direction), (count, 1))

    def curvature_normal_at(self, s: npt.ArrayLike) -> FloatArray:
        """Return the curvature vector (1/mm) at ``s``: zero for a line, shape (N, 2)."""
        return np.zeros((as_parameter(s).size, 2))

    def distance(self, points: npt.ArrayLike) -> FloatArray:
        """Return the exact shortest distance (mm) from each point to the finite segment.

        The foot of the perpendicular is clamped to the end points.

        Args:
            points: Points in mm, shape (N, 2).

        Returns:
            Distances in mm, shape (N,).
        """
        pts = as_points(points, name="points")
        start = _vec(self.start)
        delta = _vec(self.end) - start
        rel = pts - start
        fraction = np.clip(rel @ delta / float(delta @ delta), 0.0, 1.0)
        return _hypot_rows(rel - fraction[:, None] * delta)


@dataclass(frozen=True)
class Arc:
    """Circular arc from ``start`` to ``end`` around ``center``.

    Attributes:
        start: Start point (mm).
        end: End point (mm); equal to ``start`` for a full circle.
        center: Centre point (mm).
        clockwise: ``True`` for clockwise (G02), ``False`` for counter-clockwise (G03).
        feedrate: Feedrate override in mm/min; ``None`` uses the program default.
    """

    start: Point
    end: Point
    center: Point
    clockwise: bool
    feedrate: float | None = None

    kind: ClassVar[Literal["arc"]] = "arc"

    def __post_init__(self) -> None:
        """Normalise points to float tuples, the direction to bool, the feedrate to float."""
        object.__setattr__(self, "start", _as_point(self.start, name="Arc.start"))
        object.__setattr__(self, "end", _as_point(self.end, name="Arc.end"))
        object.__setattr__(self, "center", _as_point(self.center, name="Arc.center"))
        if not isinstance(self.clockwise, bool | np.bool_):
            raise ParameterError(f"Arc.clockwise must be a bool, got {self.clockwise!r}")
        object.__setattr__(self, "clockwise", bool(self.clockwise))
        object.__setattr__(
            self, "feedrate", _as_optional_feedrate(self.feedrate, name="Arc.feedrate")
        )

    @classmethod
    def trusted(cls, start: Point, end: Point, center: Point, clockwise: bool,
                feedrate: float | None) -> Arc:
        """Return an arc from values that are already floats and a bool, skipping checks.

        For hot paths (the G64 blender builds one blend arc per corner); see
        :meth:`Line.trusted`.
        """
        arc = object.__new__(cls)
        vars(arc).update(start=start, end=end, center=center, clockwise=clockwise,
                         feedrate=feedrate)
        return arc

    @property
    def start_radius(self) -> float:
        """Return ``|start - center|`` in mm."""
        return math.hypot(self.start[0] - self.center[0], self.start[1] - self.center[1])

    @property
    def end_radius(self) -> float:
        """Return ``|end - center|`` in mm."""
        return math.hypot(self.end[0] - self.center[0], self.end[1] - self.center[1])

    @property
    def radius(self) -> float:
        """Nominal radius in mm: the mean of the start and end radii (equal when consistent)."""
        if self.is_full_circle:
            return self.start_radius
        return 0.5 * (self.start_radius + self.end_radius)

    @property
    def is_full_circle(self) -> bool:
        """``True`` if start and end coincide within 1e-9 mm (a 360 degree arc)."""
        gap = math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1])
        return gap <= MIN_LENGTH_MM

    @property
    def start_angle(self) -> float:
        """Polar angle of ``start`` about ``center`` in rad, in (-pi, pi]."""
        return math.atan2(self.start[1] - self.center[1], self.start[0] - self.center[0])

    @property
    def end_angle(self) -> float:
        """Polar angle of ``end`` about ``center`` in rad, in (-pi, pi]."""
        return math.atan2(self.end[1] - self.center[1], self.end[0] - self.center[0])

    @property
    def sweep(self) -> float:
        """Signed swept angle in rad: positive CCW in (0, 2pi], negative CW in [-2pi, 0)."""
        if self.is_full_circle:
            return -_TWO_PI if self.clockwise else _TWO_PI
        if self.clockwise:
            return -((self.start_angle - self.end_angle) % _TWO_PI)
        return (self.end_angle - self.start_angle) % _TWO_PI

    def length(self) -> float:
        """Return the arc length ``radius * |sweep|`` in mm."""
        return self.radius * abs(self.sweep)

    def _angle_and_radius(self, s: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return clipped ``s`` (mm), the polar angle (rad) and the blended radius (mm)."""
        length = self.length()
        s_arr = np.clip(as_parameter(s), 0.0, length)
        fraction = s_arr / length
        angle = self.start_angle + self.sweep * fraction
        r0 = self.start_radius
        radius = r0 + (self.end_radius - r0) * fraction
        return s_arr, angle, radius

    def point_at(self, s: npt.ArrayLike) -> FloatArray:
        """Return the points at arc length ``s`` (mm) from the start.

        ``s`` is clipped to ``[0, length]``; ``s <= 0`` returns ``start`` and ``s >= length``
        returns ``end`` exactly.

        Args:
            s: Arc-length parameter(s) in mm, scalar or shape (N,).

        Returns:
            Points in mm, shape (N, 2).
        """
        s_arr, angle, radius = self._angle_and_radius(s)
        points = np.column_stack(
            (self.center[0] + radius * np.cos(angle), self.center[1] + radius * np.sin(angle))
        )
        points[s_arr <= 0.0] = self.start
        points[s_arr >= self.length()] = self.end
        return points

    def tangent_at(self, s: npt.ArrayLike) -> FloatArray:
        """Return the unit tangent (direction of travel) at ``s``, shape (N, 2)."""
        _, angle, _ = self._angle_and_radius(s)
        sign = -1.0 if self.clockwise else 1.0
        return np.column_stack((-sign * np.sin(angle), sign * np.cos(angle)))

    def curvature_normal_at(self, s: npt.ArrayLike) -> FloatArray:
        """Return the curvature vector at ``s`` in 1/mm: unit normal to the centre / radius.

        Args:
            s: Arc-length parameter(s) in mm, scalar or shape (N,).

        Returns:
            Curvature vectors in 1/mm, shape (N, 2); multiply by ``s_dot**2`` (mm^2/s^2) to get
            the centripetal acceleration in mm/s^2.
        """
        _, angle, _ = self._angle_and_radius(s)
        return np.column_stack((-np.cos(angle), -np.sin(angle))) / self.radius

    def distance(self, points: npt.ArrayLike) -> FloatArray:
        """Return the exact shortest distance (mm) from each point to the arc.

        A point whose polar angle lies within the swept range is ``| |p - c| - R |`` from the
        arc; any other point is nearest to one of the two end points.

        Args:
            points: Points in mm, shape (N, 2).

        Returns:
            Distances in mm, shape (N,).
        """
        pts = as_points(points, name="points")
        rel = pts - _vec(self.center)
        to_circle = np.abs(_hypot_rows(rel) - self.radius)
        if self.is_full_circle:
            return to_circle
        sweep = self.sweep
        polar = np.arctan2(rel[:, 1], rel[:, 0])
        travelled = (math.copysign(1.0, sweep) * (polar - self.start_angle)) % _TWO_PI
        to_ends = np.minimum(
            _hypot_rows(pts - _vec(self.start)), _hypot_rows(pts - _vec(self.end))
        )
        return np.where(travelled <= abs(sweep), to_circle, to_ends)


Segment = Line | Arc
"""A path segment."""


@dataclass(frozen=True)
class Program:
    """A contouring program: connected segments plus feed and acceleration limits.

    Attributes:
        segments: The segments in execution order; each starts where the previous one ends.
        feedrate: Default path feedrate in mm/min (segments may override it).
        acceleration: Path acceleration limit in mm/s^2.
        settle_time: Hold time at the end point in s.
    """

    segments: tuple[Segment, ...]
    feedrate: float
    acceleration: float
    settle_time: float = DEFAULT_SETTLE_TIME_S

    def __post_init__(self) -> None:
        """Normalise ``segments`` to a tuple and the scalars to float."""
        object.__setattr__(self, "segments", tuple(self.segments))
        for name in ("feedrate", "acceleration", "settle_time"):
            value = getattr(self, name)
            try:
                object.__setattr__(self, name, float(value))
            except (TypeError, ValueError) as exc:
                raise ParameterError(f"program {name} must be a number, got {value!r}") from exc

    @property
    def start_point(self) -> Point:
        """Start point of the first segment (mm)."""
        return self.segments[0].start

    @property
    def end_point(self) -> Point:
        """End point of the last segment (mm)."""
        return self.segments[-1].end

    def segment_feedrate(self, index: int) -> float:
        """Return the effective feedrate of segment ``index`` in mm/min."""
        override = self.segments[index].feedrate
        return self.feedrate if override is None else override
