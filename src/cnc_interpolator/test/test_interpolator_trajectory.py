"""Sampled trajectories: analytic references and randomized invariant sweeps."""

import math

import numpy as np
import pytest

from cnc_interpolator.errors import ParameterError, PathError
from cnc_interpolator.geometry import Arc, Line, Program
from cnc_interpolator.standard_parts import circle, line_at_angle
from cnc_interpolator.trajectory import (
    NORMAL_ACCEL_FRACTION,
    SampledTrajectory,
    sample_program,
    segment_profile,
    steady_state_mask,
)

SQRT1_2 = math.sqrt(0.5)


def _norm(vectors):
    return np.hypot(vectors[:, 0], vectors[:, 1])


# --------------------------------------------------------------------------------------------
# Analytic references
# --------------------------------------------------------------------------------------------


def test_single_45_degree_line():
    F, a, L, dt = 3000.0, 500.0, 20.0, 1e-3
    v = F / 60.0  # 50 mm/s
    program = Program(
        segments=(line_at_angle((1.0, 2.0), 45.0, L),),
        feedrate=F,
        acceleration=a,
        settle_time=0.25,
    )
    traj = sample_program(program, dt=dt)
    # Reference: trapezoid T = L/v + v/a = 0.5 s; hold 0.25 s; samples 0..ceil(0.75/dt).
    T = L / v + v / a
    assert traj.n_samples == math.ceil((T + 0.25) / dt) + 1
    assert tuple(traj.position[0]) == program.start_point
    assert tuple(traj.position[-1]) == program.end_point
    direction = np.array([SQRT1_2, SQRT1_2])
    t = traj.time
    cruise = traj.cruise
    # Cruise phase: t in [v/a, T - v/a) = [0.1, 0.4) s.
    np.testing.assert_array_equal(cruise, (t >= v / a - 1e-12) & (t < T - v / a - 1e-12))
    np.testing.assert_allclose(traj.velocity[cruise], np.tile(v * direction, (cruise.sum(), 1)))
    accelerating = t < v / a - 1e-12
    np.testing.assert_allclose(
        traj.acceleration[accelerating],
        np.tile(a * direction, (accelerating.sum(), 1)),
        atol=1e-12,
    )
    # Position along the line follows s = a t^2 / 2 while accelerating.
    s_ref = 0.5 * a * t[accelerating] ** 2
    expected = np.asarray(program.start_point) + s_ref[:, None] * direction
    np.testing.assert_allclose(traj.position[accelerating], expected, atol=1e-12)
    hold = traj.segment == -1
    np.testing.assert_array_equal(hold, t >= T - 1e-12)
    np.testing.assert_array_equal(traj.position[hold], np.tile(program.end_point, (hold.sum(), 1)))
    assert not traj.velocity[hold].any()
    assert not traj.acceleration[hold].any()


@pytest.mark.parametrize("clockwise", [False, True])
def test_full_circle_radius_speed_and_centripetal_acceleration(clockwise):
    R, c, F, a = 10.0, (3.0, -4.0), 2000.0, 2000.0
    v = F / 60.0
    program = Program(
        segments=(circle(c, R, start_angle_deg=-60.0, clockwise=clockwise),),
        feedrate=F,
        acceleration=a,
    )
    traj = sample_program(program, dt=1e-3)
    rel = traj.position - c
    # Reference: every sample lies on the circle |p - c| = R.
    np.testing.assert_allclose(_norm(rel), R, atol=1e-12)
    cruise = traj.cruise
    assert cruise.sum() > 1000
    # Reference: cruise speed F/60, centripetal acceleration v^2/R towards the centre.
    np.testing.assert_allclose(_norm(traj.velocity[cruise]), v, atol=1e-9)
    np.testing.assert_allclose(_norm(traj.acceleration[cruise]), v**2 / R, atol=1e-9)
    np.testing.assert_allclose(traj.acceleration[cruise], -rel[cruise] * v**2 / R**2, atol=1e-9)
    cross = rel[:, 0] * traj.velocity[:, 1] - rel[:, 1] * traj.velocity[:, 0]
    moving = _norm(traj.velocity) > 0
    assert np.all(np.sign(cross[moving]) == (-1.0 if clockwise else 1.0))
    # Tangential acceleration sqrt(a^2 - (v^2/R)^2) keeps |a| <= a_max while ramping.
    a_t = math.sqrt(a**2 - (v**2 / R) ** 2)
    profile = segment_profile(program, 0)
    assert profile.a_max == pytest.approx(a_t, rel=1e-15)
    assert profile.duration == pytest.approx(2 * math.pi * R / v + v / a_t, rel=1e-14)
    assert np.all(_norm(traj.acceleration) <= a * (1 + 1e-12))
    assert tuple(traj.position[-1]) == program.end_point


def test_velocity_and_acceleration_are_derivatives_of_position():
    R, F, a, dt = 4.0, 3000.0, 1500.0, 2e-4
    v = F / 60.0
    line = line_at_angle((0.0, 0.0), 30.0, 15.0)
    centre = (line.end[0] + R * 0.5, line.end[1] - R * math.sqrt(3) / 2)
    half_circle = Arc(
        start=line.end,
        end=(2 * centre[0] - line.end[0], 2 * centre[1] - line.end[1]),
        center=centre,
        clockwise=True,
    )
    program = Program(segments=(line, half_circle), feedrate=F, acceleration=a)
    traj = sample_program(program, dt=dt)
    p, vel, acc = traj.position, traj.velocity, traj.acceleration
    v_fd = (p[2:] - p[:-2]) / (2 * dt)
    a_fd = (vel[2:] - vel[:-2]) / (2 * dt)
    # Reference: central differences of piecewise-quadratic motion are exact inside a phase;
    # a phase switch inside the stencil costs at most a dt / 2 (plus a curvature term).
    x = v * dt / R  # angle turned per sample in cruise on the arc
    assert np.max(_norm(v_fd - vel[1:-1])) <= a * dt / 2 + v * x**2 / 6
    seg, cruise = traj.segment, traj.cruise
    all_cruise = cruise[:-2] & cruise[1:-1] & cruise[2:]
    on_line = all_cruise & (seg[:-2] == 0) & (seg[2:] == 0)
    np.testing.assert_allclose(_norm(v_fd - vel[1:-1])[on_line], 0.0, atol=1e-9)
    np.testing.assert_allclose(_norm(a_fd - acc[1:-1])[on_line], 0.0, atol=1e-8)
    # Reference: uniform circular motion; the central difference of p (and of v) is shortened
    # by the factor sin(x)/x, so the errors are v (1 - sin x / x) and (v^2/R) (1 - sin x / x).
    on_arc = all_cruise & (seg[:-2] == 1) & (seg[2:] == 1)
    assert on_arc.sum() > 1000
    shrink = 1.0 - math.sin(x) / x
    np.testing.assert_allclose(_norm(v_fd - vel[1:-1])[on_arc], v * shrink, atol=1e-9)
    np.testing.assert_allclose(_norm(a_fd - acc[1:-1])[on_arc], v**2 / R * shrink, atol=1e-8)


def test_segment_boundaries_fall_between_samples():
    F, a, dt = 1200.0, 300.0, 7e-4  # v = 20 mm/s
    first = Line((0.0, 0.0), (5.0, 0.0))
    second = Line((5.0, 0.0), (5.0, 3.0), feedrate=600.0)
    program = Program(segments=(first, second), feedrate=F, acceleration=a, settle_time=0.0)
    traj = sample_program(program, dt=dt)
    T0 = 5.0 / 20.0 + 20.0 / a  # reference: trapezoid duration of segment 0
    T1 = 3.0 / 10.0 + 10.0 / a
    t = traj.time
    expected = np.where(t < T0, 0, np.where(t < T0 + T1, 1, -1))
    expected[-1] = -1
    np.testing.assert_array_equal(traj.segment, expected)
    # Samples of segment 1 are evaluated at local time t - T0 (s = a (t - T0)^2 / 2 at first).
    k = int(np.argmax(traj.segment == 1))
    assert traj.position[k, 1] == pytest.approx(0.5 * a * (t[k] - T0) ** 2, abs=1e-12)
    # Last sample is the end point exactly even without a settle hold.
    assert tuple(traj.position[-1]) == (5.0, 3.0)
    assert t[-1] >= T0 + T1 - 1e-12


def test_tight_arc_speed_is_capped_by_centripetal_acceleration():
    R, F, a = 0.5, 6000.0, 1000.0  # commanded v = 100 mm/s would need v^2/R = 20000 mm/s^2
    program = Program(segments=(circle((0.0, 0.0), R),), feedrate=F, acceleration=a)
    traj = sample_program(program, dt=1e-4)
    v_cap = math.sqrt(NORMAL_ACCEL_FRACTION * a * R)  # reference: v^2 / R = 0.866 a_max
    np.testing.assert_allclose(_norm(traj.velocity[traj.cruise]), v_cap, rtol=1e-12)
    assert np.all(_norm(traj.acceleration) <= a * (1 + 1e-12))
    assert segment_profile(program, 0).a_max == pytest.approx(a / 2, rel=1e-12)
    with pytest.raises(ParameterError, match="normal_accel_fraction"):
        sample_program(program, dt=1e-3, normal_accel_fraction=1.0)


@pytest.mark.parametrize("dt", [0.0, -1e-3, math.nan, math.inf])
def test_invalid_dt_is_rejected(dt):
    program = Program(segments=(Line((0.0, 0.0), (1.0, 0.0)),), feedrate=60.0, acceleration=10.0)
    with pytest.raises(ParameterError, match="dt="):
        sample_program(program, dt=dt)


def test_invalid_program_and_excessive_sample_count_are_rejected():
    bad = Program(segments=(Line((0.0, 0.0), (0.0, 0.0)),), feedrate=60.0, acceleration=10.0)
    with pytest.raises(PathError, match="segment 0 \\(line\\)"):
        sample_program(bad, dt=1e-3)
    slow = Program(segments=(Line((0.0, 0.0), (1000.0, 0.0)),), feedrate=1.0, acceleration=1.0)
    with pytest.raises(ParameterError, match="MAX_SAMPLES"):
        sample_program(slow, dt=1e-4)


def test_arrays_are_read_only():
    program = Program(segments=(Line((0.0, 0.0), (1.0, 0.0)),), feedrate=60.0, acceleration=10.0)
    traj = sample_program(program, dt=1e-3)
    with pytest.raises(ValueError, match="read-only"):
        traj.position[0, 0] = 1.0


# --------------------------------------------------------------------------------------------
# Steady-state mask
# --------------------------------------------------------------------------------------------


def test_steady_state_mask_on_a_line():
    F, a, dt, settle = 6000.0, 1000.0, 7e-4, 0.05  # v = 100 mm/s, accel time 0.1 s
    program = Program(segments=(Line((0.0, 0.0), (50.0, 0.0)),), feedrate=F, acceleration=a)
    traj = sample_program(program, dt=dt)
    mask = steady_state_mask(traj, settle_time=settle)
    first_cruise = math.ceil(0.1 / dt)  # 143
    assert int(np.argmax(traj.cruise)) == first_cruise
    # Counted from the first cruise sample: need (k - 143) dt >= 0.05 s, i.e. k >= 215.
    assert int(np.argmax(mask)) == first_cruise + math.ceil(settle / dt)
    assert np.all(traj.cruise[mask])
    assert mask.sum() == traj.cruise.sum() - math.ceil(settle / dt)
    np.testing.assert_array_equal(steady_state_mask(traj, settle_time=0.0), traj.cruise)


def test_steady_state_runs_restart_at_segment_changes():
    n = 8
    traj = SampledTrajectory(
        dt=0.1,
        position=np.zeros((n, 2)),
        velocity=np.zeros((n, 2)),
        acceleration=np.zeros((n, 2)),
        segment=np.array([0, 0, 0, 0, 1, 1, 1, -1]),
        cruise=np.array([True, True, True, True, True, True, False, False]),
    )
    mask = steady_state_mask(traj, settle_time=0.2)
    np.testing.assert_array_equal(mask, [False, False, True, True, False, False, False, False])
    with pytest.raises(ParameterError, match="settle_time"):
        steady_state_mask(traj, settle_time=-1.0)


# --------------------------------------------------------------------------------------------
# Randomized invariant sweep
# --------------------------------------------------------------------------------------------


def _random_program(rng):
    point = tuple(float(x) for x in rng.uniform(-50.0, 50.0, 2))
    segments = []
    for _ in range(int(rng.integers(1, 7))):
        feed = None if rng.random() < 0.5 else float(rng.uniform(50.0, 15000.0))
        if rng.random() < 0.5:
            length = float(10 ** rng.uniform(-1.5, 1.5))  # 0.03 .. 30 mm, many triangular
            segment = line_at_angle(point, rng.uniform(0.0, 360.0), length, feedrate=feed)
        else:
            R = float(10 ** rng.uniform(-0.7, 1.3))  # 0.2 .. 20 mm, tight arcs get capped
            towards_centre = rng.uniform(-math.pi, math.pi)
            centre = (
                point[0] + R * math.cos(towards_centre),
                point[1] + R * math.sin(towards_centre),
            )
            a0 = towards_centre + math.pi
            sweep = 2 * math.pi if rng.random() < 0.2 else float(rng.uniform(0.05, 2 * math.pi))
            clockwise = bool(rng.integers(2))
            a1 = a0 - sweep if clockwise else a0 + sweep
            end = (
                point
                if sweep == 2 * math.pi
                else (
                    centre[0] + R * math.cos(a1),
                    centre[1] + R * math.sin(a1),
                )
            )
            segment = Arc(point, end, centre, clockwise=clockwise, feedrate=feed)
        segments.append(segment)
        point = segment.end
    return Program(
        segments=tuple(segments),
        feedrate=float(rng.uniform(100.0, 12000.0)),
        acceleration=float(10 ** rng.uniform(2.0, 4.0)),
        settle_time=float(rng.uniform(0.0, 0.5)),
    )


def test_randomized_trajectory_invariants():
    rng = np.random.default_rng(20250101)
    for _ in range(500):
        program = _random_program(rng)
        dt = float(10 ** rng.uniform(-4.0, -2.3))  # 0.1 .. 5 ms
        traj = sample_program(program, dt=dt)
        a_max = program.acceleration
        limits = np.array(
            [program.segment_feedrate(i) / 60.0 for i in range(len(program.segments))] + [0.0]
        )
        speed, accel = _norm(traj.velocity), _norm(traj.acceleration)
        for array in (traj.position, traj.velocity, traj.acceleration):
            assert np.all(np.isfinite(array))
        # Feed never exceeds its (segment) limit; acceleration magnitude within a_max.
        assert np.all(speed <= limits[traj.segment] + 1e-9)
        assert np.all(accel <= a_max * (1 + 1e-12) + 1e-9)
        # Exact start and end; final hold at rest.
        assert tuple(traj.position[0]) == program.start_point
        assert tuple(traj.position[-1]) == program.end_point
        assert traj.segment[-1] == -1
        assert speed[-1] == 0.0
        # Segments in order, each sample evaluated in the segment containing it.
        assert np.all(np.diff(traj.segment[traj.segment >= 0]) >= 0)
        # Continuity: sample-to-sample jumps bounded by v_max dt and a_max dt.
        v_max = limits.max()
        assert np.max(_norm(np.diff(traj.position, axis=0))) <= v_max * dt + 1e-9
        assert np.max(_norm(np.diff(traj.velocity, axis=0))) <= a_max * dt * (1 + 1e-9) + 1e-9
        # Cruise samples move at the constant profile speed; steady samples are cruise samples.
        for index in np.unique(traj.segment[traj.cruise]):
            in_cruise = traj.cruise & (traj.segment == index)
            v_seg = segment_profile(program, int(index)).v_max
            np.testing.assert_allclose(speed[in_cruise], v_seg, rtol=1e-12)
        steady = steady_state_mask(traj, settle_time=0.05)
        assert np.all(traj.cruise[steady])
        # Hold lasts at least settle_time.
        assert (traj.segment == -1).sum() * dt >= program.settle_time - 1e-12
