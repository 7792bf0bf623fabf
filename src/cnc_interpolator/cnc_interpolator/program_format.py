"""Program format: validation of a program and its plain dictionary (JSON/YAML) form.

:func:`validate_program` checks a :class:`~cnc_interpolator.geometry.Program`.

Dictionary format (plain JSON/YAML) read by :func:`program_from_dict` and written by
:func:`program_to_dict`::

    {"feedrate": 2000.0,          # mm/min, program default feedrate (required, > 0)
     "acceleration": 2000.0,      # mm/s^2, path acceleration limit (required, > 0)
     "settle_time": 0.3,          # s, hold at the end point (optional, default 0.3, >= 0)
     "segments": [                # required, at least one segment
         {"type": "line", "start": [0, 0], "end": [10, 10]},
         {"type": "arc", "start": [10, 10], "end": [10, 10], "center": [15, 10],
          "direction": "ccw", "feedrate": 1000.0}]}

Segment keys: ``type`` (``"line"`` or ``"arc"``), ``start`` ``[x, y]`` in mm (may be omitted
after the first segment; it then equals the previous segment's end), ``end`` ``[x, y]`` in mm,
``feedrate`` in mm/min (optional override; ``null`` or absent means the program default) and,
for arcs, ``center`` ``[x, y]`` in mm and ``direction`` (``"cw"`` or ``"ccw"``). Unknown keys and
unknown segment types are errors. :func:`program_to_dict` always writes ``start`` and
``settle_time`` explicitly, and ``feedrate`` only where a segment overrides it; the round trip
``program_from_dict(program_to_dict(p)) == p`` is exact (floats are kept bit for bit, also
through ``json.dumps``/``json.loads``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from ._validation import check_non_negative, check_positive
from .errors import GeometryError, ProgramFormatError, format_number
from .geometry import (
    DEFAULT_RADIUS_TOLERANCE_MM,
    DEFAULT_SETTLE_TIME_S,
    MIN_LENGTH_MM,
    Arc,
    Line,
    Point,
    Program,
    Segment,
)

__all__ = [
    "program_from_dict",
    "program_to_dict",
    "validate_program",
]


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------


def _label(index: int, segment: Segment) -> str:
    """Return ``"segment <index> (<kind>)"`` for messages."""
    return f"segment {index} ({segment.kind})"


def _fmt_point(point: Point) -> str:
    """Format a point for messages."""
    return f"({format_number(point[0])}, {format_number(point[1])})"


def _check_finite_points(index: int, segment: Segment) -> None:
    """Reject NaN/inf coordinates."""
    named: list[tuple[str, Point]] = [("start", segment.start), ("end", segment.end)]
    if isinstance(segment, Arc):
        named.append(("center", segment.center))
    for name, point in named:
        for axis, value in zip("xy", point, strict=True):
            if not math.isfinite(value):
                raise GeometryError(
                    f"{_label(index, segment)}: {name} {axis}={value!r} mm is not finite"
                )


def _check_line(index: int, line: Line) -> None:
    """Reject zero-length lines."""
    length = line.length()
    if length < MIN_LENGTH_MM:
        raise GeometryError(
            f"{_label(index, line)}: length {format_number(length)} mm is below the minimum "
            f"{format_number(MIN_LENGTH_MM)} mm"
        )


def _check_arc(index: int, arc: Arc, radius_tolerance: float) -> None:
    """Reject zero radius, radius mismatch and zero sweep."""
    label = _label(index, arc)
    r_start, r_end = arc.start_radius, arc.end_radius
    if r_start < MIN_LENGTH_MM:
        raise GeometryError(
            f"{label}: radius |start-centre|={format_number(r_start)} mm is below the minimum "
            f"{format_number(MIN_LENGTH_MM)} mm"
        )
    mismatch = abs(r_end - r_start)
    if mismatch > radius_tolerance:
        raise GeometryError(
            f"{label}: radius mismatch |start-centre|={format_number(r_start)} mm vs "
            f"|end-centre|={format_number(r_end)} mm (difference {format_number(mismatch)} mm) "
            f"exceeds tolerance {format_number(radius_tolerance)} mm"
        )
    length = arc.length()
    if length < MIN_LENGTH_MM:
        raise GeometryError(
            f"{label}: arc length {format_number(length)} mm is below the minimum "
            f"{format_number(MIN_LENGTH_MM)} mm (start and end lie on the same ray; use "
            "start == end for a full circle)"
        )


def _check_segment(index: int, segment: Segment, radius_tolerance: float) -> None:
    """Validate one segment on its own (not its connection to the previous one)."""
    if not isinstance(segment, Line | Arc):
        raise GeometryError(f"segment {index}: expected Line or Arc, got {type(segment).__name__}")
    _check_finite_points(index, segment)
    if segment.feedrate is not None:
        check_positive(
            segment.feedrate, name=f"{_label(index, segment)}: feedrate override", unit="mm/min"
        )
    if isinstance(segment, Line):
        _check_line(index, segment)
    else:
        _check_arc(index, segment, radius_tolerance)


def _check_connection(index: int, segment: Segment, previous_end: Point, tolerance: float) -> None:
    """Reject a segment that does not start at the previous segment's end."""
    gap = math.hypot(segment.start[0] - previous_end[0], segment.start[1] - previous_end[1])
    if gap > tolerance:
        raise GeometryError(
            f"{_label(index, segment)}: start {_fmt_point(segment.start)} mm is "
            f"{format_number(gap)} mm from the previous segment's end {_fmt_point(previous_end)}"
            f" mm; gap exceeds tolerance {format_number(tolerance)} mm"
        )


def validate_program(
    program: Program, *, radius_tolerance: float = DEFAULT_RADIUS_TOLERANCE_MM
) -> None:
    """Check a program and raise on the first problem found.

    Checks: at least one segment; program feedrate (mm/min) and acceleration (mm/s^2) finite
    and > 0; settle_time (s) finite and >= 0; every coordinate finite; feedrate overrides finite
    and > 0; lines at least 1e-9 mm long; arcs with radius >= 1e-9 mm, ``|end-centre|`` within
    ``radius_tolerance`` of ``|start-centre|`` and non-zero length; every segment starting within
    ``radius_tolerance`` of the previous segment's end.

    Args:
        program: The program to check.
        radius_tolerance: Tolerance in mm for radius mismatch and segment gaps (finite, > 0).

    Raises:
        PathError: A :class:`GeometryError` or :class:`ParameterError` naming the quantity,
            segment index, value and limit.
    """
    tolerance = check_positive(radius_tolerance, name="radius_tolerance", unit="mm")
    if len(program.segments) == 0:
        raise GeometryError("program has no segments (at least 1 required)")
    check_positive(program.feedrate, name="program feedrate", unit="mm/min")
    check_positive(program.acceleration, name="program acceleration", unit="mm/s^2")
    check_non_negative(program.settle_time, name="program settle_time", unit="s")
    previous_end: Point | None = None
    for index, segment in enumerate(program.segments):
        _check_segment(index, segment, tolerance)
        if previous_end is not None:
            _check_connection(index, segment, previous_end, tolerance)
        previous_end = segment.end


# --------------------------------------------------------------------------------------------
# Dictionary (JSON/YAML) form
# --------------------------------------------------------------------------------------------

_PROGRAM_KEYS = ("feedrate", "acceleration", "settle_time", "segments")
_REQUIRED_PROGRAM_KEYS = ("feedrate", "acceleration", "segments")
_SEGMENT_KEYS: dict[str, tuple[str, ...]] = {
    "line": ("type", "start", "end", "feedrate"),
    "arc": ("type", "start", "end", "center", "direction", "feedrate"),
}
_DIRECTIONS = {"cw": True, "ccw": False}


def _segment_to_dict(segment: Segment) -> dict[str, Any]:
    """Return the dictionary form of one segment."""
    entry: dict[str, Any] = {
        "type": segment.kind,
        "start": [float(segment.start[0]), float(segment.start[1])],
        "end": [float(segment.end[0]), float(segment.end[1])],
    }
    if isinstance(segment, Arc):
        entry["center"] = [float(segment.center[0]), float(segment.center[1])]
        entry["direction"] = "cw" if segment.clockwise else "ccw"
    if segment.feedrate is not None:
        entry["feedrate"] = float(segment.feedrate)
    return entry


def program_to_dict(program: Program) -> dict[str, Any]:
    """Return the plain dictionary form of a program (see the module docstring).

    Args:
        program: The program.

    Returns:
        A dictionary of floats, strings and lists that ``json.dumps`` and ``yaml.safe_dump``
        accept.
    """
    return {
        "feedrate": float(program.feedrate),
        "acceleration": float(program.acceleration),
        "settle_time": float(program.settle_time),
        "segments": [_segment_to_dict(segment) for segment in program.segments],
    }


def _check_keys(
    mapping: Mapping[str, Any], *, allowed: Sequence[str], required: Sequence[str], where: str
) -> None:
    """Reject unknown and missing keys."""
    allowed_text = ", ".join(sorted(allowed))
    for key in mapping:
        if key not in allowed:
            raise ProgramFormatError(f"{where}: unknown key {key!r} (allowed: {allowed_text})")
    missing = [key for key in required if key not in mapping]
    if missing:  # every missing key in one message, not one per attempt
        plural = "s" if len(missing) > 1 else ""
        names = ", ".join(repr(key) for key in missing)
        raise ProgramFormatError(f"{where}: missing required key{plural} {names}")


def _read_number(value: Any, *, where: str, unit: str) -> float:
    """Read an int or float (not bool, not str) as float."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ProgramFormatError(f"{where} must be a number in {unit}, got {value!r}")
    return float(value)


def _read_point(value: Any, *, where: str) -> Point:
    """Read an ``[x, y]`` list of numbers as a point in mm."""
    if isinstance(value, str | bytes) or not isinstance(value, Sequence) or len(value) != 2:
        raise ProgramFormatError(
            f"{where} must be a list [x, y] of two numbers in mm, got {value!r}"
        )
    return (
        _read_number(value[0], where=f"{where}[0]", unit="mm"),
        _read_number(value[1], where=f"{where}[1]", unit="mm"),
    )


def _read_direction(value: Any, *, where: str) -> bool:
    """Read ``"cw"``/``"ccw"`` as the ``clockwise`` flag."""
    if not isinstance(value, str) or value not in _DIRECTIONS:
        raise ProgramFormatError(f"{where} must be 'cw' or 'ccw', got {value!r}")
    return _DIRECTIONS[value]


def _segment_from_dict(index: int, entry: Any, previous_end: Point | None) -> Segment:
    """Build one segment from its dictionary form."""
    where = f"segment {index}"
    if not isinstance(entry, Mapping):
        raise ProgramFormatError(f"{where} must be a mapping, got {type(entry).__name__}")
    kind = entry.get("type")
    if not isinstance(kind, str) or kind not in _SEGMENT_KEYS:
        allowed = ", ".join(repr(name) for name in _SEGMENT_KEYS)
        raise ProgramFormatError(f"{where}: unknown segment type {kind!r} (allowed: {allowed})")
    required = ["type", "end"] + (["center", "direction"] if kind == "arc" else [])
    if previous_end is None:
        required.append("start")
    _check_keys(entry, allowed=_SEGMENT_KEYS[kind], required=required, where=f"{where} ({kind})")
    where = f"{where} ({kind})"
    if "start" in entry:
        start = _read_point(entry["start"], where=f"{where} start")
    elif previous_end is not None:
        start = previous_end
    else:  # not reached: _check_keys requires "start" for the first segment
        raise ProgramFormatError(f"{where}: missing required key 'start'")
    end = _read_point(entry["end"], where=f"{where} end")
    feedrate_value = entry.get("feedrate")
    feedrate = (
        None
        if feedrate_value is None
        else _read_number(feedrate_value, where=f"{where} feedrate", unit="mm/min")
    )
    if kind == "line":
        return Line(start=start, end=end, feedrate=feedrate)
    return Arc(
        start=start,
        end=end,
        center=_read_point(entry["center"], where=f"{where} center"),
        clockwise=_read_direction(entry["direction"], where=f"{where} direction"),
        feedrate=feedrate,
    )


def program_from_dict(
    data: Mapping[str, Any],
    *,
    validate: bool = True,
    radius_tolerance: float = DEFAULT_RADIUS_TOLERANCE_MM,
) -> Program:
    """Build a program from its plain dictionary form (see the module docstring).

    Args:
        data: The dictionary, e.g. from ``json.load`` or ``yaml.safe_load``.
        validate: Also run :func:`validate_program` on the result (default ``True``).
        radius_tolerance: Tolerance in mm passed to :func:`validate_program`.

    Returns:
        The program.

    Raises:
        ProgramFormatError: If the dictionary does not follow the format (unknown or missing
            keys, unknown segment type, wrong value types).
        PathError: If ``validate`` is set and the program is invalid.
    """
    if not isinstance(data, Mapping):
        raise ProgramFormatError(f"program must be a mapping, got {type(data).__name__}")
    _check_keys(data, allowed=_PROGRAM_KEYS, required=_REQUIRED_PROGRAM_KEYS, where="program")
    raw_segments = data["segments"]
    if isinstance(raw_segments, str | bytes | Mapping) or not isinstance(raw_segments, Sequence):
        raise ProgramFormatError(
            f"program segments must be a list, got {type(raw_segments).__name__}"
        )
    segments: list[Segment] = []
    for index, entry in enumerate(raw_segments):
        segments.append(_segment_from_dict(index, entry, segments[-1].end if segments else None))
    program = Program(
        segments=tuple(segments),
        feedrate=_read_number(data["feedrate"], where="program feedrate", unit="mm/min"),
        acceleration=_read_number(
            data["acceleration"], where="program acceleration", unit="mm/s^2"
        ),
        settle_time=_read_number(
            data.get("settle_time", DEFAULT_SETTLE_TIME_S), where="program settle_time", unit="s"
        ),
    )
    if validate:
        validate_program(program, radius_tolerance=radius_tolerance)
    return program
