"""The G-code reader: every supported word and mode, every refused one, and the round trip.

References: LinuxCNC's G-code reference (linuxcnc.org/docs/html/gcode/g-code.html) for the
meaning of each word; expected geometry is computed here from that meaning.
"""

import math

import pytest

from cnc_interpolator.gcode import (
    Dwell,
    GcodeError,
    GcodeOptions,
    Move,
    is_gcode_path,
    load_gcode,
    parse_gcode,
    write_gcode,
)
from cnc_interpolator.geometry import Arc, Line

HEAD = "G21 G90 G17 G94 F1000\n"


def moves(text, **options):
    return [b for b in parse_gcode(text, GcodeOptions(**options)) if isinstance(b, Move)]


def only(text, **options):
    result = moves(text, **options)
    assert len(result) == 1
    return result[0]


# --------------------------------------------------------------------------------------------
# Supported words and modes: (program, check on the parsed blocks)
# --------------------------------------------------------------------------------------------

SQ = math.sqrt(2.0)


def _line(start, end, feed=1000.0):
    return Line(start, end, feedrate=feed)


SUPPORTED = {
    "G1 absolute": (HEAD + "G1 X10 Y5", [_line((0, 0), (10, 5))]),
    "G0 rapid has no feed": ("G0 X3 Y4", [Line((0, 0), (3, 4))]),
    "G91 incremental": (HEAD + "G91 G1 X1 Y1\nX1 Y1", [_line((0, 0), (1, 1)),
                                                     _line((1, 1), (2, 2))]),
    "modal motion continues G1": (HEAD + "G1 X1\nY2\nX0", [
        _line((0, 0), (1, 0)), _line((1, 0), (1, 2)), _line((1, 2), (0, 2))]),
    "G20 inches, F in inch/min": ("G20 G1 X1 Y2 F10", [Line((0, 0), (25.4, 50.8), 254.0)]),
    "G21 after G20": ("G20 G1 X1 F10\nG21 X1", [Line((0, 0), (25.4, 0), 254.0),
                                              Line((25.4, 0), (1, 0), 254.0)]),
    "G3 centre incremental (G91.1 default)": (HEAD + "G1 X10\nG3 X0 Y10 I-10 J0", [
        _line((0, 0), (10, 0)), Arc((10, 0), (0, 10), (0, 0), False, 1000.0)]),
    "G2 centre absolute G90.1": (HEAD + "G1 X10\nG90.1 G2 X0 Y-10 I0 J0", [
        _line((0, 0), (10, 0)), Arc((10, 0), (0, -10), (0, 0), True, 1000.0)]),
    "G91.1 back to incremental centres": (HEAD + "G90.1\nG91.1 G1 X10\nG2 X0 Y-10 I-10", [
        _line((0, 0), (10, 0)), Arc((10, 0), (0, -10), (0, 0), True, 1000.0)]),
    "full circle (end omitted)": (HEAD + "G3 I5", [Arc((0, 0), (0, 0), (5, 0), False, 1000.0)]),
    "full circle with P1": (HEAD + "G2 I5 P1", [Arc((0, 0), (0, 0), (5, 0), True, 1000.0)]),
    "G3 R form under 180 deg": (HEAD + "G3 X10 Y0 R5", [
        Arc((0, 0), (10, 0), (5, 0), False, 1000.0)]),
    "G2 R form short arc centre on the right": (HEAD + "G2 X2 Y0 R" + repr(SQ), [
        Arc((0, 0), (2, 0), (1.0, -1.0), True, 1000.0)]),
    "G2 negative R: more than 180 deg": (HEAD + "G2 X2 Y0 R-" + repr(SQ), [
        Arc((0, 0), (2, 0), (1.0, 1.0), True, 1000.0)]),
    "lower case and spaces inside numbers": ("g1 x 1 0 . 5 y-.5 f 1 0 0 0", [
        _line((0, 0), (10.5, -0.5))]),
    "N words, comments, semicolon": ("N10 G1 (feed move) X1 F1000 ; to x=1\nn20 (only a note)",
                                     [_line((0, 0), (1, 0))]),
    "percent delimiters, text after the end ignored": ("%\nG1 X1 F1000\n%\nG1 X99 Y99 Q1", [
        _line((0, 0), (1, 0))]),
    "M2 ends the program": (HEAD + "G1 X1\nM2\nG1 X5", [_line((0, 0), (1, 0))]),
    "M30 ends the program": (HEAD + "G1 X1\nM30\nG1 X5", [_line((0, 0), (1, 0))]),
    "zero-length move skipped": (HEAD + "G1 X0 Y0\nX1", [_line((0, 0), (1, 0))]),
    "ignored Z words with ignore_axes": (HEAD + "G0 Z5\nG1 X1 Z-1", [_line((0, 0), (1, 0))]),
}


@pytest.mark.parametrize("name", sorted(SUPPORTED))
def test_supported_program(name):
    text, expected = SUPPORTED[name]
    options = {"ignore_axes": ("z",)} if "Z" in text else {}
    got = [m.segment for m in moves(text, **options)]
    assert len(got) == len(expected)
    for seg, ref in zip(got, expected, strict=True):
        assert type(seg) is type(ref)
        assert seg.start == pytest.approx(ref.start, abs=1e-12)
        assert seg.end == pytest.approx(ref.end, abs=1e-12)
        assert seg.feedrate == (None if ref.feedrate is None else pytest.approx(ref.feedrate))
        if isinstance(ref, Arc):
            assert seg.center == pytest.approx(ref.center, abs=1e-12)
            assert seg.clockwise == ref.clockwise


def test_path_control_modes_are_modal():
    result = moves(HEAD + "G1 X1\nG64 P0.02\nX2\nG61 X3\nG64 X4\nG64 P0 X5")
    assert [(m.exact_stop, m.tolerance) for m in result] == [
        (False, None), (False, 0.02), (True, 0.02), (False, None), (False, None)]


def test_g64_p_in_inches_is_converted():
    assert only("G20 G64 P0.001 G1 X1 F1").tolerance == pytest.approx(0.0254)


def test_rapid_flag_and_line_numbers():
    result = moves("\n(header)\nG0 X1\nG1 X2 F100")
    assert [(m.rapid, m.line) for m in result] == [(True, 3), (False, 4)]


def test_dwell():
    blocks = parse_gcode(HEAD + "G1 X1\nG4 P0.25\nX2")
    assert blocks[1] == Dwell(seconds=0.25, line=3)


def test_centre_is_moved_onto_the_bisector_within_linuxcnc_tolerance():
    # The radius to the end differs by 0.004 mm (< 0.005 mm): accepted, centre corrected.
    arc = moves(HEAD + "G0 X10\nG3 X-10.004 Y0 I-10 J0")[1].segment
    assert arc.start_radius == pytest.approx(arc.end_radius, abs=1e-12)
    assert arc.center == pytest.approx((-0.002, 0.0), abs=1e-12)


# --------------------------------------------------------------------------------------------
# Refused words: (program, line number, word, a fragment of the reason)
# --------------------------------------------------------------------------------------------

REFUSED = {
    "G18 plane": ("G1 X1 F1\nG18", 2, "G18", "XY plane"),
    "G19 plane": ("G19 G1 X1", 1, "G19", "XY plane"),
    "G93 inverse time": ("G93", 1, "G93", "inverse-time"),
    "G95 per revolution": ("G95", 1, "G95", "per revolution"),
    "G61.1 exact path": ("G61.1", 1, "G61.1", "G61.1"),
    "G41 cutter compensation": ("G41 D1", 1, "G41", "cutter compensation"),
    "G42.1 cutter compensation": ("G42.1", 1, "G42.1", "cutter compensation"),
    "G81 canned cycle": ("G81 X1 Y1 R1", 1, "G81", "canned cycles"),
    "G83 canned cycle": ("G83", 1, "G83", "canned cycles"),
    "G5 spline": ("G5 X1", 1, "G5", "splines"),
    "G5.1 spline": ("G5.1", 1, "G5.1", "splines"),
    "G5.2 NURBS": ("G5.2", 1, "G5.2", "NURBS"),
    "G55 work offsets": ("G54\nG55", 2, "G55", "G55-G59.3"),
    "G59.3 work offsets": ("G59.3", 1, "G59.3", "G55-G59.3"),
    "G43 tool length offset": ("G43 H1", 1, "G43", "tool length"),
    "G43.1 tool length offset": ("G49\nG43.1", 2, "G43.1", "tool length"),
    "G41 after G40": ("G40\nG41", 2, "G41", "cutter compensation"),
    "G89 canned cycle after G80": ("G80\nG89 X1", 2, "G89", "canned cycles"),
    "axis words after G80": (HEAD + "G1 X1\nG80\nX2", 4, "X/Y", "G80"),
    "G80 and G1 on one line": ("G80 G1 X1 F1", 1, "G1", "two motion words"),
    "two cutter compensation words": ("G40 G40", 1, "G40", "two cutter compensation"),
    "two coordinate system words": ("G54 G54", 1, "G54", "two coordinate system"),
    "M6 tool change": ("T1 M6", 1, "M6", "tool change"),
    "two spindle words": ("M3 M5", 1, "M5", "two spindle"),
    "two coolant words": ("M8 M9", 1, "M9", "two coolant"),
    "S negative": ("S-100 M3", 1, "S-100", "out of range"),
    "S too large": ("S2000000", 1, "S2000000", "out of range"),
    "T fractional": ("T1.5", 1, "T1.5", "integer"),
    "T negative": ("T-1", 1, "T-1", "integer"),
    "G92 offsets": ("G92 X0", 1, "G92", "offsets"),
    "G28 home": ("G28", 1, "G28", "homing"),
    "G38.2 probe": ("G38.2 X1", 1, "G38.2", "probing"),
    "G33 threading": ("G33 X1", 1, "G33", "spindle"),
    "G7 unknown": ("G7", 1, "G7", "not a G code"),
    "G1.5 fraction": ("G1.5", 1, "G1.5", "not a G code"),
    "Z word": (HEAD + "G1 X1 Z2", 2, "Z2", "ignore_axes"),
    "A word": ("G1 A1 F1", 1, "A1", "does not exist"),
    "K word": (HEAD + "G2 X1 K1", 2, "K1", "K"),
    "M0 pause": ("M0", 1, "M0", "M2 and M30"),
    "O word": ("o100 sub", 1, "o100sub", "O-word"),
    "Q word": ("G64 P0.1 Q0.1", 1, "Q0.1", "Q"),
    "parameter": ("G1 X#1 F1", 1, "X#1", "parameters"),
    "parameter assignment": ("#1 = 5", 1, "#1=5", "A-Z"),
    "expression": ("G1 X[1+2] F1", 1, "X[1+2]", "expressions"),
    "NaN": ("G1 Xnan F1", 1, "Xnan", "NaN"),
    "inf": ("G1 Xinf F1", 1, "Xinf", "inf"),
    "exponent": ("G1 X1e3 F1", 1, "E3", "E words"),
    "overflow to inf": ("G1 X1" + "0" * 400 + " F1", 1, "X1" + "0" * 400, "infinity"),
    "coordinate out of range": ("G1 X200000 F1", 1, "X200000", "out of range"),
    "incremental position out of range": ("G91 G1 X99999 F1\nX99999", 2, "X99999",
                                          "out of range"),
    "F zero": ("G1 X1 F0", 1, "F0", "out of range"),
    "F negative": ("G1 X1 F-5", 1, "F-5", "out of range"),
    "F too large": ("G1 X1 F2000000", 1, "F2000000", "out of range"),
    "no feed": ("G1 X1", 1, "G1", "no feed rate"),
    "axis words without motion mode": ("X1 Y1", 1, "X/Y", "motion mode"),
    "two motion words": ("G0 G1 X1 F1", 1, "G1", "two motion words"),
    "two distance words": ("G90 G91", 1, "G91", "two distance words"),
    "two units words": ("G20 G21", 1, "G21", "two units words"),
    "two path control words": ("G61 G64", 1, "G64", "two path control words"),
    "same letter twice": ("G1 X1 X2 F1", 1, "X2", "twice"),
    "N not first": ("G1 N10 X1 F1", 1, "N10", "first word"),
    "block delete": ("/G1 X1 F1", 1, "/", "block delete"),
    "nested comment": ("G1 (a (b) c) X1", 1, "(", "nested"),
    "unclosed comment": ("G1 X1 (note", 1, "(", "not closed"),
    "letter without number": ("G1 X F1", 1, "X", "no number"),
    "number without letter": ("12 G1 X1", 1, "12", "A-Z"),
    "I without arc": (HEAD + "G1 X1 I1", 2, "I1", "G2/G3"),
    "R without arc": (HEAD + "G1 X1 R1", 2, "R1", "G2/G3"),
    "P with G1": (HEAD + "G1 X1 P1", 2, "P1", "P is only used"),
    "arc without centre": (HEAD + "G2 X1 Y1", 2, "G2", "I/J"),
    "arc with I and R": (HEAD + "G2 X1 Y1 I1 R1", 2, "R1", "either"),
    "arc of zero radius": (HEAD + "G2 X0 Y0 I0 J0", 2, "I/J", "zero"),
    "arc radii differ": (HEAD + "G3 X-10.1 Y0 I-10 J0", 2, "I/J", "differs"),
    "R too small": (HEAD + "G2 X10 R4", 2, "R4", "shorter than half"),
    "R full circle": (HEAD + "G2 R4", 2, "R4", "full circle"),
    "several turns": (HEAD + "G2 I5 P2", 2, "P2", "several turns"),
    "G64 P and arc on one line": (HEAD + "G64 P0.1 G2 I5", 2, "P0.1", "share the P word"),
    "G64 P out of range": ("G64 P500", 1, "P500", "out of range"),
    "G64 P negative": ("G64 P-1", 1, "P-1", "out of range"),
    "dwell without P": ("G4", 1, "G4", "P word"),
    "dwell negative": ("G4 P-1", 1, "P-1", "out of range"),
    "dwell too long": ("G4 P100000", 1, "P100000", "out of range"),
    "dwell with axis words": (HEAD + "G4 P1 X1", 2, "X1", "G4 line"),
    "G code with a sign": ("G-1", 1, "G-1", "code like"),
}


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_refused_word_names_line_word_and_reason(name):
    text, line, word, reason = REFUSED[name]
    with pytest.raises(GcodeError) as caught:
        parse_gcode(text)
    error = caught.value
    assert (error.line, error.word) == (line, word), str(error)
    assert reason.lower() in error.reason.lower(), str(error)
    assert f":{line}: {word}: " in str(error)


# --------------------------------------------------------------------------------------------
# CAM header words accepted as no-ops: each leaves the moves exactly as without it
# --------------------------------------------------------------------------------------------

BODY = "G1 X10 Y5\nG2 X20 Y5 I5 J0\nG1 X25\nG0 X0 Y0\n"
NO_OPS = {
    "G40 cutter compensation off": "G40",
    "G49 tool length offset off": "G49",
    "G54 first coordinate system": "G54",
    "G80 canned cycle off (before the motion word)": "G80",
    "M3 spindle on clockwise": "M3",
    "M4 spindle on counter-clockwise": "M4",
    "M5 spindle off": "M5",
    "M7 mist coolant": "M7",
    "M8 flood coolant": "M8",
    "M9 coolant off": "M9",
    "S spindle speed": "S12000",
    "S zero": "S0",
    "T tool number without M6": "T3",
    "spindle, speed and coolant on one line": "S8000 M3 M8",
    "whole CAM header": "G17 G21 G40 G49 G54 G80 G90 G94",
}


@pytest.mark.parametrize("name", sorted(NO_OPS))
def test_no_op_word_changes_no_move(name):
    plain = parse_gcode(HEAD + BODY)
    with_word = parse_gcode(HEAD + NO_OPS[name] + "\n" + BODY)
    assert len(with_word) == len(plain) == 4
    for a, b in zip(plain, with_word, strict=True):
        assert isinstance(b, Move)
        assert a.same_motion(b)
        assert b.line == a.line + 1


def test_g80_cancels_the_motion_mode_until_g0_to_g3():
    result = moves(HEAD + "G1 X1\nG80\nG1 X2\nY3")
    assert [m.segment.end for m in result] == [(1.0, 0.0), (2.0, 0.0), (2.0, 3.0)]


def test_typical_cam_header_and_a_few_hundred_segments():
    count = 300
    points = [(20.0 * math.cos(2.0 * math.pi * k / count), 15.0 * math.sin(2.0 * math.pi * k /
                                                                           count))
              for k in range(count + 1)]
    body = "\n".join(f"X{x:.4f} Y{y:.4f}" for x, y in points[1:])
    text = ("%\n(T1  D=6. CR=0. - ZMIN=-1. - flat end mill)\n"
            "N10 G17 G21 G40 G49 G54 G80 G90 G94\nN20 T1\nN30 S10000 M3\nN40 M8\n"
            f"N50 G64 P0.01\nN60 G0 X{points[0][0]:.4f} Y{points[0][1]:.4f}\n"
            f"N70 G1 F1500\n{body}\nM9\nM5\nM30\n%\n")
    result = moves(text)
    assert len(result) == count + 1
    assert result[0].rapid
    assert not any(m.rapid for m in result[1:])
    assert result[-1].segment.end == pytest.approx(points[-1], abs=1e-12)
    assert all(m.tolerance == pytest.approx(0.01) and m.segment.feedrate in (None, 1500.0)
               for m in result)


def test_ignore_axes_rejects_x_and_y():
    with pytest.raises(GcodeError, match="ignore_axes"):
        GcodeOptions(ignore_axes=("x",))


def test_error_names_the_file(tmp_path):
    path = tmp_path / "bad.ngc"
    path.write_text("G21\nG1 X1 Y1 F100\nG1 Z5\n")
    with pytest.raises(GcodeError, match=r"bad\.ngc:3: Z5: "):
        load_gcode(path)


def test_gcode_suffixes():
    assert all(is_gcode_path(f"a{s}") for s in (".ngc", ".NC", ".gcode", ".tap"))
    assert not is_gcode_path("a.yaml")


# --------------------------------------------------------------------------------------------
# Round trip: parse -> write -> parse gives the same blocks
# --------------------------------------------------------------------------------------------

ROUND_TRIP = {
    "test part": "G21 G64 P0.01 F2000\nG1 X14.142135623730951 Y14.142135623730951\nG3 I10\nM2",
    "mixed modes": (HEAD + "G0 X1 Y1\nG1 X2\nG61\nG2 X4 Y1 R1\nG64 P0.005 G91 G1 X0.1 Y0.3\n"
                    "G4 P0.5\nG64\nG90 G3 X2 Y1 R-1.5 F333.3\nG20 G1 X0.1 Y0.2 F7"),
    "corrected centre": HEAD + "G0 X10\nG3 X-10.004 Y0 I-10 J0\nG1 X1",
}


@pytest.mark.parametrize("name", ["test part", "mixed modes", "corrected centre"])
def test_round_trip(name):
    text = ROUND_TRIP[name]
    first = parse_gcode(text)
    second = parse_gcode(write_gcode(first))
    assert len(first) == len(second)
    for a, b in zip(first, second, strict=True):
        if isinstance(a, Move):
            assert isinstance(b, Move)
            assert a.same_motion(b)
        else:
            assert a == Dwell(b.seconds, a.line)


def test_round_trip_of_a_randomized_polyline():
    import numpy as np  # noqa: PLC0415

    rng = np.random.default_rng(7)
    points = np.cumsum(rng.normal(0.0, 0.3, size=(300, 2)), axis=0)
    text = HEAD + "G64 P0.01\n" + "\n".join(f"G1 X{float(x)!r} Y{float(y)!r}" for x, y in points)
    first = parse_gcode(text)
    second = parse_gcode(write_gcode(first))
    assert [m.segment for m in first] == [m.segment for m in second]
