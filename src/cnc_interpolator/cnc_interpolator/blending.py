"""G64 corner blending: the programmed moves become the commanded path of lines and arcs.

At a corner between two lines in G64 the path is rounded by the arc tangent to both lines.
With turning angle ``phi`` (rad) and blend radius ``R`` the arc starts and ends
``R tan(phi / 2)`` before and after the corner, and its midpoint lies
``R (1 / cos(phi / 2) - 1)`` from the corner, which is the farthest the blend gets from the
programmed path. ``R`` is the largest radius with that deviation at most the G64 P tolerance
(G64 without P: no tolerance, LinuxCNC's "best possible speed") and a tangent length within
what the previous blend left of the incoming line and half of the outgoing line
(:func:`tangent_room`), so neighbouring blends never overlap. Corners that involve an arc,
reversals, G61 (exact stop) and changes between rapid and feed moves are not blended; the
planner stops there unless the path is tangent.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

from .gcode.blocks import Block, Dwell, Move
from .geometry import Arc, Line, Point, Segment
from .pieces import PieceGeometry

if TYPE_CHECKING:
    from collections.abc import Iterable, Iterator

__all__ = ["SNAP_SHARE", "CommandedPiece", "blend_moves", "blend_radius", "tangent_room"]

_MIN_ANGLE = 1e-9  # rad: straighter corners are tangent
_MAX_ANGLE = math.pi - 1e-6  # rad: sharper corners are reversals, never blended
_MIN_PIECE_MM = 1e-9
SNAP_SHARE = 0.75
"""An incoming remainder up to this share of the outgoing line is blended away whole."""


class CommandedPiece(NamedTuple):
    """One piece of the commanded path (a named tuple: one is built per piece, cheaply).

    Attributes:
        segment: The line or arc in mm; ``feedrate`` in mm/min (``None``: rapid feed).
        line: Source line number of the move it comes from (for a blend, the first move).
        rapid: ``True`` for G0 pieces.
        stop_after: ``True`` if the machine must stop at the end of the piece (G61, dwell,
            or a corner that is not blended is decided later by the planner).
        blend_deviation: For a blend arc, its largest distance from the programmed corner in
            mm; 0 for pieces on the programmed path.
        dwell: Seconds to stand still after the piece (G4), 0 otherwise.
        geometry: Its length, radius and end vectors when the blender knows them already
            (blend arcs), else ``None`` (the planner computes them).
    """

    segment: Segment
    line: int
    rapid: bool
    stop_after: bool = False
    blend_deviation: float = 0.0
    dwell: float = 0.0
    geometry: PieceGeometry | None = None


Unit = tuple[float, float, float]
"""Unit direction (x, y) and length (mm) of a line."""


def _unit(start: Point, end: Point) -> Unit:
    """Return the unit direction and length of ``end - start``."""
    dx, dy = end[0] - start[0], end[1] - start[1]
    length = math.hypot(dx, dy)
    return dx / length, dy / length, length


def _blend_shape(phi: float, tangent_max: float,
                 tolerance: float | None) -> tuple[float, float, float]:
    """Return (blend radius in mm, ``tan(phi / 2)``, deviation per mm of radius).

    See :func:`blend_radius`; the deviation from the corner is ``radius * excess``.
    """
    half = 0.5 * phi
    tan_half = math.tan(half)
    radius = tangent_max / tan_half
    # 1/cos(h) - 1 = 2 sin^2(h/2) / cos(h), without cancellation for small angles.
    excess = 2.0 * math.sin(0.5 * half) ** 2 / math.cos(half)
    if tolerance is not None:
        radius = min(radius, tolerance / excess)
    return radius, tan_half, excess


def blend_radius(phi: float, tangent_max: float, tolerance: float | None) -> float:
    """Return the blend radius (mm) for turning angle ``phi`` (rad) between two lines.

    Args:
        phi: Turning angle between the line directions in rad, in (0, pi).
        tangent_max: Longest tangent length the lines leave for the blend, in mm.
        tolerance: G64 P in mm, ``None`` for no tolerance limit.

    Returns:
        The largest radius whose tangent length ``R tan(phi / 2)`` is at most
        ``tangent_max`` and whose deviation from the corner is at most ``tolerance``.
    """
    return _blend_shape(phi, tangent_max, tolerance)[0]


def tangent_room(available_in: float, len_out: float) -> float:
    """Return the longest tangent length (mm) a blend may take from its two lines.

    The blend may use what the previous blend left of the incoming line
    (``available_in``) and half of the outgoing line. When the incoming remainder is
    at most ``SNAP_SHARE`` of the outgoing line it is used up whole, so that blends of a
    chain of nearly equal short lines meet without a sliver of line between them (a sliver
    would be a curvature step at full speed).
    """
    if available_in <= SNAP_SHARE * len_out:
        return available_in
    return min(available_in, 0.5 * len_out)


Blend = tuple[Point, Point, Arc, float, PieceGeometry]
"""A corner blend: trimmed end of the incoming line, trimmed start of the outgoing one, the
blend arc, its deviation from the corner (mm) and its geometry."""


def _corner_blend(a: Line, a_unit: Unit, a_start: Point, b_unit: Unit, *,
                  tolerance: float | None, feed: float | None) -> Blend | None:
    """Return (trimmed end of ``a``, trimmed start of ``b``, blend arc, deviation) or None.

    ``a_unit`` and ``b_unit`` are the :func:`_unit` of the lines ``a`` and ``b``;
    ``a_start`` is where the remainder of ``a`` starts (after the previous blend).
    """
    ax, ay, _ = a_unit
    corner = a.end
    len_a = math.hypot(corner[0] - a_start[0], corner[1] - a_start[1])
    bx, by, len_b = b_unit
    cross = ax * by - ay * bx
    phi = math.atan2(abs(cross), ax * bx + ay * by)
    if not _MIN_ANGLE < phi < _MAX_ANGLE:
        return None
    room = tangent_room(len_a, len_b)
    radius, tan_half, excess = _blend_shape(phi, room, tolerance)
    tangent = radius * tan_half
    if room == len_a and tangent >= room * (1.0 - 1e-12):
        tangent, p_in = room, a_start  # the remainder of ``a`` is blended away whole
    else:
        p_in = (corner[0] - ax * tangent, corner[1] - ay * tangent)
    p_out = (corner[0] + bx * tangent, corner[1] + by * tangent)
    side = 1.0 if cross > 0.0 else -1.0  # left turn: centre on the left of travel
    centre = (p_in[0] - side * ay * radius, p_in[1] + side * ax * radius)
    deviation = radius * excess
    arc = Arc.trusted(p_in, p_out, centre, cross < 0.0, feed)
    # Tangents are the line directions; the curvature vector points to the centre.
    k_in = (-side * ay / radius, side * ax / radius)
    k_out = (-side * by / radius, side * bx / radius)
    geometry = PieceGeometry(radius * phi, radius, (0.0, 0.0), (ax, ay), k_in, (bx, by), k_out)
    return p_in, p_out, arc, deviation, geometry


def _blendable(a: Move, b: Move) -> bool:
    """Return ``True`` if the corner between moves ``a`` and ``b`` may be blended."""
    return (isinstance(a.segment, Line) and isinstance(b.segment, Line) and not a.exact_stop
            and a.rapid == b.rapid)


def _min_feed(a: float | None, b: float | None) -> float | None:
    """Return the smaller of two feeds (``None`` is the rapid feed)."""
    if a is None or b is None:
        return a if b is None else b
    return min(a, b)


def _piece(move: Move, start: Point, end: Point, **kwargs: float | bool) -> CommandedPiece | None:
    """Return the (trimmed) line piece of a move, or None if it became too short."""
    if math.hypot(end[0] - start[0], end[1] - start[1]) <= _MIN_PIECE_MM:
        return None
    line = Line.trusted(start, end, move.segment.feedrate)
    return CommandedPiece(line, move.line, move.rapid, **kwargs)  # type: ignore[arg-type]


def blend_moves(blocks: Iterable[Block]) -> Iterator[CommandedPiece]:
    """Turn programmed blocks into the commanded path, one look-ahead move at a time.

    Args:
        blocks: Moves and dwells from the G-code reader, in order.

    Yields:
        The commanded pieces in order: trimmed lines, blend arcs, unchanged arcs; dwells are
        attached to the piece before them (a dwell before any motion is dropped).
    """
    pending: Move | None = None
    start: Point | None = None  # start of the pending move's untrimmed remainder
    unit: Unit | None = None  # _unit of the pending line, once computed
    for block in blocks:
        if isinstance(block, Dwell):
            if pending is not None:
                yield from _flush(pending, start, stop=True, dwell=block.seconds)
                pending = None
            continue
        segment = block.segment
        if pending is None:
            pending, start, unit = block, segment.start, None
            continue
        assert start is not None
        blend, block_unit = None, None
        if _blendable(pending, block):
            a = pending.segment
            unit = _unit(a.start, a.end) if unit is None else unit
            block_unit = _unit(segment.start, segment.end)
            blend = _corner_blend(a, unit, start, block_unit,  # type: ignore[arg-type]
                                  tolerance=pending.tolerance,
                                  feed=_min_feed(a.feedrate, segment.feedrate))
        if blend is None:
            yield from _flush(pending, start, stop=pending.exact_stop)
            pending, start, unit = block, segment.start, block_unit
            continue
        p_in, p_out, arc, deviation, geometry = blend
        piece = _piece(pending, start, p_in)
        if piece is not None:
            yield piece
        yield CommandedPiece(arc, pending.line, pending.rapid, blend_deviation=deviation,
                             geometry=geometry)
        pending, start, unit = block, p_out, block_unit
    if pending is not None:
        yield from _flush(pending, start, stop=True)


def _flush(move: Move, start: Point | None, *, stop: bool,
           dwell: float = 0.0) -> Iterator[CommandedPiece]:
    """Yield the remainder of ``move`` from ``start`` to its end."""
    if isinstance(move.segment, Arc):
        yield CommandedPiece(move.segment, move.line, move.rapid, stop_after=stop, dwell=dwell)
        return
    assert start is not None
    piece = _piece(move, start, move.segment.end, stop_after=stop, dwell=dwell)
    if piece is not None:
        yield piece
