"""Geometry (cnc_interpolator.geometry), validation and dictionary format (program_format)."""

import json
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from cnc_interpolator.errors import GeometryError, ParameterError, PathError, ProgramFormatError
from cnc_interpolator.geometry import Arc, Line, Program
from cnc_interpolator.program_format import (
    program_from_dict,
    program_to_dict,
    validate_program,
)
from cnc_interpolator.standard_parts import circle, line_at_angle

SQRT1_2 = math.sqrt(0.5)


# --------------------------------------------------------------------------------------------
# Line geometry
# --------------------------------------------------------------------------------------------


def test_line_length_points_and_tangent():
    line = Line(start=(1.0, 2.0), end=(4.0, 6.0))
    # 3-4-5 triangle: length 5 mm, unit direction (0.6, 0.8).
    assert line.length() == pytest.approx(5.0, abs=1e-15)
    s = np.array([0.0, 1.0, 2.5, 5.0])
    expected = np.array([[1.0, 2.0], [1.6, 2.8], [2.5, 4.0], [4.0, 6.0]])
    np.testing.assert_allclose(line.point_at(s), expected, atol=1e-14)
    np.testing.assert_allclose(line.tangent_at(s), np.tile([0.6, 0.8], (4, 1)), atol=1e-15)
    np.testing.assert_array_equal(line.curvature_normal_at(s), np.zeros((4, 2)))


def test_line_point_at_is_exact_at_ends_and_clips():
    line = Line(start=(0.1, 0.7), end=(0.3, -0.9))
    points = line.point_at([-1.0, 0.0, line.length(), line.length() + 1.0])
    assert tuple(points[0]) == line.start
    assert tuple(points[1]) == line.start
    assert tuple(points[2]) == line.end
    assert tuple(points[3]) == line.end


def test_line_distance_perpendicular_offset_on_45_degree_line():
    # Reference: point-line distance; a point offset by d along the unit normal is d away.
    line = line_at_angle((0.0, 0.0), 45.0, 10.0)
    s = np.linspace(0.0, 10.0, 101)
    normal = np.array([-SQRT1_2, SQRT1_2])
    for d in (1e-4, 0.01, 2.5):
        for side in (1.0, -1.0):
            points = line.point_at(s) + side * d * normal
            np.testing.assert_allclose(line.distance(points), d, atol=1e-12)


def test_line_distance_clamps_to_end_points():
    line = Line(start=(0.0, 0.0), end=(10.0, 0.0))
    points = np.array([[-3.0, 4.0], [13.0, -4.0], [5.0, 0.0], [-2.0, 0.0]])
    # Reference: beyond the ends the nearest point is the end point (3-4-5 triangles).
    np.testing.assert_allclose(line.distance(points), [5.0, 5.0, 0.0, 2.0], atol=1e-14)


# --------------------------------------------------------------------------------------------
# Arc geometry
# --------------------------------------------------------------------------------------------


def test_arc_lengths_quarter_ccw_and_three_quarter_cw():
    R = 5.0
    ccw = Arc(start=(R, 0.0), end=(0.0, R), center=(0.0, 0.0), clockwise=False)
    cw = Arc(start=(R, 0.0), end=(0.0, R), center=(0.0, 0.0), clockwise=True)
    # Reference: arc length = R * swept angle (pi/2 CCW, 3*pi/2 CW).
    assert ccw.length() == pytest.approx(R * math.pi / 2, abs=1e-12)
    assert cw.length() == pytest.approx(R * 3 * math.pi / 2, abs=1e-12)
    assert ccw.sweep == pytest.approx(math.pi / 2, abs=1e-15)
    assert cw.sweep == pytest.approx(-3 * math.pi / 2, abs=1e-15)


@pytest.mark.parametrize("clockwise", [False, True])
def test_full_circle_geometry(clockwise):
    R, c = 7.5, (2.0, -1.0)
    arc = circle(c, R, start_angle_deg=30.0, clockwise=clockwise)
    assert arc.is_full_circle
    assert arc.start == arc.end
    # Reference: circumference 2*pi*R.
    assert arc.length() == pytest.approx(2 * math.pi * R, abs=1e-12)
    s = np.linspace(0.0, arc.length(), 1001)
    points = arc.point_at(s)
    np.testing.assert_allclose(np.hypot(*(points - c).T), R, atol=1e-12)
    sign = -1.0 if clockwise else 1.0
    angle = math.radians(30.0) + sign * s / R
    expected = np.column_stack((c[0] + R * np.cos(angle), c[1] + R * np.sin(angle)))
    np.testing.assert_allclose(points, expected, atol=1e-12)


def test_arc_tangent_and_curvature_match_circle_geometry():
    R = 3.0
    arc = Arc(start=(0.0, R), end=(R, 0.0), center=(0.0, 0.0), clockwise=True)
    s = np.linspace(0.0, arc.length(), 50)
    points, tangent, kappa = arc.point_at(s), arc.tangent_at(s), arc.curvature_normal_at(s)
    np.testing.assert_allclose(np.hypot(*tangent.T), 1.0, atol=1e-15)
    # Tangent is perpendicular to the radius; CW means cross(p - c, t) < 0.
    np.testing.assert_allclose(np.sum(points * tangent, axis=1), 0.0, atol=1e-12)
    assert np.all(points[:, 0] * tangent[:, 1] - points[:, 1] * tangent[:, 0] < 0)
    # Curvature vector: -(p - c) / R^2 (towards the centre, magnitude 1/R).
    np.testing.assert_allclose(kappa, -points / R**2, atol=1e-15)
    # Tangent agrees with the central finite difference of point_at (error ~ h^2 / (6 R^2)).
    h = 1e-5
    mid = s[1:-1]
    derivative = (arc.point_at(mid + h) - arc.point_at(mid - h)) / (2 * h)
    np.testing.assert_allclose(derivative, tangent[1:-1], atol=1e-9)


def test_arc_point_at_is_exact_at_ends():
    arc = Arc(start=(0.3, 0.1), end=(-0.1, 0.3), center=(0.0, 0.0), clockwise=False)
    points = arc.point_at([0.0, arc.length()])
    assert tuple(points[0]) == arc.start
    assert tuple(points[1]) == arc.end


def test_arc_distance_inside_and_outside_angular_range():
    R = 10.0
    arc = Arc(start=(R, 0.0), end=(0.0, R), center=(0.0, 0.0), clockwise=False)  # 0..90 deg
    d = 0.25
    angles = np.radians([0.0, 10.0, 45.0, 89.0, 90.0])
    inside = np.column_stack(((R + d) * np.cos(angles), (R + d) * np.sin(angles)))
    # Reference: a point at radius R +- d inside the swept wedge is d from the circle.
    np.testing.assert_allclose(arc.distance(inside), d, atol=1e-12)
    inner = np.column_stack(((R - d) * np.cos(angles), (R - d) * np.sin(angles)))
    np.testing.assert_allclose(arc.distance(inner), d, atol=1e-12)
    # Outside the wedge the nearest arc point is an end point.
    outside = np.array([[R, -3.0], [-4.0, R], [-R, 0.0], [0.0, 0.0]])
    # (R, -3) is 3 from the start, (-4, R) 4 from the end, (-R, 0) R*sqrt(2) from the end;
    # the centre is R from every arc point.
    expected = [3.0, 4.0, R * math.sqrt(2.0), R]
    np.testing.assert_allclose(arc.distance(outside), expected, atol=1e-12)


def test_arc_distance_matches_brute_force_on_random_arcs():
    # Reference: minimum over a dense sampling of the arc; with spacing h the sampled
    # minimum exceeds the true distance by at most h/2.
    rng = np.random.default_rng(20240611)
    for _ in range(20):
        R = rng.uniform(0.5, 20.0)
        c = rng.uniform(-10.0, 10.0, 2)
        a0, sweep = rng.uniform(-math.pi, math.pi), rng.uniform(0.05, 2 * math.pi - 0.05)
        clockwise = bool(rng.integers(2))
        a1 = a0 - sweep if clockwise else a0 + sweep
        arc = Arc(
            start=(c[0] + R * math.cos(a0), c[1] + R * math.sin(a0)),
            end=(c[0] + R * math.cos(a1), c[1] + R * math.sin(a1)),
            center=(float(c[0]), float(c[1])),
            clockwise=clockwise,
        )
        dense = arc.point_at(np.linspace(0.0, arc.length(), 40001))
        h = arc.length() / 40000
        points = c + rng.uniform(-2.0 * R, 2.0 * R, (100, 2))
        brute, _ = cKDTree(dense).query(points)
        exact = arc.distance(points)
        assert np.all(exact <= brute + 1e-12)
        assert np.all(brute - exact <= h / 2 + 1e-12)


# --------------------------------------------------------------------------------------------
# Helpers and dataclass behaviour
# --------------------------------------------------------------------------------------------


def test_line_at_angle_and_circle_helpers():
    line = line_at_angle((1.0, 1.0), 90.0, 4.0)
    assert line.end == pytest.approx((1.0, 5.0), abs=1e-15)
    assert line.length() == pytest.approx(4.0, abs=1e-15)
    arc = circle((0.0, 0.0), 2.0, start_angle_deg=180.0, clockwise=True)
    assert arc.start == pytest.approx((-2.0, 0.0), abs=1e-15)
    assert arc.clockwise
    with pytest.raises(ParameterError, match="circle radius"):
        circle((0.0, 0.0), 0.0)
    with pytest.raises(ParameterError, match="line length"):
        line_at_angle((0.0, 0.0), 0.0, -1.0)


def test_segments_normalise_inputs_and_are_hashable():
    line = Line(start=np.array([0, 0]), end=[1, 2], feedrate=100)
    assert line == Line(start=(0.0, 0.0), end=(1.0, 2.0), feedrate=100.0)
    assert isinstance(line.start[0], float)
    assert hash(line) == hash(Line(start=(0.0, 0.0), end=(1.0, 2.0), feedrate=100.0))
    with pytest.raises(ParameterError, match=r"Arc\.clockwise must be a bool, got 'ccw'"):
        Arc((1.0, 0.0), (1.0, 0.0), (0.0, 0.0), clockwise="ccw")
    with pytest.raises(GeometryError, match=r"Line\.end must be a pair"):
        Line(start=(0.0, 0.0), end=(1.0, 2.0, 3.0))


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------


def _program(*segments, feedrate=1000.0, acceleration=500.0, settle_time=0.3):
    return Program(
        segments=segments, feedrate=feedrate, acceleration=acceleration, settle_time=settle_time
    )


def test_valid_program_passes():
    first = line_at_angle((0.0, 0.0), 0.0, 10.0)
    validate_program(_program(first, circle((15.0, 0.0), 5.0, start_angle_deg=180.0)))


@pytest.mark.parametrize(
    ("program", "error", "fragments"),
    [
        (_program(), GeometryError, ["no segments"]),
        (
            _program(Line((0.0, 0.0), (1.0, 0.0)), feedrate=0.0),
            ParameterError,
            ["program feedrate", "0.0000 mm/min", "> 0"],
        ),
        (
            _program(Line((0.0, 0.0), (1.0, 0.0)), feedrate=math.inf),
            ParameterError,
            ["program feedrate", "inf", "not finite"],
        ),
        (
            _program(Line((0.0, 0.0), (1.0, 0.0)), acceleration=-5.0),
            ParameterError,
            ["program acceleration", "-5.0000 mm/s^2", "> 0"],
        ),
        (
            _program(Line((0.0, 0.0), (1.0, 0.0)), settle_time=-0.1),
            ParameterError,
            ["settle_time", "-0.1000 s", ">= 0"],
        ),
        (
            _program(Line((0.0, 0.0), (1.0, 0.0)), Line((1.0, 0.0), (2.0, 0.0), feedrate=-3.0)),
            ParameterError,
            ["segment 1 (line)", "feedrate override", "-3.0000 mm/min", "> 0"],
        ),
        (
            _program(Line((0.0, 0.0), (1.0, 0.0), feedrate=math.nan)),
            ParameterError,
            ["segment 0 (line)", "feedrate override", "nan", "not finite"],
        ),
        (
            _program(Line((0.0, 0.0), (1.0, 0.0)), Line((1.0, 0.0), (1.0, 1e-10))),
            GeometryError,
            ["segment 1 (line)", "length 1e-10 mm", "minimum 1e-09 mm"],
        ),
        (
            _program(Arc((5.0, 0.0), (0.0, 5.01), (0.0, 0.0), clockwise=False)),
            GeometryError,
            [
                "segment 0 (arc): radius mismatch |start-centre|=5.0000 mm vs "
                "|end-centre|=5.0100 mm",
                "difference 0.0100 mm",
                "exceeds tolerance 0.0001 mm",
            ],
        ),
        (
            _program(Arc((1.0, 1.0), (1.0, 1.0), (1.0, 1.0), clockwise=False)),
            GeometryError,
            ["segment 0 (arc)", "radius |start-centre|=0.0000 mm", "minimum 1e-09 mm"],
        ),
        (
            _program(Arc((5.0, 0.0), (5.00001, 0.0), (0.0, 0.0), clockwise=False)),
            GeometryError,
            ["segment 0 (arc)", "arc length 0.0000 mm", "same ray"],
        ),
        (
            _program(Line((0.0, 0.0), (10.0, 0.0)), Line((10.01, 0.0), (20.0, 0.0))),
            GeometryError,
            [
                "segment 1 (line): start (10.0100, 0.0000) mm",
                "0.0100 mm from the previous segment's end (10.0000, 0.0000) mm",
                "tolerance 0.0001 mm",
            ],
        ),
        (
            _program(
                Line((0.0, 0.0), (1.0, 0.0)), Arc((1.0, 0.0), (1.0, 0.0), (0.0, math.nan), True)
            ),
            GeometryError,
            ["segment 1 (arc)", "center y=nan mm", "not finite"],
        ),
        (
            _program(Line((0.0, math.inf), (1.0, 0.0))),
            GeometryError,
            ["segment 0 (line)", "start y=inf mm", "not finite"],
        ),
    ],
)
def test_validation_errors_name_quantity_index_value_and_limit(program, error, fragments):
    with pytest.raises(error) as info:
        validate_program(program)
    assert isinstance(info.value, PathError)
    assert isinstance(info.value, ValueError)
    for fragment in fragments:
        assert fragment in str(info.value)


def test_radius_tolerance_is_configurable_and_checked():
    arc = Arc((5.0, 0.0), (0.0, 5.01), (0.0, 0.0), clockwise=False)
    validate_program(_program(arc), radius_tolerance=0.02)
    with pytest.raises(ParameterError, match="radius_tolerance"):
        validate_program(_program(arc), radius_tolerance=0.0)


def test_gap_within_tolerance_is_accepted():
    validate_program(_program(Line((0.0, 0.0), (1.0, 0.0)), Line((1.0, 5e-5), (2.0, 0.0))))


# --------------------------------------------------------------------------------------------
# Dictionary format
# --------------------------------------------------------------------------------------------

EXAMPLE = {
    "feedrate": 2000.0,
    "acceleration": 2000.0,
    "settle_time": 0.3,
    "segments": [
        {"type": "line", "start": [0, 0], "end": [10, 10]},
        {
            "type": "arc",
            "start": [10, 10],
            "end": [10, 10],
            "center": [15, 10],
            "direction": "ccw",
            "feedrate": 1000.0,
        },
    ],
}


def test_example_dictionary_parses():
    program = program_from_dict(EXAMPLE)
    assert program.feedrate == 2000.0
    assert program.segments[0] == Line(start=(0.0, 0.0), end=(10.0, 10.0))
    arc = program.segments[1]
    assert isinstance(arc, Arc)
    assert arc.is_full_circle
    assert not arc.clockwise
    assert arc.feedrate == 1000.0
    assert program.segment_feedrate(0) == 2000.0
    assert program.segment_feedrate(1) == 1000.0


def test_start_may_be_omitted_after_first_and_settle_time_defaults():
    data = {
        "feedrate": 600,
        "acceleration": 100,
        "segments": [
            {"type": "line", "start": [0, 0], "end": [5, 0]},
            {"type": "arc", "end": [5, 0], "center": [5, 2], "direction": "cw"},
            {"type": "line", "end": [5, -3], "feedrate": None},
        ],
    }
    program = program_from_dict(data)
    assert program.settle_time == 0.3
    assert program.segments[1].start == (5.0, 0.0)
    assert program.segments[2].start == (5.0, 0.0)
    assert program.segments[2].feedrate is None


@pytest.mark.parametrize(
    ("mutate", "fragments"),
    [
        (lambda d: d.update(speed=1.0), ["program: unknown key 'speed'", "allowed: accel"]),
        (lambda d: d.pop("acceleration"), ["missing required key 'acceleration'"]),
        (
            lambda d: d["segments"][1].update(centre=[1, 2]),
            ["segment 1 (arc): unknown key 'centre'", "center, direction, end, feedrate"],
        ),
        (
            lambda d: d["segments"][0].update(type="spline"),
            ["segment 0: unknown segment type 'spline'", "'line', 'arc'"],
        ),
        (lambda d: d["segments"][0].pop("start"), ["segment 0 (line)", "'start'"]),
        (lambda d: d["segments"][1].update(direction="left"), ["direction", "'cw' or 'ccw'"]),
        (lambda d: d["segments"][0].update(end=[1, 2, 3]), ["segment 0 (line) end", "[x, y]"]),
        (lambda d: d["segments"][0].update(end=["1", 2]), ["end[0]", "number in mm"]),
        (lambda d: d.update(feedrate=True), ["program feedrate", "number in mm/min"]),
        (lambda d: d.update(segments={"a": 1}), ["segments must be a list"]),
    ],
)
def test_format_errors_name_the_key(mutate, fragments):
    data = json.loads(json.dumps(EXAMPLE))
    mutate(data)
    with pytest.raises(ProgramFormatError) as info:
        program_from_dict(data)
    for fragment in fragments:
        assert fragment in str(info.value)


def test_from_dict_validates_by_default():
    data = json.loads(json.dumps(EXAMPLE))
    data["segments"][1]["start"] = [10, 11]
    with pytest.raises(GeometryError, match="segment 1 \\(arc\\)"):
        program_from_dict(data)
    assert program_from_dict(data, validate=False).segments[1].start == (10.0, 11.0)


def test_round_trip_is_exact_for_example():
    program = program_from_dict(EXAMPLE)
    data = program_to_dict(program)
    assert data == EXAMPLE  # ints in the example compare equal to the floats written
    assert all(isinstance(x, float) for x in data["segments"][0]["start"])
    assert program_from_dict(data) == program
    assert program_to_dict(program_from_dict(data)) == data


def test_round_trip_is_exact_for_random_programs_through_json():
    rng = np.random.default_rng(7)
    for _ in range(50):
        segments = []
        point = tuple(float(x) for x in rng.uniform(-100.0, 100.0, 2))
        for _ in range(int(rng.integers(1, 8))):
            feed = None if rng.random() < 0.5 else float(rng.uniform(10.0, 9000.0))
            if rng.random() < 0.5:
                seg = line_at_angle(
                    point, rng.uniform(0, 360), rng.uniform(0.1, 50), feedrate=feed
                )
            else:
                R, a0 = rng.uniform(0.1, 30), rng.uniform(-math.pi, math.pi)
                centre = (point[0] - R * math.cos(a0), point[1] - R * math.sin(a0))
                a1 = a0 + rng.uniform(0.1, 6.0)
                end = (centre[0] + R * math.cos(a1), centre[1] + R * math.sin(a1))
                seg = Arc(point, end, centre, clockwise=bool(rng.integers(2)), feedrate=feed)
            segments.append(seg)
            point = seg.end
        program = Program(
            segments=tuple(segments),
            feedrate=float(rng.uniform(1.0, 1e4)),
            acceleration=float(rng.uniform(1.0, 1e4)),
            settle_time=float(rng.uniform(0.0, 1.0)),
        )
        text = json.dumps(program_to_dict(program), allow_nan=False)
        restored = program_from_dict(json.loads(text))
        assert restored == program
        assert program_to_dict(restored) == program_to_dict(program)
