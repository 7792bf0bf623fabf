"""RS274NGC interpreter for a 2-axis (X/Y) contouring machine, the subset LinuxCNC documents.

Supported (LinuxCNC "G-code reference" meanings): G0, G1, G2, G3 (centre I/J, incremental by
default, G90.1/G91.1 switch; R form, R < 0 for more than 180 deg; full circles with centre
form; P1 turns), G17, G20/G21, G90/G91, G94 with F, G4 P dwell, G61 exact stop, G64 with and
without P, M2/M30, N words, ``(...)`` and ``;`` comments, ``%`` delimiters, any letter case
and spacing. Modal groups: two words of one group on a line are an error; motion is modal (a
bare ``X.. Y..`` line continues the last G0-G3).

Accepted as no-ops, because CAM post-processors put them in every header
(``G17 G21 G40 G49 G54 G80 G90 G94``) and on this machine they change nothing; their modal
state is recorded (:class:`_State` ``modes``) and two words of one group on a line are still
an error:

* G40 (cutter compensation off), G49 (tool length offset off) and G54 (the first work
  coordinate system, the only one, with zero offsets);
* G80 (canned cycle off): in LinuxCNC's motion group, so it cancels the motion mode, and a
  bare ``X.. Y..`` line after it is an error until G0-G3 is programmed again;
* M3/M4/M5 (spindle), M7/M8/M9 (coolant), S (spindle speed, >= 0) and T (tool number, a
  non-negative integer, without M6): **this machine has no spindle, coolant or tool changer**,
  so the words are checked and ignored.

Everything else is refused with the line, the word and the reason: Z and other axis words
(unless listed in ``ignore_axes``), G18/G19, G93/G95, G61.1, canned cycles (G73-G89),
cutter compensation (G41/G42), tool length offsets (G43), other coordinate systems
(G55-G59.3), G53/G92/G28/G30/G10, M6 and other M words, O-words, #parameters and
[expressions]. Numbers must be finite and within :data:`MAX_COORDINATE_MM` (coordinates),
:data:`MAX_FEED_MM_MIN` (F), :data:`MAX_DWELL_S` (G4 P) and :data:`MAX_TOLERANCE_MM` (G64 P).

Start-up modes (LinuxCNC's defaults on a metric machine): G17 G21 G90 G91.1 G94 G64 (no P)
G40 G49 G54 M5 M9, no motion mode, no feed, position (0, 0). Arcs in centre form are accepted
when the radii to start and end differ by at most 0.5 mm, or by at most 0.005 mm or 0.1 % of
the radius (LinuxCNC's rule); the centre is then moved onto the perpendicular bisector of
start and end so that the arc is circular. Zero-length moves are skipped, as LinuxCNC does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ..geometry import Arc, Line, Point, Segment
from .blocks import Block, Dwell, Move
from .errors import GcodeError
from .lexer import Word, is_percent_line, tokenize

if TYPE_CHECKING:
    from collections.abc import Iterable, Iterator

__all__ = [
    "MAX_COORDINATE_MM",
    "MAX_DWELL_S",
    "MAX_FEED_MM_MIN",
    "MAX_SPINDLE_SPEED",
    "MAX_TOLERANCE_MM",
    "MAX_TOOL_NUMBER",
    "GcodeOptions",
    "parse_gcode",
    "parse_lines",
]

MAX_COORDINATE_MM = 1.0e5
"""Largest accepted |coordinate| (X, Y, I, J, R) in mm."""
MAX_FEED_MM_MIN = 1.0e6
"""Largest accepted F in mm/min."""
MAX_DWELL_S = 3600.0
"""Longest accepted G4 dwell in s."""
MAX_TOLERANCE_MM = 100.0
"""Largest accepted G64 P tolerance in mm."""

MM_PER_INCH = 25.4
_FULL_CIRCLE_MM = 1e-9
_BISECTOR_SNAP_MM = 1e-9

# G codes (value x 10) by modal group; group 0 is non-modal.
_SUPPORTED_G = {0: "motion", 10: "motion", 20: "motion", 30: "motion", 800: "motion",
                170: "plane", 900: "distance", 910: "distance", 901: "arc distance",
                911: "arc distance", 940: "feed mode", 200: "units", 210: "units",
                610: "path control", 640: "path control", 40: "dwell",
                400: "cutter compensation", 490: "tool length offset",
                540: "coordinate system"}
_MOTION_G = (0, 10, 20, 30, 800)
_NO_OP_GROUPS = ("cutter compensation", "tool length offset", "coordinate system")
# M codes (value x 10) by modal group: program end, and the no-ops of a machine without
# spindle, coolant or tool changer.
_SUPPORTED_M = {20: "program end", 300: "program end", 30: "spindle", 40: "spindle",
                50: "spindle", 70: "coolant", 80: "coolant", 90: "coolant"}
_REFUSED_G = {
    180: "only the XY plane (G17) exists on this 2-axis machine",
    190: "only the XY plane (G17) exists on this 2-axis machine",
    930: "inverse-time feed (G93) is not supported; use G94",
    950: "feed per revolution (G95) is not supported; use G94",
    611: "exact path mode (G61.1) is not supported; use G61 or G64",
    50: "splines (G5) are not supported", 51: "quadratic splines (G5.1) are not supported",
    52: "NURBS (G5.2) are not supported", 53: "NURBS (G5.3) are not supported",
    **dict.fromkeys((410, 411, 420, 421), "cutter compensation (G41/G42) is not supported; "
                    "program the tool centre path (G40, compensation off, is accepted)"),
    **dict.fromkeys((730, 740, 760, 810, 820, 830, 840, 850, 860, 870, 880, 890),
                    "canned cycles are not supported (G80, cycle off, is accepted)"),
    **dict.fromkeys((430, 431, 432), "tool length offsets (G43) are not supported: this "
                    "2-axis machine has no tool length axis (G49, offset off, is accepted)"),
    **dict.fromkeys((550, 560, 570, 580, 590, 591, 592, 593),
                    "only the first coordinate system G54 (zero offsets) exists; work offsets "
                    "of G55-G59.3 are not supported"),
    **dict.fromkeys((100, 280, 281, 300, 301, 530, 920, 921, 922, 923),
                    "machine coordinates, homing and offsets are not supported"),
    **dict.fromkeys((382, 383, 384, 385), "probing is not supported"),
    330: "spindle-synchronised motion is not supported",
    331: "rigid tapping is not supported",
}
_M_REASON = ("only M2 and M30 (program end), and M3/M4/M5/M7/M8/M9 as no-ops (no spindle "
             "or coolant on this machine), are supported")
_M_REFUSED = {60: "tool change (M6) is not supported: this machine has no tool changer "
                  "(a T word alone is accepted and ignored)"}
_LETTER_REASON = {
    "O": "O-word subroutines and control flow are not supported",
    "Q": "Q (G64 naive-CAM tolerance, cycle increments) is not supported",
    "K": "K (Z-axis arc offset) does not exist in the XY plane of this 2-axis machine",
    "L": "L words (G10, canned cycles) are not supported",
    "D": "D words (cutter compensation) are not supported",
    "H": "H words (tool length offsets) are not supported",
    "E": "E words are not supported",
}
_AXES = "ABCUVWZ"
_USED = "GMNXYIJRPFST"
MAX_SPINDLE_SPEED = 1.0e6
"""Largest accepted S (rev/min; checked, then ignored: there is no spindle)."""
MAX_TOOL_NUMBER = 99999
"""Largest accepted T (checked, then ignored: there is no tool changer)."""


@dataclass(frozen=True)
class GcodeOptions:
    """Options of the reader.

    Attributes:
        ignore_axes: Axis letters (lower or upper case, of A B C U V W Z) whose words are
            dropped, e.g. ``("z",)`` for 2-D programs with tool lifts; any other axis word
            is an error.
        source: File name used in messages.
    """

    ignore_axes: tuple[str, ...] = ()
    source: str = "<string>"

    def __post_init__(self) -> None:
        """Normalise and check ``ignore_axes``."""
        axes = tuple(sorted({str(a).upper() for a in self.ignore_axes}))
        for axis in axes:
            if axis not in _AXES:
                raise GcodeError(line=0, word=axis, reason="ignore_axes may only name axes "
                                 f"{', '.join(_AXES.lower())} (X and Y are always used)",
                                 source=self.source)
        object.__setattr__(self, "ignore_axes", axes)


@dataclass
class _State:
    """Modal state of the interpreter (units mm, mm/min)."""

    motion: int | None = None
    absolute: bool = True
    arc_absolute: bool = False
    scale: float = 1.0
    feed: float | None = None
    exact_stop: bool = False
    tolerance: float | None = None
    position: Point = (0.0, 0.0)
    ended: bool = False
    modes: dict[str, str] = field(default_factory=lambda: {
        "cutter compensation": "G40", "tool length offset": "G49",
        "coordinate system": "G54", "spindle": "M5", "coolant": "M9"})
    """The no-op modes in force (see the module docstring), by modal group."""
    spindle_speed: float = 0.0
    tool: int = 0


@dataclass
class _Line:
    """Words of one line, sorted by letter, with the checks shared by all of them."""

    number: int
    source: str
    g_codes: list[tuple[int, Word]] = field(default_factory=list)
    m_codes: dict[str, Word] = field(default_factory=dict)
    values: dict[str, Word] = field(default_factory=dict)

    def error(self, word: str, reason: str) -> GcodeError:
        """Return an error about ``word`` on this line."""
        return GcodeError(line=self.number, word=word, reason=reason, source=self.source)

    def get(self, letter: str) -> Word | None:
        """Return the word of ``letter``, if any."""
        return self.values.get(letter)


def _code(word: Word, line: _Line) -> int:
    """Return the G/M number times ten as an int; refuse other fractions."""
    scaled = round(word.value * 10.0)
    if abs(word.value * 10.0 - scaled) > 1e-6 or word.value < 0:
        raise line.error(word.text, f"{word.letter} number must be a code like "
                         f"{word.letter}1 or {word.letter}64.1")
    return scaled


def _classify_g(word: Word, line: _Line, groups: dict[str, Word]) -> None:
    """Accept a supported G word once per modal group; refuse the rest."""
    code = _code(word, line)
    if code in _REFUSED_G:
        raise line.error(word.text, _REFUSED_G[code])
    if code not in _SUPPORTED_G:
        raise line.error(word.text, "not a G code this 2-axis RS274NGC reader supports")
    group = _SUPPORTED_G[code]
    if group in groups:
        raise line.error(word.text, f"two {group} words on one line "
                         f"({groups[group].text} and {word.text})")
    groups[group] = word
    line.g_codes.append((code, word))


def _classify_m(word: Word, line: _Line) -> None:
    """Accept M2/M30 and the spindle and coolant no-ops, once per modal group and line."""
    code = _code(word, line)
    group = _SUPPORTED_M.get(code)
    if group is None:
        raise line.error(word.text, _M_REFUSED.get(code, _M_REASON))
    if group in line.m_codes:
        raise line.error(word.text, f"two {group} words on one line "
                         f"({line.m_codes[group].text} and {word.text})")
    line.m_codes[group] = word


def _refusal(word: Word, index: int, line: _Line) -> str | None:
    """Return why a non-G/M word is refused, or ``None`` if it is accepted."""
    letter = word.letter
    if letter in _AXES:
        return (f"axis {letter} does not exist on this X/Y machine "
                f"(use ignore_axes: [{letter.lower()}] to drop {letter} words)")
    if letter in _LETTER_REASON:
        return _LETTER_REASON[letter]
    if letter not in _USED:
        return f"letter {letter} is not an RS274NGC word"
    if letter == "N" and index != 0:
        return "an N word must be the first word of the line"
    if letter in line.values:
        return f"{letter} appears twice on one line ({line.values[letter].text} and {word.text})"
    return None


def _classify(words: list[Word], line: _Line, options: GcodeOptions) -> None:
    """Sort the words of a line into G codes, M codes and values; refuse what is unknown."""
    groups: dict[str, Word] = {}
    for index, word in enumerate(words):
        if word.letter == "G":
            _classify_g(word, line, groups)
        elif word.letter == "M":
            _classify_m(word, line)
        elif word.letter not in options.ignore_axes:
            reason = _refusal(word, index, line)
            if reason is not None:
                raise line.error(word.text, reason)
            line.values[word.letter] = word


def _length(word: Word, state: _State, line: _Line, *, name: str) -> float:
    """Return a length word in mm, checked against :data:`MAX_COORDINATE_MM`."""
    value = word.value * state.scale
    if abs(value) > MAX_COORDINATE_MM:
        raise line.error(word.text, f"{name} {value:g} mm is out of range "
                         f"(|{name}| <= {MAX_COORDINATE_MM:g} mm)")
    return value


def _apply_modes(line: _Line, state: _State) -> None:
    """Apply units, feed, path control and distance modes (LinuxCNC's order of execution)."""
    codes = {code for code, _ in line.g_codes}
    if 200 in codes or 210 in codes:
        state.scale = MM_PER_INCH if 200 in codes else 1.0
    feed = line.get("F")
    if feed is not None:
        value = feed.value * state.scale
        if not 0.0 < value <= MAX_FEED_MM_MIN:
            raise line.error(feed.text, f"feed {value:g} mm/min is out of range "
                             f"(0 < F <= {MAX_FEED_MM_MIN:g} mm/min)")
        state.feed = value
    if 610 in codes:
        state.exact_stop = True
    if 640 in codes:
        state.exact_stop = False
        state.tolerance = _g64_tolerance(line, state)
    if 900 in codes or 910 in codes:
        state.absolute = 900 in codes
    if 901 in codes or 911 in codes:
        state.arc_absolute = 901 in codes
    _record_no_ops(line, state)


def _code_name(letter: str, code: int) -> str:
    """Return the canonical word of a code times ten, e.g. ``("G", 540)`` -> ``"G54"``."""
    return f"{letter}{code // 10}" if code % 10 == 0 else f"{letter}{code / 10.0:g}"


def _record_no_ops(line: _Line, state: _State) -> None:
    """Check S and T and record the no-op modes (no spindle, coolant or tool changer here)."""
    for code, _ in line.g_codes:
        group = _SUPPORTED_G[code]
        if group in _NO_OP_GROUPS:
            state.modes[group] = _code_name("G", code)
    for group, word in line.m_codes.items():
        if group != "program end":
            state.modes[group] = _code_name("M", _code(word, line))
    speed = line.get("S")
    if speed is not None:
        if not 0.0 <= speed.value <= MAX_SPINDLE_SPEED:
            raise line.error(speed.text, f"spindle speed {speed.value:g} rev/min is out of "
                             f"range (0 <= S <= {MAX_SPINDLE_SPEED:g})")
        state.spindle_speed = speed.value
    tool = line.get("T")
    if tool is not None:
        if not (0 <= tool.value <= MAX_TOOL_NUMBER and tool.value == int(tool.value)):
            raise line.error(tool.text, f"tool number {tool.value:g} must be an integer in "
                             f"0..{MAX_TOOL_NUMBER}")
        state.tool = int(tool.value)


def _g64_tolerance(line: _Line, state: _State) -> float | None:
    """Return the G64 P tolerance in mm (``None`` without P or with P0, as in LinuxCNC)."""
    word = line.get("P")
    if word is None:
        return None
    value = word.value * state.scale
    if not 0.0 <= value <= MAX_TOLERANCE_MM:
        raise line.error(word.text, f"G64 tolerance {value:g} mm is out of range "
                         f"(0 <= P <= {MAX_TOLERANCE_MM:g} mm)")
    return value if value > 0.0 else None


def _dwell(line: _Line) -> Dwell:
    """Return the G4 dwell of the line."""
    word = line.get("P")
    if word is None:
        raise line.error("G4", "dwell needs a P word (seconds)")
    if not 0.0 <= word.value <= MAX_DWELL_S:
        raise line.error(word.text, f"dwell {word.value:g} s is out of range "
                         f"(0 <= P <= {MAX_DWELL_S:g} s)")
    for letter in "XYIJRF":
        if letter in line.values and letter != "F":
            raise line.error(line.values[letter].text, "axis and arc words are not allowed on "
                             "a G4 line; put the move on its own line")
    if any(code == 640 for code, _ in line.g_codes):
        raise line.error("G4", "G4 and G64 on one line would share the P word")
    return Dwell(seconds=word.value, line=line.number)


def _target(line: _Line, state: _State) -> Point | None:
    """Return the end point of an axis move in mm, or ``None`` if no X/Y word is present."""
    x_word, y_word = line.get("X"), line.get("Y")
    if x_word is None and y_word is None:
        return None
    x, y = state.position
    if x_word is not None:
        value = _length(x_word, state, line, name="X")
        x = value if state.absolute else x + value
    if y_word is not None:
        value = _length(y_word, state, line, name="Y")
        y = value if state.absolute else y + value
    for name, coordinate, word in (("X", x, x_word), ("Y", y, y_word)):
        if abs(coordinate) > MAX_COORDINATE_MM:
            raise line.error(word.text if word else name, f"{name} position {coordinate:g} mm "
                             f"is out of range (|{name}| <= {MAX_COORDINATE_MM:g} mm)")
    return (x, y)


def _centre_from_ij(line: _Line, state: _State, start: Point) -> Point:
    """Return the arc centre of the I/J form in mm."""
    i_word, j_word = line.get("I"), line.get("J")
    i = 0.0 if i_word is None else _length(i_word, state, line, name="I")
    j = 0.0 if j_word is None else _length(j_word, state, line, name="J")
    if state.arc_absolute:
        return (i if i_word is not None else start[0], j if j_word is not None else start[1])
    return (start[0] + i, start[1] + j)


def _centre_from_r(line: _Line, state: _State, start: Point, end: Point, cw: bool) -> Point:
    """Return the arc centre of the R form (R > 0: at most 180 deg, R < 0: more)."""
    word = line.get("R")
    assert word is not None
    radius = _length(word, state, line, name="R")
    chord = math.hypot(end[0] - start[0], end[1] - start[1])
    if chord <= _FULL_CIRCLE_MM:
        raise line.error(word.text, "the R form cannot describe a full circle (start = end); "
                         "use I/J")
    half = 0.5 * chord
    if abs(radius) < half - 1e-9:
        raise line.error(word.text, f"radius {abs(radius):g} mm is shorter than half the "
                         f"chord {half:g} mm")
    height = math.sqrt(max(radius * radius - half * half, 0.0))
    ux, uy = (end[0] - start[0]) / chord, (end[1] - start[1]) / chord
    side = (1.0 if not cw else -1.0) * (1.0 if radius > 0 else -1.0)  # +1: left of travel
    mx, my = 0.5 * (start[0] + end[0]), 0.5 * (start[1] + end[1])
    return (mx - side * uy * height, my + side * ux * height)


def _check_centre(line: _Line, start: Point, end: Point, centre: Point) -> Point:
    """Apply LinuxCNC's radius-difference rule; move the centre onto the bisector."""
    r_start = math.hypot(start[0] - centre[0], start[1] - centre[1])
    r_end = math.hypot(end[0] - centre[0], end[1] - centre[1])
    if r_start <= _FULL_CIRCLE_MM:
        raise line.error("I/J", "arc radius is zero (centre at the start point)")
    diff = abs(r_end - r_start)
    if diff > 0.5 or (diff > 0.005 and diff > 0.001 * r_start):
        raise line.error("I/J", f"radius to the end {r_end:.6g} mm differs from the radius "
                         f"to the start {r_start:.6g} mm by {diff:.3g} mm (limit 0.5 mm, or "
                         "0.005 mm and 0.1 % of the radius)")
    chord = math.hypot(end[0] - start[0], end[1] - start[1])
    if diff <= _BISECTOR_SNAP_MM or chord <= _FULL_CIRCLE_MM:
        return centre
    nx, ny = -(end[1] - start[1]) / chord, (end[0] - start[0]) / chord
    mx, my = 0.5 * (start[0] + end[0]), 0.5 * (start[1] + end[1])
    offset = (centre[0] - mx) * nx + (centre[1] - my) * ny
    return (mx + offset * nx, my + offset * ny)


def _arc(line: _Line, state: _State, end: Point, cw: bool) -> Arc:
    """Return the G2/G3 arc of the line."""
    start = state.position
    has_ij = line.get("I") is not None or line.get("J") is not None
    r_word = line.get("R")
    if has_ij and r_word is not None:
        raise line.error(r_word.text, "an arc takes either I/J or R, not both")
    if not has_ij and r_word is None:
        raise line.error("G2" if cw else "G3", "an arc needs I/J (centre) or R (radius)")
    turns = line.get("P")
    if turns is not None and any(code == 640 for code, _ in line.g_codes):
        raise line.error(turns.text, "G64 and G2/G3 on one line would share the P word; put "
                         "G64 on its own line")
    if turns is not None and turns.value != 1.0:
        raise line.error(turns.text, "several turns are not supported (P must be 1 or absent);"
                         " program one full circle per block")
    if r_word is not None:
        centre = _centre_from_r(line, state, start, end, cw)
    else:
        centre = _check_centre(line, start, end, _centre_from_ij(line, state, start))
    return Arc(start=start, end=end, center=centre, clockwise=cw, feedrate=state.feed)


def _motion(line: _Line, state: _State) -> Segment | None:
    """Return the segment the line moves along, or ``None`` if it does not move."""
    codes = [code for code, _ in line.g_codes if code in _MOTION_G]
    if codes:
        state.motion = None if codes[0] == 800 else codes[0]  # G80 cancels the motion mode
    end = _target(line, state)
    has_arc_words = any(line.get(k) is not None for k in "IJR")
    if state.motion not in (20, 30) and has_arc_words:
        letter = next(k for k in "IJR" if line.get(k) is not None)
        raise line.error(line.values[letter].text, f"{letter} is only used with G2/G3")
    if line.get("P") is not None and state.motion not in (20, 30) and not any(
            code == 640 for code, _ in line.g_codes):
        raise line.error(line.values["P"].text, "P is only used with G4, G64 and G2/G3")
    if end is None and not (state.motion in (20, 30) and has_arc_words):
        return None
    if state.motion is None:
        raise line.error("X/Y", "axis words without a motion mode (program G0, G1, G2 or G3; "
                         "G80 cancels the motion mode)")
    end = state.position if end is None else end
    if state.motion != 0 and state.feed is None:
        raise line.error(f"G{state.motion // 10}", "no feed rate set (program F before the "
                         "first G1/G2/G3)")
    if state.motion in (20, 30):
        return _arc(line, state, end, state.motion == 20)
    if math.hypot(end[0] - state.position[0], end[1] - state.position[1]) <= _FULL_CIRCLE_MM:
        return None
    return Line(state.position, end, feedrate=None if state.motion == 0 else state.feed)


def _execute(line: _Line, state: _State) -> Block | None:
    """Run one classified line; return the block it produces, if any."""
    _apply_modes(line, state)
    if any(code == 40 for code, _ in line.g_codes):
        block: Block | None = _dwell(line)
    else:
        segment = _motion(line, state)
        block = None
        if segment is not None:
            block = Move(segment=segment, rapid=state.motion == 0, line=line.number,
                         exact_stop=state.exact_stop, tolerance=state.tolerance)
            state.position = segment.end
    if "program end" in line.m_codes:
        state.ended = True
    return block


def parse_lines(lines: Iterable[str], options: GcodeOptions | None = None) -> Iterator[Block]:
    """Read a program line by line and yield its moves and dwells (bounded memory).

    Args:
        lines: The program's lines (e.g. an open text file); newlines are stripped.
        options: Reader options (axes to ignore, file name for messages).

    Yields:
        :class:`Move` and :class:`Dwell` blocks in program order.

    Raises:
        GcodeError: On the first malformed or unsupported word, naming line, word and reason.
    """
    opts = options or GcodeOptions()
    state = _State()
    started = False
    for number, text in enumerate(lines, start=1):
        if is_percent_line(text):
            if started:
                return
            started = True
            continue
        words = tokenize(text.rstrip("\n"), line=number, source=opts.source)
        if not words:
            continue
        started = True
        line = _Line(number=number, source=opts.source)
        _classify(words, line, opts)
        block = _execute(line, state)
        if block is not None:
            yield block
        if state.ended:
            return


def parse_gcode(text: str, options: GcodeOptions | None = None) -> list[Block]:
    """Parse a whole program held in a string; see :func:`parse_lines`."""
    return list(parse_lines(text.splitlines(), options))
