"""Machine limits of the feed planner and the path-level limits they give each piece of path.

Per axis ``i`` (X, Y): speed ``v_i`` (mm/s), acceleration ``a_i`` (mm/s^2), jerk ``j_i``
(mm/s^3); the rapid feed (G0) in mm/min. With path speed ``s'``, acceleration ``s''`` and
jerk ``s'''``, unit tangent ``T``, curvature ``k`` and unit normal ``N``, the Cartesian motion is

    v = T s',   a = T s'' + N k s'^2,   j = T (s''' - k^2 s'^3) + N 3 k s' s''.

On a line every axis gets the share ``|T_i|`` of the path quantity, so the path limits are
``min_i v_i / |T_i|`` (and likewise for ``a`` and ``j``). On an arc the direction turns, so the
isotropic limits ``V, A, J = min_i`` apply to the vector norms, which bound every axis:
centripetal ``V^2 k <= ARC_NORMAL_SHARE A``; tangential ``A_t = sqrt(A^2 - (V^2 k)^2)``; the
jerk terms ``k^2 V^3 <= 0.1 J`` and ``3 k V A_t <= 0.1 J`` leave ``PROFILE_JERK_SHARE J`` for
``s'''``. The remaining share ``STEP_JERK_SHARE`` is kept for curvature steps at junctions,
where the acceleration jumps by ``v^2 |dk|`` within one sample (see :mod:`.planner`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

from ._validation import check_positive
from .errors import PathError
from .geometry import Arc, Program, Segment

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = [
    "ARC_NORMAL_SHARE",
    "PROFILE_JERK_SHARE",
    "STEP_JERK_SHARE",
    "MachineLimits",
    "PathLimits",
    "axis_speed_peaks",
    "check_axis_speeds",
    "path_limits",
    "path_limits_of",
]

ARC_NORMAL_SHARE = 0.5
"""Share of the acceleration limit an arc may use for centripetal acceleration."""
PROFILE_JERK_SHARE = 0.5
"""Share of the jerk limit the tangential profile (``s'''``) may use."""
ARC_JERK_SHARE = 0.1
"""Share of the jerk limit for each of the two arc terms ``k^2 s'^3`` and ``3 k s' s''``."""
STEP_JERK_SHARE = 0.25
"""Share of the jerk limit (times Ts) a curvature step at a junction may use."""


@dataclass(frozen=True)
class MachineLimits:
    """Per-axis limits of the X/Y machine.

    Attributes:
        velocity: Axis speed limits (X, Y) in mm/s.
        acceleration: Axis acceleration limits (X, Y) in mm/s^2.
        jerk: Axis jerk limits (X, Y) in mm/s^3.
        rapid_feed: Path feed of G0 moves in mm/min (also capped by ``velocity``).
    """

    velocity: tuple[float, float] = (250.0, 250.0)
    acceleration: tuple[float, float] = (1000.0, 1000.0)
    jerk: tuple[float, float] = (50000.0, 50000.0)
    rapid_feed: float = 6000.0

    def __post_init__(self) -> None:
        """Check that every limit is finite and > 0."""
        for name, unit in (("velocity", "mm/s"), ("acceleration", "mm/s^2"),
                           ("jerk", "mm/s^3")):
            values = tuple(float(v) for v in getattr(self, name))
            if len(values) != 2:
                raise ValueError(f"machine {name} needs 2 values (X, Y), got {values}")
            for axis, value in zip("xy", values, strict=True):
                check_positive(value, name=f"machine {name} {axis}", unit=unit)
            object.__setattr__(self, name, values)
        object.__setattr__(self, "rapid_feed",
                           check_positive(self.rapid_feed, name="rapid_feed", unit="mm/min"))

    @functools.cached_property
    def isotropic(self) -> tuple[float, float, float]:
        """Return ``(V, A, J)``: the smallest axis limits (bounds on the vector norms)."""
        return min(self.velocity), min(self.acceleration), min(self.jerk)


class PathLimits(NamedTuple):
    """Limits of the path speed profile along one piece (a named tuple: cheap to build).

    Attributes:
        speed: Speed limit in mm/s (feed, axes, curvature).
        accel: Tangential acceleration limit in mm/s^2.
        jerk: Tangential jerk limit (of ``s'''``) in mm/s^3.
    """

    speed: float
    accel: float
    jerk: float


def _projected(values: tuple[float, float], direction: tuple[float, float]) -> float:
    """Return ``min_i values_i / |direction_i|`` over the axes the unit ``direction`` moves."""
    dx, dy = abs(direction[0]), abs(direction[1])
    if dx <= 1e-12:
        return values[1] / dy
    if dy <= 1e-12:
        return values[0] / dx
    return min(values[0] / dx, values[1] / dy)


def path_limits_of(direction: tuple[float, float], radius: float, feed_mm_s: float,
                   limits: MachineLimits) -> PathLimits:
    """Return the path limits of a line of unit ``direction`` or an arc of ``radius`` (mm).

    Args:
        direction: Unit direction of a line (ignored for arcs).
        radius: Arc radius in mm; 0 for a line.
        feed_mm_s: Programmed feed in mm/s.
        limits: The machine's limits.

    Returns:
        The speed, tangential acceleration and tangential jerk limits.
    """
    if radius <= 0.0:
        return PathLimits(min(feed_mm_s, _projected(limits.velocity, direction)),
                          _projected(limits.acceleration, direction),
                          PROFILE_JERK_SHARE * _projected(limits.jerk, direction))
    v_iso, a_iso, j_iso = limits.isotropic
    kappa = 1.0 / radius
    speed = min(feed_mm_s, v_iso, math.sqrt(ARC_NORMAL_SHARE * a_iso / kappa),
                (ARC_JERK_SHARE * j_iso / kappa**2) ** (1.0 / 3.0))
    normal = speed * speed * kappa
    accel = min(math.sqrt(a_iso * a_iso - normal * normal),
                ARC_JERK_SHARE * j_iso / (3.0 * kappa * speed))
    return PathLimits(speed, accel, PROFILE_JERK_SHARE * j_iso)


def path_limits(segment: Segment, feed_mm_s: float, limits: MachineLimits) -> PathLimits:
    """Return the path limits of one piece (see the module docstring and :func:`path_limits_of`).

    Args:
        segment: The line or arc.
        feed_mm_s: Programmed feed in mm/s.
        limits: The machine's limits.
    """
    if isinstance(segment, Arc):
        return path_limits_of((1.0, 0.0), segment.radius, feed_mm_s, limits)
    return path_limits_of(segment.direction, 0.0, feed_mm_s, limits)


def _peak_share(segment: Segment) -> tuple[float, float]:
    """The largest ``|T_x|`` and ``|T_y|`` of the unit tangent along ``segment``.

    A line keeps its direction. An arc's tangent turns with the polar angle θ (``T`` is
    ``(-sin θ, cos θ)`` up to sign): ``|T_x|`` peaks at 1 where the sweep passes θ = ±π/2,
    ``|T_y|`` where it passes θ = 0 or π; elsewhere at an end of the sweep.
    """
    if not isinstance(segment, Arc):
        length = segment.length()
        dx, dy = segment.end[0] - segment.start[0], segment.end[1] - segment.start[1]
        return abs(dx) / length, abs(dy) / length
    if segment.is_full_circle or abs(segment.sweep) >= math.pi:
        return 1.0, 1.0
    low = min(segment.start_angle, segment.start_angle + segment.sweep)
    high = max(segment.start_angle, segment.start_angle + segment.sweep)

    def passes(angle: float) -> bool:  # some angle + n*pi lies in [low, high]
        return math.floor((high - angle) / math.pi) >= math.ceil((low - angle) / math.pi)

    ends = (low, high)
    share_x = 1.0 if passes(math.pi / 2) else max(abs(math.sin(a)) for a in ends)
    share_y = 1.0 if passes(0.0) else max(abs(math.cos(a)) for a in ends)
    return share_x, share_y


def axis_speed_peaks(program: Program) -> list[tuple[float, float]]:
    """Per segment, the largest X and Y axis speeds (mm/s) its programmed feed asks for."""
    peaks = []
    for index, segment in enumerate(program.segments):
        feed = program.segment_feedrate(index) / 60.0
        share_x, share_y = _peak_share(segment)
        peaks.append((feed * share_x, feed * share_y))
    return peaks


def check_axis_speeds(program: Program, velocity: Sequence[float]) -> None:
    """Refuse a program whose feedrate would drive an axis past its speed limit.

    Args:
        program: A validated program (feedrates in mm/min).
        velocity: Axis speed limits (X, Y) in mm/s.

    Raises:
        PathError: names the segment, the axis, the speed the feed asks for and the limit.
    """
    for index, peaks in enumerate(axis_speed_peaks(program)):
        for axis, peak, limit in zip("xy", peaks, velocity, strict=True):
            if peak > limit * (1.0 + 1e-12):
                feed = program.segment_feedrate(index)
                raise PathError(
                    f"segment {index} ({program.segments[index].kind}): feedrate {feed:g} mm/min "
                    f"drives axis {axis} at {peak:g} mm/s, above its speed limit {limit:g} mm/s "
                    f"(max_velocity; this segment allows at most {limit * feed / peak:g} "
                    "mm/min)")
