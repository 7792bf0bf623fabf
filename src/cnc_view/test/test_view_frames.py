"""The view's pure core: decimation, frame assembly, the magnified path, the law tracker."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cnc_common.errors import ConfigError
from cnc_interpolator.contour import contour_error
from cnc_interpolator.geometry import Arc, Line
from cnc_view.frames import (
    MM_TO_UM,
    Decimator,
    FrameAssembler,
    LawTracker,
    PathMagnifier,
    frame_payloads,
)

RNG = np.random.default_rng(15)
CENTER = (24.0, 14.0)
RADIUS = 10.0
CIRCLE = Arc(start=(CENTER[0] - RADIUS, CENTER[1]), end=(CENTER[0] - RADIUS, CENTER[1]),
             center=CENTER, clockwise=False)


@pytest.mark.parametrize(("ts", "rate", "every"), [(0.001, 50.0, 20), (0.001, 1000.0, 1),
                                                   (0.0005, 50.0, 40), (0.001, 60.0, 17)])
def test_decimator_shows_one_sample_per_display_period(ts: float, rate: float,
                                                       every: int) -> None:
    decimator = Decimator(ts, rate)
    assert decimator.every == every  # round(1 / (ts * rate))
    shown = [k for k in range(1000) if decimator.wants(k)]
    assert shown == list(range(0, 1000, every))


@pytest.mark.parametrize("rate", [0.5, 2000.0, float("nan")])
def test_decimator_refuses_a_rate_outside_1_hz_to_the_sample_rate(rate: float) -> None:
    with pytest.raises(ConfigError, match=r"view: display rate .* Hz must be within 1 Hz and "
                                          r"the sample rate 1000 Hz"):
        Decimator(0.001, rate)


def test_frames_complete_in_order_whatever_order_the_parts_arrive() -> None:
    assembler = FrameAssembler(("x", "y"), Decimator(0.001, 50.0))
    positions = RNG.normal(size=(100, 2))
    reference = positions + RNG.normal(scale=1e-3, size=(100, 2))
    assembler.add_reference(0, reference[:50])
    for k in range(100):  # commands before states, as a lagging joint_states reader sees them
        assembler.add_command("y", k, -float(k))
        assembler.add_command("x", k, float(k))
    for k in (60, 0, 40, 20, 80):
        assembler.add_state(k, positions[k])
    frames = assembler.take_complete()
    assert [f.k for f in frames] == [0, 20, 40]  # 60 and 80 wait for their reference chunk
    assembler.add_reference(50, reference[50:])
    assert [f.k for f in assembler.take_complete()] == [60, 80]
    assert assembler.take_complete() == []
    frame = frames[1]
    assert frame.measured == tuple(positions[20])
    assert frame.reference == tuple(reference[20])
    assert frame.command == {"x": 20.0, "y": -20.0}


def test_the_commands_echoes_are_the_measured_positions() -> None:
    assembler = FrameAssembler(("x", "y"), Decimator(0.001, 50.0))
    assembler.add_reference(0, np.zeros((41, 2)))
    assembler.add_command("x", 40, 0.5, 1.25)
    assert assembler.take_complete() == []  # y's echo is still missing
    assembler.add_command("y", 40, -0.5, -2.5)
    (frame,) = assembler.take_complete()
    assert frame.measured == (1.25, -2.5)
    assert frame.command == {"x": 0.5, "y": -0.5}


def test_a_late_part_of_an_emitted_sample_is_ignored() -> None:
    assembler = FrameAssembler(("x",), Decimator(0.001, 50.0))
    for k in (0, 20):
        assembler.add_state(k, [1.0])
        assembler.add_command("x", k, 0.5)
    assembler.add_reference(0, np.ones((21, 1)))
    assert [f.k for f in assembler.take_complete()] == [0, 20]
    assembler.add_state(0, [2.0])  # a duplicate of a shown sample
    assert assembler.take_complete() == []


def test_circle_deviation_is_magnified_along_the_radius() -> None:
    magnification = 250.0
    magnifier = PathMagnifier([CIRCLE], magnification)
    angles = RNG.uniform(0.0, 2.0 * math.pi, 200)
    deviations = RNG.uniform(-5e-3, 5e-3, 200)  # mm: ±5 µm, the size of the real errors
    for angle, d in zip(angles, deviations, strict=True):
        direction = np.array([math.cos(angle), math.sin(angle)])
        point = np.asarray(CENTER) + (RADIUS + d) * direction
        # Analytic reference: the nearest path point is on the same ray, at the radius.
        expected = np.asarray(CENTER) + (RADIUS + magnification * d) * direction
        assert_allclose(magnifier.magnified(point), expected, rtol=0.0, atol=1e-9)
        assert magnifier.contour_error_um(point) == pytest.approx(abs(d) * MM_TO_UM, abs=1e-6)


def test_line_deviation_is_magnified_along_the_normal() -> None:
    line = Line(start=(0.0, 0.0), end=(30.0, 30.0))
    magnifier = PathMagnifier([line], 100.0)
    normal = np.array([-1.0, 1.0]) / math.sqrt(2.0)
    for s, d in zip(RNG.uniform(1.0, 40.0, 50), RNG.uniform(-0.01, 0.01, 50), strict=True):
        foot = s / math.sqrt(2.0) * np.array([1.0, 1.0])
        expected = foot + 100.0 * d * normal
        assert_allclose(magnifier.magnified(foot + d * normal), expected, rtol=0.0, atol=1e-9)


def test_points_on_the_path_next_to_a_junction_stay_where_they_are() -> None:
    # The test part: a 45 degree line into a full circle; the junction is a vertex of both.
    junction = (CENTER[0] - RADIUS, CENTER[1])
    line = Line(start=(junction[0] - 10.0, junction[1] - 10.0), end=junction)
    magnifier = PathMagnifier([line, CIRCLE], 100.0)
    for angle in np.linspace(-0.01, 0.01, 41):  # arc points within 0.1 mm of the junction
        point = np.asarray(CENTER) + RADIUS * np.array([-math.cos(angle), math.sin(angle)])
        assert_allclose(magnifier.magnified(point), point, rtol=0.0, atol=1e-9)


def test_contour_error_and_nearest_point_equal_the_path_geometry() -> None:
    # Lines and partial arcs both ways: the view's scalar search must give the interpolator's
    # exact contour error for points anywhere (near, far, beyond the ends, at arc centres).
    segments = [Line(start=(0.0, 0.0), end=(10.0, 0.0)),
                Arc(start=(10.0, 0.0), end=(15.0, 5.0), center=(10.0, 5.0), clockwise=False),
                Arc(start=(15.0, 5.0), end=(20.0, 10.0), center=(20.0, 5.0), clockwise=True),
                Line(start=(20.0, 10.0), end=(0.0, 10.0))]
    magnifier = PathMagnifier(segments, 50.0)
    points = np.vstack([RNG.uniform(-5.0, 25.0, (300, 2)),
                        [[10.0, 5.0], [20.0, 5.0], [-1.0, -1.0]]])
    expected = contour_error(segments, points) * MM_TO_UM
    for point, want in zip(points, expected, strict=True):
        assert magnifier.contour_error_um(point) == pytest.approx(want, abs=1e-9)
        (qx, qy), distance = magnifier.nearest(point)
        assert math.hypot(point[0] - qx, point[1] - qy) == pytest.approx(distance, abs=1e-12)
        # The nearest point lies on the path itself.
        assert float(contour_error(segments, [[qx, qy]])[0]) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("magnification", [0.0, -3.0, float("inf")])
def test_magnification_must_be_positive(magnification: float) -> None:
    with pytest.raises(ConfigError, match=r"view: magnification=.* must be positive"):
        PathMagnifier([CIRCLE], magnification)


def test_payloads_carry_the_frame_and_the_following_error() -> None:
    assembler = FrameAssembler(("x", "y"), Decimator(0.001, 50.0))
    point = (CENTER[0] + RADIUS + 0.002, CENTER[1])
    assembler.add_state(40, point)
    assembler.add_reference(40, np.array([[CENTER[0] + RADIUS, CENTER[1] + 0.001]]))
    assembler.add_command("x", 40, 0.25)
    assembler.add_command("y", 40, -0.5)
    (frame,) = assembler.take_complete()
    payloads = frame_payloads(frame, ("x", "y"), 0.001, PathMagnifier([CIRCLE], 100.0), 1.0)
    assert payloads["axis/x"]["following_error_um"] == pytest.approx(-2.0, abs=1e-9)
    assert payloads["axis/y"]["following_error_um"] == pytest.approx(1.0, abs=1e-9)
    assert payloads["axis/y"]["command_v"] == -0.5
    assert payloads["contour"]["contour_error_um"] == pytest.approx(2.0, abs=1e-6)
    assert payloads["contour"]["max_contour_error_um"] == pytest.approx(2.0, abs=1e-6)
    assert payloads["xy"]["time_s"] == pytest.approx(0.04)


def test_law_tracker_records_switches_not_repeats() -> None:
    laws = LawTracker()
    assert laws.set("x", "p", 0)
    assert not laws.set("x", "p", 10)
    assert laws.set("x", "zpetc", 500)
    assert laws.payload(600) == {"k": 600, "laws": {"x": "zpetc"},
                                 "switches": [{"k": 500, "axis": "x", "from": "p",
                                               "to": "zpetc"}]}
