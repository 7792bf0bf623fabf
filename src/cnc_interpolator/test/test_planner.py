"""The look-ahead, jerk-limited feed planner, judged on the sampled reference.

Every check works on the reference as the axes receive it: positions sampled at Ts, with
velocity, acceleration and jerk taken as finite differences at Ts (not the planner's own
formulas). Stopping distances come from an independent closed form of jerk-limited braking,
contour errors from the exact geometry of :mod:`cnc_interpolator.contour`.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from cnc_interpolator.blending import blend_moves
from cnc_interpolator.contour import contour_error
from cnc_interpolator.gcode import Move, load_gcode, parse_gcode
from cnc_interpolator.limits import MachineLimits
from cnc_interpolator.part_program import plan_part
from cnc_interpolator.planner import FeedPlanner
from cnc_interpolator.scurve import SCurve, peak_speed, ramp_distance, reachable_speed

TS = 1e-3
PARTS = Path(__file__).resolve().parents[3] / "config" / "parts"
ASYMMETRIC = MachineLimits(velocity=(200.0, 120.0), acceleration=(800.0, 500.0),
                           jerk=(40000.0, 20000.0), rapid_feed=9000.0)


def chord_circle(mode, n=720, feed=3000.0, radius=10.0):
    lines = ["G21 G90 G17", mode, f"G0 X{radius} Y0", f"G1 F{feed}"]
    for i in range(1, n + 1):
        th = 2.0 * math.pi * i / n
        lines.append(f"X{radius * math.cos(th):.6f} Y{radius * math.sin(th):.6f}")
    return "\n".join(lines) + "\nM2\n"


def random_polyline(seed, mode, count=150):
    rng = np.random.default_rng(seed)
    steps = rng.normal(0.0, 1.0, size=(count, 2)) * rng.choice([0.05, 0.5, 3.0], size=(count, 1))
    points = np.cumsum(steps, axis=0)
    feeds = rng.choice([600.0, 2000.0, 5000.0], size=count)
    body = "\n".join(f"G1 X{x:.5f} Y{y:.5f} F{f:g}" for (x, y), f in zip(points, feeds,
                                                                        strict=True))
    return f"G21 G90 {mode}\n{body}\nM2\n"


MIXED = """G21 G90 G64 P0.02
G0 X5 Y5
G1 X20 F3000
G2 X25 Y10 I0 J5
G1 Y20
G4 P0.1
G3 X15 Y20 R5
G61 G1 X10 Y12
G64 G1 X2 Y2
G0 X0 Y0
M2
"""

PROGRAMS = {
    "chord circle G64 P0.01": chord_circle("G64 P0.01"),
    "chord circle G61": chord_circle("G61", n=90),
    "random polyline G64 P0.005": random_polyline(1, "G64 P0.005"),
    "random polyline G64": random_polyline(2, "G64"),
    "mixed arcs, dwell, rapids": MIXED,
    **{f"part {p.stem}": p.read_text() for p in sorted(PARTS.glob("*.ngc"))},
}
CASES = [(name, MachineLimits(), 256) for name in PROGRAMS] + [
    ("random polyline G64 P0.005", ASYMMETRIC, 256),
    ("mixed arcs, dwell, rapids", ASYMMETRIC, 256),
    ("chord circle G64 P0.01", MachineLimits(), 2),
    ("random polyline G64", ASYMMETRIC, 3),
]


def plan(text, limits=None, window=256):
    return plan_part(parse_gcode(text), ts=TS, limits=limits, window=window)


def finite_differences(position):
    v = np.diff(position, axis=0) / TS
    a = np.diff(v, axis=0) / TS
    j = np.diff(a, axis=0) / TS
    return v, a, j


def braking_distance(v, a, a_max, j_max):
    """Shortest jerk-limited stop from speed v >= 0 and path acceleration a (closed form).

    Jerk -J until the deceleration reaches a_p, hold a_p, jerk +J to zero acceleration as the
    speed reaches zero; a_p = min(A, sqrt(J v + a^2 / 2)). If the state already decelerates
    harder than needed, the bound v * |a| / J (time to release the deceleration) is used.
    """
    a_p = np.minimum(a_max, np.sqrt(j_max * v + 0.5 * a * a))
    t1 = (a + a_p) / j_max
    ok = t1 >= 0.0
    t1 = np.where(ok, t1, 0.0)
    v1 = v + a * t1 - 0.5 * j_max * t1**2
    s1 = v * t1 + 0.5 * a * t1**2 - j_max * t1**3 / 6.0
    t3 = a_p / j_max
    t2 = np.maximum((v1 - 0.5 * a_p * t3) / np.maximum(a_p, 1e-300), 0.0)
    v2 = v1 - a_p * t2
    s2 = v1 * t2 - 0.5 * a_p * t2**2
    s3 = v2 * t3 - 0.5 * a_p * t3**2 + j_max * t3**3 / 6.0
    return np.where(v <= 0.0, 0.0, np.where(ok, s1 + s2 + s3, v * np.abs(a) / j_max))


@pytest.mark.parametrize(("name", "limits", "window"), CASES)
def test_sampled_reference_respects_every_axis_limit(name, limits, window):
    part = plan(PROGRAMS[name], limits, window)
    v, a, j = finite_differences(part.position)
    for axis in range(2):
        assert np.abs(v[:, axis]).max() <= limits.velocity[axis] + 1e-6  # mm/s
        assert np.abs(a[:, axis]).max() <= limits.acceleration[axis] + 1e-3  # mm/s^2
        assert np.abs(j[:, axis]).max() <= limits.jerk[axis] + 1.0  # mm/s^3
    assert np.isfinite(part.position).all()
    # Programmed feed: no sample of a feed move is faster than its F.
    feeds = {m.line: m.segment.feedrate for m in parse_gcode(PROGRAMS[name])
             if isinstance(m, Move) and not m.rapid}
    speed = np.hypot(*v.T)
    for line, feed in feeds.items():
        on_line = (part.line[:-1] == line) & (part.line[1:] == line)  # both samples on it
        if on_line.any():
            assert speed[on_line].max() <= feed / 60.0 + 1e-6, line


@pytest.mark.parametrize(("name", "limits", "window"), CASES)
def test_a_stop_is_possible_from_every_sample(name, limits, window):
    part = plan(PROGRAMS[name], limits, window)
    step = np.hypot(*np.diff(part.position, axis=0).T)
    travelled = np.concatenate(([0.0], np.cumsum(step)))
    remaining = sum(s.length() for s in part.commanded.segments) - travelled
    speed = np.hypot(*part.velocity.T)
    tangent = part.velocity / np.maximum(speed, 1e-12)[:, None]
    path_accel = np.einsum("ij,ij->i", part.acceleration, tangent)
    # Braking along the current direction: each axis may use its own limit.
    share = np.maximum(np.abs(tangent), 1e-12)
    a_path = np.min(np.asarray(limits.acceleration) / share, axis=1)
    j_path = np.min(np.asarray(limits.jerk) / share, axis=1)
    stop = braking_distance(speed, path_accel, a_path, j_path)
    # Chord sums under-measure the arc length by < 1e-6 mm here; dwells give equal samples.
    assert (stop <= remaining + 1e-6).all(), float((stop - remaining).max())


@pytest.mark.parametrize("tolerance", [0.001, 0.01, 0.1])
@pytest.mark.parametrize("program", ["random polyline", "chord circle", "pocket"])
def test_g64_p_stays_within_the_tolerance_of_the_programmed_path(program, tolerance):
    text = {"random polyline": random_polyline(5, f"G64 P{tolerance}"),
            "chord circle": chord_circle(f"G64 P{tolerance}", n=48),
            "pocket": (PARTS / "pocket.ngc").read_text().replace("G64 P0.005",
                                                                  f"G64 P{tolerance}")}[program]
    part = plan(text)
    deviation = contour_error(part.programmed, part.position)
    assert deviation.max() <= tolerance + 1e-9  # mm
    assert part.blend_deviation_mm <= tolerance + 1e-12
    # The blends use the tolerance: the largest deviation is a good share of it.
    assert deviation.max() >= 0.3 * min(tolerance, part.blend_deviation_mm)


def test_g61_stops_at_every_block_end():
    text = random_polyline(3, "G61", count=60)
    part = plan(text)
    speed = np.hypot(*part.velocity.T)
    j_iso = MachineLimits().isotropic[2]
    for move in parse_gcode(text)[:-1]:
        gap = np.hypot(*(part.position - np.asarray(move.segment.end)).T)
        k = int(np.argmin(gap))
        assert gap[k] <= 1e-6  # mm: the reference passes the block end ...
        assert speed[k] <= j_iso * TS**2  # mm/s: ... at rest (less than one jerk step)


def test_chord_circle_acceptance_speed():
    blended = plan(chord_circle("G64 P0.01"))
    exact = plan(chord_circle("G61"))
    circle = blended.line > 4  # the feed moves (line 4 is the first chord)
    speed = np.hypot(*blended.velocity[circle].T)
    assert speed.max() >= 0.95 * 3000.0 / 60.0
    assert exact.n_samples >= 8 * blended.n_samples


def _closed_loop_contour_error(part):
    from cnc_axis_control.closed_loop import simulate  # noqa: PLC0415
    from cnc_axis_control.laws.p import ProportionalLaw  # noqa: PLC0415
    from cnc_axis_control.model import AxisModel  # noqa: PLC0415
    from cnc_common.table_a2 import TABLE_A2  # noqa: PLC0415
    from cnc_sim_plant.discrete import DiscreteAxis  # noqa: PLC0415
    from cnc_sim_plant.machine import Machine, MeasurementChain  # noqa: PLC0415

    chain = MeasurementChain(saturation=1000.0, quantization=0.0)
    machine = Machine({a: DiscreteAxis(v["b"], v["a"], 3) for a, v in TABLE_A2.items()},
                      chains=dict.fromkeys(TABLE_A2, chain), ts=TS)
    # Matched P gains: Kp Kv = 100/s on both axes (as in test/test_graph_contouring.py).
    laws = {a: ProportionalLaw(100.0 / AxisModel.from_lists(v["b"], v["a"], 3, TS).velocity_gain)
            for a, v in TABLE_A2.items()}
    run = simulate(laws, machine, np.stack([part.position, part.velocity, part.acceleration]))
    return contour_error(part.commanded.segments, run.measured)


def test_chord_circle_contour_error_matches_the_exact_circle():
    chords = plan(chord_circle("G64 P0.01"))
    exact = plan("G21 G90 G64 P0.01\nG0 X10 Y0\nG3 I-10 F3000\nM2\n")
    e_chords = _closed_loop_contour_error(chords)
    e_exact = _closed_loop_contour_error(exact)
    assert e_chords.max() == pytest.approx(e_exact.max(), rel=0.10)
    rms = [math.sqrt(float(np.mean(e**2))) for e in (e_chords, e_exact)]
    assert rms[0] == pytest.approx(rms[1], rel=0.10)
    assert abs(chords.n_samples - exact.n_samples) <= 0.05 * exact.n_samples


# --------------------------------------------------------------------------------------------
# The 1-D profile against closed forms, and the look-ahead window
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(5))
def test_profile_reaches_its_end_and_respects_its_limits(seed):
    rng = np.random.default_rng(seed)
    a_max, j_max = rng.uniform(200, 2000), rng.uniform(5e3, 1e5)
    v1 = rng.uniform(0, 30)
    length = rng.uniform(0.01, 20)
    v0 = min(rng.uniform(0, 60), reachable_speed(v1, length, a_max, j_max))
    v1 = min(v1, reachable_speed(v0, length, a_max, j_max))
    v_max = max(v0, v1) + rng.uniform(0, 50)
    vp = peak_speed(v0, v1, length, v_max=v_max, a_max=a_max, j_max=j_max)
    curve = SCurve(length, v0, vp, v1, a_max, j_max)
    t = np.linspace(0.0, curve.duration, 100001)
    dt = t[1]
    s, v, a = curve.evaluate(t)
    assert s[-1] == pytest.approx(length, abs=1e-9)
    assert (v[0], v[-1]) == pytest.approx((v0, v1), abs=1e-9)
    assert (v >= -1e-9).all()
    assert (v <= vp + 1e-9).all()
    assert np.abs(a).max() <= a_max * (1 + 1e-9)
    assert np.abs(np.diff(a) / dt).max() <= j_max * (1 + 1e-6)
    np.testing.assert_allclose(np.diff(s) / dt, 0.5 * (v[1:] + v[:-1]), atol=1e-6)


def test_ramp_distance_matches_numerical_integration_and_inverse():
    a_max, j_max = 1000.0, 5e4
    for v_a, v_b in [(0.0, 5.0), (0.0, 50.0), (10.0, 80.0), (40.0, 3.0)]:
        curve = SCurve(1e6, v_a, max(v_a, v_b), v_b, a_max, j_max)  # one ramp, then cruise
        ramp = curve.t_up if v_b > v_a else curve.t_down
        t = np.linspace(0.0, ramp, 200001)
        offset = 0.0 if v_b > v_a else curve.t_up + curve.t_cruise
        _, v, _ = curve.evaluate(t + offset)
        assert np.trapezoid(v, t) == pytest.approx(ramp_distance(v_a, v_b, a_max, j_max),
                                                    rel=1e-8)
        far = max(v_a, v_b)
        near = min(v_a, v_b)
        assert reachable_speed(near, ramp_distance(near, far, a_max, j_max), a_max,
                               j_max) == pytest.approx(far, rel=1e-9)


def test_window_bounds_the_spans_held():
    planner = FeedPlanner(MachineLimits(), ts=TS, window=8)
    blocks = parse_gcode(random_polyline(9, "G64 P0.01", count=200))
    held = [planned.span.length for planned in planner.plan(blend_moves(blocks))]
    assert len(held) > 8
    assert sum(held) == pytest.approx(sum(p.segment.length() for p in blend_moves(blocks)))


def test_parts_load():
    for path in sorted(PARTS.glob("*.ngc")):
        assert any(isinstance(b, Move) for b in load_gcode(path)), path


def test_blend_geometry_from_the_blender_matches_the_arc():
    from cnc_interpolator.pieces import piece_geometry  # noqa: PLC0415

    blends = [p for p in blend_moves(parse_gcode(random_polyline(4, "G64 P0.02")))
              if p.geometry is not None]
    assert len(blends) > 50
    for piece in blends:
        computed = piece_geometry(piece.segment)
        for name in ("length", "radius"):
            assert getattr(piece.geometry, name) == pytest.approx(getattr(computed, name),
                                                                  rel=1e-9, abs=1e-12)
        for name in ("t_start", "k_start", "t_end", "k_end"):
            np.testing.assert_allclose(getattr(piece.geometry, name), getattr(computed, name),
                                       rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("name", ["part freeform", "part pocket", "random polyline G64",
                                  "mixed arcs, dwell, rapids"])
@pytest.mark.parametrize("limits", [MachineLimits(), ASYMMETRIC], ids=["iso", "asymmetric"])
def test_one_window_plan_equals_a_straightforward_recomputation(name, limits):
    # With the whole program in one window the planner runs one backward and one forward
    # pass; recomputed here without its shortcuts (every ramp solved), the junction speeds
    # are the same to the bit, and the peaks those of the scalar bisection.
    from cnc_interpolator.planner import _exit_speed  # noqa: PLC0415

    pieces = list(blend_moves(parse_gcode(PROGRAMS[name])))
    planned = list(FeedPlanner(limits, ts=TS, window=100_000).plan(pieces))
    spans = [p.span for p in planned]
    entry = [0.0] * (len(spans) + 1)
    for i in range(len(spans) - 1, -1, -1):
        s = spans[i]
        limit = min(s.entry_limit, s.speed, spans[i - 1].speed if i else s.speed)
        entry[i] = min(limit, max(reachable_speed(0.0, s.length, s.accel, s.jerk),
                                  reachable_speed(entry[i + 1], s.length, s.accel, s.jerk)))
    speeds = [0.0]
    for i, s in enumerate(spans):
        speeds.append(_exit_speed(speeds[i], min(entry[i + 1], s.speed), s))
    assert [p.curve.v0 for p in planned] == speeds[:-1]
    assert [p.curve.v1 for p in planned] == speeds[1:]
    for p in planned:
        c = p.curve
        assert c.vp == pytest.approx(peak_speed(c.v0, c.v1, c.length, v_max=p.span.speed,
                                                a_max=c.a_max, j_max=c.j_max), rel=1e-9)
