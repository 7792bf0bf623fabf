"""Ballbar figures of the bag report (ISO 230-4), its polar plot and its contour-error plot.

No ROS: the report is computed from a synthetic RecordedRun and the figures are read back
from report.json and from the matplotlib Figure objects the plot functions return.

The synthetic circle (:func:`synthetic_arc`): M samples evenly spaced over one turn (M a
multiple of 8) about a centre offset by ``o`` from the programmed one, at radius

    r(θ) = R + a·sin 2θ + s(θ)

where a·sin 2θ is an ellipse (axes at 45°) and s is the same triangular spike of height h
(9 samples wide, peak at the 5th, sum 5h) just after each of the four quadrants, in the
direction of motion. On an even grid over a full turn, sin 2θ and four spikes 90° apart have
no first harmonic, so the least-squares centre is exactly the offset centre and the fitted
radius is R + mean(s) = R + 4·5h/M; sin 2θ and the spikes have no second harmonic either, so
the residual after removing orders 0 to 2 is s - mean(s), and each spike height is h. The
peaks lie 5Δ (Δ = 360°/M) past a quadrant, where a·sin 2θ = ±a·sin 10Δ (both signs occur), and
a·sin 2θ reaches ±a at 45°, 135°, 225° and 315° (grid points when 8 | M), hence

    F_max = max(a, h + a·sin 10Δ),  F_min = min(-a, h - a·sin 10Δ),  G = F_max - F_min.

Before the turn, ``lead`` samples sit at the arc's start 40 µm outside the circle: the settling
after the exact stop, which the approach window must leave out.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np
import pytest

from cnc_interpolator.geometry import Arc, Line, Program
from cnc_interpolator.program_io import describe_run
from cnc_interpolator.standard_parts import standard_test_part
from cnc_interpolator.trajectory import sample_program
from cnc_tools.bags.ballbar import BallbarError, ballbar_figures, check_settings
from cnc_tools.bags.plots import PolarTrace, deviation_ticks, draw_error_time, draw_polar
from cnc_tools.bags.read import RecordedRun
from cnc_tools.bags.report import compute_report, segment_spans, write_report
from cnc_tools.evaluation.evaluate import TESTS, CaseResult
from cnc_tools.evaluation.report import polar_traces
from cnc_tools.evaluation.report import write_report as write_matrix

pytestmark = pytest.mark.ros_free

if TYPE_CHECKING:
    from pathlib import Path

    from matplotlib.figure import Figure

UM = 1e-3  # mm per µm
TS = 1e-3
TOL_UM = 1e-6  # the fits are exact up to rounding (mm coordinates of 10 mm, ~1e-12 µm)
APPROACH_TRANSIENT_UM = 40.0  # the first sample of the test part's circle lies 40 µm out
SPIKE_SHAPE = 1.0 - np.abs(np.arange(1, 10) - 5) / 5.0  # 0.2 .. 1 .. 0.2, sum 5
RADIUS = 5.0
CENTRE = (10.0, 0.0)  # arcs start at (5, 0), angle 180 deg


@dataclass(frozen=True)
class Deviations:
    """Known deviations of a synthetic circle (µm)."""

    offset_um: tuple[float, float]
    ellipse_um: float  # a
    spike_um: float  # h


CCW = Deviations((3.0, -2.0), 1.5, 4.0)
CW = Deviations((-1.0, 2.5), 2.0, -3.0)  # inward spikes


def synthetic_arc(arc: Arc, n_samples: int, dev: Deviations) -> tuple[np.ndarray, int]:
    """Return ``n_samples`` measured points (time order) along ``arc`` and their lead count."""
    turn = 8 * ((n_samples - 1) // 8)  # M samples over the turn
    lead = n_samples - turn
    step = 360.0 / turn
    sign = -1.0 if arc.clockwise else 1.0
    j = np.arange(1, turn + 1)  # the turn's samples at 1..M steps from the start: one period
    theta = np.radians(math.degrees(arc.start_angle) + sign * step * j)
    spike = np.zeros(turn)
    for quarter in range(4):
        spike[quarter * turn // 4 + np.arange(9)] = dev.spike_um * SPIKE_SHAPE
    r = arc.radius + (dev.ellipse_um * np.sin(2.0 * theta) + spike) * UM
    centre = np.asarray(arc.center) + np.asarray(dev.offset_um) * UM
    turn_points = centre + r[:, None] * np.column_stack([np.cos(theta), np.sin(theta)])
    start = np.radians(math.degrees(arc.start_angle))
    lead_point = centre + (arc.radius + APPROACH_TRANSIENT_UM * UM) * np.array(
        [math.cos(start), math.sin(start)])
    return np.vstack([np.tile(lead_point, (lead, 1)), turn_points]), lead


def expected(dev: Deviations, turn: int) -> dict[str, float]:
    """The figures of the module docstring, by hand."""
    a, h = dev.ellipse_um, dev.spike_um
    wobble = a * math.sin(math.radians(10.0 * 360.0 / turn))  # a·sin 2θ at a spike's peak
    high, low = max(a, h + wobble), min(-a, h - wobble)
    return {"G": high - low, "F_max": high, "F_min": low,
            "radius_error": 4.0 * 5.0 * h / turn, "spike": h}


def _arc(clockwise: bool) -> Arc:
    return Arc((RADIUS, 0.0), (RADIUS, 0.0), CENTRE, clockwise)


# ----------------------------------------------------------------- the figures themselves
@pytest.mark.parametrize("clockwise", [False, True], ids=["ccw", "cw"])
def test_the_figures_equal_the_hand_computation(clockwise: bool) -> None:
    dev = CW if clockwise else CCW
    arc = _arc(clockwise)
    points, lead = synthetic_arc(arc, 3604, dev)
    figures = ballbar_figures(arc, points, approach_deg=0.05)  # half a step (0.1 deg)
    want = expected(dev, points.shape[0] - lead)
    assert figures.centre == "least_squares"
    assert figures.approach_samples == lead == 4
    np.testing.assert_allclose(figures.centre_offset_um, dev.offset_um, atol=TOL_UM)
    assert figures.radius_error_um == pytest.approx(want["radius_error"], abs=TOL_UM)
    assert figures.circular_deviation_um == pytest.approx(want["G"], abs=TOL_UM)
    assert figures.radial_max_um == pytest.approx(want["F_max"], abs=TOL_UM)
    assert figures.radial_min_um == pytest.approx(want["F_min"], abs=TOL_UM)
    # The arc starts at 180 deg, where it also ends: the other three reversals count, in
    # the order crossed.
    assert [(r.angle_deg, r.axis) for r in figures.reversals] == (
        [(90.0, "Y"), (0.0, "X"), (270.0, "Y")] if clockwise
        else [(270.0, "Y"), (0.0, "X"), (90.0, "Y")])
    for r in figures.reversals:
        assert r.height_um == pytest.approx(want["spike"], abs=TOL_UM)
        past = 5 * 360.0 / (points.shape[0] - lead)  # the peak, 5 steps past the reversal
        assert r.peak_angle_deg == pytest.approx((r.angle_deg + (-past if clockwise else past))
                                                 % 360.0, abs=1e-6)
    assert figures.max_spike_um == pytest.approx(abs(want["spike"]), abs=TOL_UM)


def test_the_approach_is_left_out_and_counted() -> None:
    arc = _arc(False)
    centred = Deviations((0.0, 0.0), CCW.ellipse_um, CCW.spike_um)  # travel exact on the grid
    points, lead = synthetic_arc(arc, 3610, centred)  # 10 lead samples, 40 µm out
    kept = ballbar_figures(arc, points)  # the default approach
    assert kept.approach_deg == 10.0
    assert kept.deviation_um.max() < APPROACH_TRANSIENT_UM / 4
    # Left out at 10.05 deg: the lead and the turn's samples at 0.1 .. 10.0 deg of travel.
    counted = ballbar_figures(arc, points, approach_deg=10.05)
    assert counted.approach_samples == lead + 100
    clean = ballbar_figures(arc, points[lead:], approach_deg=10.05)
    assert clean.circular_deviation_um == counted.circular_deviation_um
    everything = ballbar_figures(arc, points, approach_deg=0.0)
    assert everything.approach_samples == 0
    assert everything.radial_max_um > APPROACH_TRANSIENT_UM - 1.0  # it would dominate G


def test_a_short_arc_is_evaluated_about_its_programmed_centre() -> None:
    arc = Arc((RADIUS, 0.0), (10.0, RADIUS), CENTRE, True)  # 90 deg, cw from 180 to 90 deg
    theta = np.radians(np.linspace(180.0, 90.0, 901))
    points = np.asarray(CENTRE) + (RADIUS - 2.0 * UM) * np.column_stack(
        [np.cos(theta), np.sin(theta)])
    figures = ballbar_figures(arc, points)
    assert figures.centre == "programmed"
    assert figures.centre_offset_um == (0.0, 0.0)
    assert figures.radial_max_um == pytest.approx(-2.0, abs=TOL_UM)
    assert figures.circular_deviation_um == pytest.approx(0.0, abs=TOL_UM)


@pytest.mark.parametrize(("approach", "window", "message"), [
    (-1.0, 20.0, "approach_deg=-1 deg is outside 0 <= approach_deg < 360 deg"),
    (360.0, 20.0, "approach_deg=360 deg is outside"),
    (10.0, 0.0, "window_deg=0 deg is outside 0 < window_deg <= 90 deg"),
    (10.0, 91.0, "window_deg=91 deg is outside")])
def test_bad_windows_are_refused_with_value_and_range(approach: float, window: float,
                                                      message: str) -> None:
    with pytest.raises(BallbarError, match=re.escape(message)):
        check_settings(approach, window)


# ----------------------------------------------------------------- the report
def _program() -> Program:
    """A line, then a CCW and a CW full circle of 5 mm radius (as the bag test's run)."""
    return Program((Line((0.0, 0.0), (RADIUS, 0.0)), _arc(False), _arc(True)), 2000.0, 1000.0,
                   0.3)


def _synthetic_run(program: Program) -> tuple[RecordedRun, dict[int, int]]:
    """The reference positions, with the synthetic circles on the arcs; lead count per arc."""
    traj = sample_program(program, dt=TS)
    measured = traj.position.copy()
    leads = {}
    for index, dev in ((1, CCW), (2, CW)):
        on = traj.segment == index
        measured[on], leads[index] = synthetic_arc(program.segments[index], int(on.sum()), dev)
    n = measured.shape[0]
    text = describe_run(program, ts=TS, axes=["x", "y"], n_samples=n)
    stamps = np.arange(n, dtype=np.int64) * round(TS * 1e9)
    return RecordedRun(text, stamps, [["x", "y"]] * n, list(measured), stamps.copy()), leads


def test_the_report_holds_the_hand_computed_figures_per_direction(tmp_path: Path) -> None:
    program = _program()
    run, leads = _synthetic_run(program)
    report = compute_report(run, approach_deg=0.1)
    write_report(report, tmp_path)
    data = json.loads((tmp_path / "report.json").read_text())
    assert data["circle_settings"]["approach_deg"] == 0.1
    segment = sample_program(program, dt=TS).segment
    for circle, dev in zip(data["circles"], (CCW, CW), strict=True):
        index = circle["segment"]
        turn = int(np.sum(segment == index)) - leads[index]
        want = expected(dev, turn)
        assert circle["approach_samples"] == leads[index]
        np.testing.assert_allclose(circle["centre_offset_um"], dev.offset_um, atol=TOL_UM)
        assert circle["circular_deviation_um"] == pytest.approx(want["G"], abs=TOL_UM)
        assert circle["radial_max_um"] == pytest.approx(want["F_max"], abs=TOL_UM)
        assert circle["radial_min_um"] == pytest.approx(want["F_min"], abs=TOL_UM)
        assert set(circle["reversal_spike_um"]) == {"0", "90", "270"}
        for height in circle["reversal_spike_um"].values():
            assert height == pytest.approx(want["spike"], abs=TOL_UM)
        assert circle["reversal_axis"] == {"0": "X", "90": "Y", "270": "Y"}
        direction = data["circles_by_direction"][circle["direction"]]
        assert direction["circular_deviation_um"] == circle["circular_deviation_um"]
        assert direction["max_reversal_spike_um"] == pytest.approx(abs(want["spike"]),
                                                                   abs=TOL_UM)
    assert [c["direction"] for c in data["circles"]] == ["ccw", "cw"]


def test_the_default_approach_leaves_out_the_exact_stop_settling() -> None:
    run, leads = _synthetic_run(_program())
    report = compute_report(run)
    for circle in report.circles:
        assert circle["approach_deg"] == 10.0
        assert circle["approach_samples"] > leads[circle["segment"]]
        assert circle["radial_max_um"] < APPROACH_TRANSIENT_UM / 4
    with_it = compute_report(run, approach_deg=0.0)
    assert all(c["radial_max_um"] > APPROACH_TRANSIENT_UM - 1.0 for c in with_it.circles)


# ----------------------------------------------------------------- the pictures
def _label_value(text: str) -> float:
    """The number of a deviation tick label ("+2 µm", "0 µm", "-2.5 µm")."""
    match = re.fullmatch(r"([+-]?\d+(?:\.\d+)?) µm", text)
    assert match, f"tick label {text!r} is not a deviation in µm"
    return float(match.group(1))


def _polar(traces: list[PolarTrace]) -> Figure:
    fig = draw_polar(traces)
    fig.canvas.draw()  # the tick labels are formatted at draw time
    return fig


def test_the_polar_scale_is_the_deviation_in_um_about_the_nominal_circle() -> None:
    arc = _arc(False)
    points, _ = synthetic_arc(arc, 3604, CCW)
    figures = ballbar_figures(arc, points, approach_deg=0.05)
    fig = _polar([PolarTrace("1 arc ccw R5", RADIUS, figures)])
    try:
        ax = fig.axes[0]
        ticks = np.asarray(ax.get_yticks())
        labels = [t.get_text() for t in ax.get_yticklabels()]
        np.testing.assert_array_equal([_label_value(t) for t in labels], ticks)
        assert 0.0 in ticks
        np.testing.assert_allclose(ticks, -ticks[::-1])  # symmetric about the nominal circle
        assert ticks[0] <= figures.radial_min_um
        assert figures.radial_max_um <= ticks[-1]
        assert ax.get_rorigin() < ticks[0]  # the nominal circle is a ring, not the centre
        assert tuple(ax.get_ylim()) == (ticks[0], ticks[-1])
        lines = {line.get_label(): line for line in ax.get_lines()}
        nominal = next(v for k, v in lines.items() if k.startswith("nominal circle R5 mm"))
        np.testing.assert_array_equal(nominal.get_ydata(), 0.0)
        # The trace is drawn at r = F in µm, so the rings read as deviations.
        np.testing.assert_array_equal(lines["1 arc ccw R5"].get_ydata(), figures.deviation_um)
        marks = [line for line in ax.get_lines() if line.get_marker() == "v"]
        assert sorted(float(m.get_ydata()[0]) for m in marks) == sorted(
            r.peak_deviation_um for r in figures.reversals)
        notes = [t.get_text() for t in ax.texts]
        for r in figures.reversals:
            assert f"{r.axis} reversal\n{r.height_um:+.2f} µm" in notes
        words = "\n".join(t.get_text() for t in fig.texts)
        assert f"G {figures.circular_deviation_um:.2f} µm" in words
        assert f"F max {figures.radial_max_um:+.2f}" in words
        assert f"F min {figures.radial_min_um:+.2f} µm" in words
        assert "first 10° of travel" not in words
        assert "first 0.05° of travel" in words
    finally:
        plt.close(fig)


@pytest.mark.parametrize(("low", "high"), [(-2.44, -0.1), (-1.5, 5.49), (0.0, 0.0),
                                           (-40.0, 2.0), (-0.3, 0.2)])
def test_deviation_ticks_are_round_symmetric_and_enclose(low: float, high: float) -> None:
    ticks = deviation_ticks(low, high)
    steps = np.diff(ticks)
    np.testing.assert_allclose(steps, steps[0])
    assert 0.0 in ticks
    assert ticks[0] <= min(low, -1.0)
    assert ticks[-1] >= max(high, 1.0)
    assert ticks[-1] - steps[0] < max(abs(low), abs(high), 1.0)  # no empty outer ring


def test_the_contour_error_plot_labels_its_segments() -> None:
    program = standard_test_part()
    time_s = np.arange(sample_program(program, dt=TS).segment.size) * TS
    spans = segment_spans(program, TS, time_s)
    assert [s.label for s in spans] == ["0 line", "1 arc ccw R10", "end hold"]
    assert spans[0].start_s == 0.0
    assert spans[-1].end_s == time_s[-1]
    fig = draw_error_time(time_s, np.ones_like(time_s), [s.start_s for s in spans[1:]],
                          spans=spans)
    try:
        ax = fig.axes[0]
        texts = {t.get_text(): t for t in ax.texts}
        assert set(texts) == {s.label for s in spans}
        for span in spans:
            assert texts[span.label].get_position()[0] == pytest.approx(
                0.5 * (span.start_s + span.end_s))
    finally:
        plt.close(fig)
    cw = segment_spans(_program(), TS, np.arange(sample_program(_program(), dt=TS).segment.size)
                       * TS)
    assert [s.label for s in cw] == ["0 line", "1 arc ccw R5", "2 arc cw R5", "end hold"]


def test_the_evaluation_polar_plot_uses_the_same_figures(tmp_path: Path) -> None:
    arc = next(t.program.segments[0] for t in TESTS if t.name == "circle@1000")
    assert isinstance(arc, Arc)
    points, _ = synthetic_arc(arc, 4004, CCW)
    d = points - np.asarray(arc.center)  # what run_case keeps: angle and radial deviation
    angle = np.degrees(np.arctan2(d[:, 1], d[:, 0])) % 360.0
    radial = (np.hypot(d[:, 0], d[:, 1]) - arc.radius) * 1e3
    case = CaseResult("p", "circle@1000", "a", *(5 * [1.0]), 1.0, angle, radial, radial)
    (trace,) = polar_traces([case], "circle@1000")
    direct = ballbar_figures(arc, points)  # the bag report's figures of the same points
    assert trace.figures.approach_samples == direct.approach_samples
    for name in ("circular_deviation_um", "radial_max_um", "radial_min_um"):
        assert getattr(trace.figures, name) == pytest.approx(getattr(direct, name), abs=TOL_UM)
    np.testing.assert_allclose(trace.figures.centre_offset_um, direct.centre_offset_um,
                               atol=TOL_UM)
    written = write_matrix([case], tmp_path)
    assert tmp_path / "polar_a_circle_1000.png" in written
