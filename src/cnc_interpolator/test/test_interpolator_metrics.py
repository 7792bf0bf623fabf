"""Per-segment statistics against constructed measurements with known errors."""

import json
import math

import numpy as np
import pytest

from cnc_interpolator.errors import ParameterError
from cnc_interpolator.geometry import Line, Program
from cnc_interpolator.metrics import SegmentStats, stats_to_dict, summarize
from cnc_interpolator.standard_parts import circle, line_at_angle
from cnc_interpolator.trajectory import sample_program, steady_state_mask


def _line_then_circle():
    # A line up x = -10 ending tangentially into a CW circle of radius 10 about the origin.
    line = Line((-10.0, -10.0), (-10.0, 0.0))
    return Program(
        segments=(line, circle((0.0, 0.0), 10.0, start_angle_deg=180.0, clockwise=True)),
        feedrate=2400.0,
        acceleration=2000.0,
        settle_time=0.1,
    )


def test_radial_offset_gives_constant_error_everywhere():
    program = _line_then_circle()
    traj = sample_program(program, dt=1e-3)
    d = 0.004  # mm
    measured = traj.position.copy()
    on_line = traj.segment == 0
    # Offsets away from the other segment so that the nearest segment stays the own one:
    # the line samples move to x = -10 - d (reference: distance d to the line x = -10, and
    # hypot(10 + d, y) - 10 >= d to the circle); circle and hold samples move to radius R - d
    # (reference: d from the circle, and >= d from the line, whose points have radius >= 10).
    measured[on_line, 0] -= d
    measured[~on_line] *= (10.0 - d) / 10.0
    stats = summarize(program, traj, measured)
    assert [(s.index, s.kind) for s in stats] == [(0, "line"), (1, "arc"), (-1, "hold")]
    assert sum(s.samples for s in stats) == traj.n_samples
    for entry in stats:
        assert entry.max_um == pytest.approx(d * 1000.0, abs=1e-9)
        assert entry.rms_um == pytest.approx(d * 1000.0, abs=1e-9)
        assert entry.mean_abs_um == pytest.approx(d * 1000.0, abs=1e-9)
    steady = steady_state_mask(traj, settle_time=0.2)
    for entry in stats[:2]:
        assert entry.steady_samples == int((steady & (traj.segment == entry.index)).sum())
        assert entry.steady_samples > 0
        assert entry.steady_max_um == pytest.approx(d * 1000.0, abs=1e-9)
    # The line's following error ref - meas is exactly (d, 0), in µm.
    assert stats[0].steady_following_um == pytest.approx((d * 1000.0, 0.0), abs=1e-9)
    hold = stats[2]
    assert hold.samples == int((traj.segment == -1).sum())
    assert hold.steady_samples == 0
    assert math.isnan(hold.steady_max_um)
    assert all(math.isnan(x) for x in hold.steady_following_um)


def test_time_lag_on_a_line_is_following_error_not_contour_error():
    F, a, dt, lag = 3000.0, 1000.0, 1e-3, 5  # v = 50 mm/s, lag 5 samples = 5 ms
    program = Program(
        segments=(line_at_angle((0.0, 0.0), 30.0, 40.0),), feedrate=F, acceleration=a
    )
    traj = sample_program(program, dt=dt)
    measured = np.vstack([np.tile(traj.position[0], (lag, 1)), traj.position[:-lag]])
    stats = summarize(program, traj, measured, settle_time=0.02)
    line_stats = stats[0]
    # Reference: the lagging point lies on the line, so the contour error is zero ...
    assert line_stats.max_um == pytest.approx(0.0, abs=1e-9)
    # ... while the steady following error is v * lag * dt along the direction (cos 30, sin 30).
    following = 50.0 * lag * dt * 1000.0
    expected = (following * math.cos(math.radians(30)), following * math.sin(math.radians(30)))
    assert line_stats.steady_following_um == pytest.approx(expected, abs=1e-6)


def test_stats_to_dict_is_strict_json():
    program = _line_then_circle()
    traj = sample_program(program, dt=2e-3)
    stats = summarize(program, traj, traj.position)
    as_list = stats_to_dict(stats)
    text = json.dumps(as_list, allow_nan=False)
    decoded = json.loads(text)
    assert decoded[-1]["kind"] == "hold"
    assert decoded[-1]["steady_max_um"] is None
    assert decoded[-1]["steady_following_um"] == [None, None]
    single = stats_to_dict(stats[0])
    assert single == as_list[0]
    assert set(single) == set(SegmentStats.__dataclass_fields__)


def test_empty_segment_gives_nan_statistics():
    # A very short second line at coarse dt gets no samples of its own.
    program = Program(
        segments=(Line((0.0, 0.0), (10.0, 0.0)), Line((10.0, 0.0), (10.0, 1e-6))),
        feedrate=600.0,
        acceleration=100.0,
    )
    traj = sample_program(program, dt=0.007)  # segment 1 spans [1.1, 1.1002) s: no sample
    assert not np.any(traj.segment == 1)
    stats = summarize(program, traj, traj.position)
    assert stats[1].samples == 0
    assert math.isnan(stats[1].max_um)
    assert stats_to_dict(stats[1])["rms_um"] is None


def test_input_checks():
    program = _line_then_circle()
    traj = sample_program(program, dt=2e-3)
    with pytest.raises(ParameterError, match="measured has shape"):
        summarize(program, traj, traj.position[:-1])
    other = Program(segments=program.segments[:1], feedrate=2400.0, acceleration=2000.0)
    with pytest.raises(ParameterError, match="refers to segment 1"):
        summarize(other, traj, traj.position)
