"""Friction of the physical drive model: stick/slip, breakaway, quadrant glitches, speed.

The quadrant glitches are measured with a small self-contained closed loop: a P position
controller u = Kp (r - y_measured) on each axis with matched gains Kp Kv = 100 1/s (the
thesis's matched axial dynamics), a circle reference sampled at 1 ms, optional 1 um encoder
quantization. Run with ``-s`` to see the measured glitch heights and speeds.
"""

import dataclasses
import math
import time

import numpy as np
import pytest

from cnc_sim_plant.friction import FrictionParams, friction_torque, slip_friction
from cnc_sim_plant.physical import PhysicalAxis
from cnc_sim_plant.physical_breakaway import breakaway_command, measure_breakaway
from cnc_sim_plant.physical_fit import DEFAULT_FRICTION, default_axis_params
from cnc_sim_plant.physical_params import PhysicalAxisParams

TS = 1e-3  # s
LOOP_GAIN = 100.0  # 1/s, Kp Kv of both axes
CIRCLE_RADIUS = 10.0  # mm, the project's standard "10 mm circle"
START_DEG = 45.0  # start between two quadrants so that the start-up has settled


@pytest.fixture(scope="module")
def params() -> dict[str, PhysicalAxisParams]:
    return {axis: default_axis_params(axis) for axis in ("x", "y")}


# -- the friction map ------------------------------------------------------------------------


def test_friction_map_branches() -> None:
    fr = FrictionParams(coulomb=0.065, static=0.085, stribeck_velocity=0.6, viscous=1e-4)
    assert slip_friction(fr, 0.0) == 0.0
    assert slip_friction(fr, 1e-9) == pytest.approx(0.085, rel=1e-6)  # Fs at the start
    assert slip_friction(fr, -100.0) == pytest.approx(-0.065 - 1e-4 * 100.0)
    assert slip_friction(fr, 0.6) == pytest.approx(0.065 + 0.02 / math.e + 0.6e-4)
    assert friction_torque(fr, 0.0, 0.05) == 0.05  # stuck: balances the applied torque
    assert friction_torque(fr, 0.0, -0.2) == -0.085  # breakaway: at most Fs
    assert friction_torque(fr, 2.0, -0.2) == slip_friction(fr, 2.0)


# -- sticking is real ------------------------------------------------------------------------


def test_stuck_axis_holds_until_the_drive_integrates_past_breakaway(
    params: dict[str, PhysicalAxisParams],
) -> None:
    p = params["x"]
    u = 0.01  # V: the proportional path alone gives 0.028 N m < Fs = 0.085 N m
    assert u < breakaway_command(p)
    model = PhysicalAxis(p)
    samples = 0
    while model.stuck:
        assert model.position == 0.0  # exactly at rest while stuck
        model.advance(u)
        samples += 1
        assert samples < 200
    # Ki g u t must make up Fs - beta Kp g u: t = 17 ms, plus the delay and the torque lag.
    ki, g = p.integral_gain, p.velocity_gain
    t_expected = (
        (p.friction.static - p.setpoint_weight * p.velocity_kp * g * u) / (ki * g * u)  # type: ignore[union-attr]
        + p.delay
        + p.torque_lag
    )
    assert samples * TS == pytest.approx(t_expected, abs=2e-3)
    for _ in range(100):
        model.advance(u)
    assert model.velocity > 0.0


def test_measure_breakaway_reports_fs_in_command_units(
    params: dict[str, PhysicalAxisParams],
) -> None:
    p = params["x"]
    static = breakaway_command(p)
    per_volt = p.setpoint_weight * p.velocity_kp * p.velocity_gain
    assert static == pytest.approx(DEFAULT_FRICTION.static / per_volt)
    m = measure_breakaway(p, ramp_rate=1.0)
    print(
        f"\nX: breakaway command {static * 1e3:.1f} mV (proportional path); 1 V/s ramp "
        f"breaks away at {m.command * 1e3:.1f} mV after {m.time * 1e3:.0f} ms"
    )
    assert m.torque == pytest.approx(DEFAULT_FRICTION.static, rel=2e-3)  # one step
    assert 0.0 < m.command < static  # the PI's integral helps: breakaway below Fs / (Kp g)
    assert m.static_command == static
    assert breakaway_command(dataclasses.replace(p, friction=None)) == 0.0


def test_axis_stops_and_holds_at_a_velocity_reversal(
    params: dict[str, PhysicalAxisParams],
) -> None:
    # Sinusoidal reference under P control: the axis must really stop at each reversal.
    p = params["x"]
    kp = LOOP_GAIN / p.table_velocity_gain
    model = PhysicalAxis(p)
    stuck_run = longest = 0
    for k in range(3000):
        r = 1.0 * math.sin(2 * math.pi * 0.5 * k * TS)  # mm
        model.advance(kp * (r - model.position))
        stuck_run = stuck_run + 1 if model.velocity == 0.0 else 0
        longest = max(longest, stuck_run)
    assert longest >= 3  # ms of true standstill at a reversal


# -- internal consistency ----------------------------------------------------------------------


def circle(
    models: dict[str, PhysicalAxis],
    feed: float,
    *,
    radius: float = CIRCLE_RADIUS,
    quantization: float = 0.0,
    revolutions: float = 1.2,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Closed-loop circle; returns (angle rad, radial error mm, wall time s)."""
    omega = feed / 60.0 / radius  # rad/s
    n = int(revolutions * 2.0 * math.pi / omega / TS)
    theta0 = math.radians(START_DEG)
    mx, my = models["x"], models["y"]
    kx = LOOP_GAIN / mx.params.table_velocity_gain
    ky = LOOP_GAIN / my.params.table_velocity_gain
    mx.reset(radius * math.cos(theta0))
    my.reset(radius * math.sin(theta0))
    angle = theta0 + omega * TS * np.arange(1, n + 1)
    err = np.empty(n)
    start = time.perf_counter()
    for k in range(n):
        theta = theta0 + omega * k * TS
        x, y = mx.position, my.position
        if quantization:
            x = round(x / quantization) * quantization
            y = round(y / quantization) * quantization
        mx.advance(kx * (radius * math.cos(theta) - x))
        my.advance(ky * (radius * math.sin(theta) - y))
        err[k] = math.hypot(mx.position, my.position) - radius
    return angle, err, time.perf_counter() - start


def glitch_heights(angle: np.ndarray, err: np.ndarray) -> dict[int, float]:
    """Peak radial error just after each quadrant, above the steady error before it (um)."""
    deg = np.degrees(angle)
    out = {}
    for q in (90, 180, 270, 360):
        after = (deg >= q) & (deg < q + 25.0)
        if deg[-1] < q + 25.0:
            continue
        steady = (deg >= q - 35.0) & (deg < q - 10.0)
        out[q] = 1e3 * float(np.max(err[after]) - np.median(err[steady]))
    return out


def test_fast_path_equals_internal_steps_on_a_circle(
    params: dict[str, PhysicalAxisParams],
) -> None:
    runs = []
    for fast in (True, False):
        models = {a: PhysicalAxis(p, fast_path=fast) for a, p in params.items()}
        runs.append(circle(models, 4000.0, revolutions=0.6)[1])
    np.testing.assert_allclose(runs[0], runs[1], rtol=0.0, atol=1e-9)  # mm


def test_glitch_converges_with_the_internal_step(params: dict[str, PhysicalAxisParams]) -> None:
    heights = []
    for step in (50e-6, 25e-6, 10e-6):
        models = {a: PhysicalAxis(p, internal_step=step) for a, p in params.items()}
        heights.append(glitch_heights(*circle(models, 2000.0, revolutions=0.5)[:2])[180])
    assert abs(heights[1] - heights[2]) < 0.1  # um
    assert abs(heights[0] - heights[2]) < 0.2


def test_torque_limit_bounds_the_acceleration(params: dict[str, PhysicalAxisParams]) -> None:
    p = params["x"]
    results = []
    for fast in (True, False):
        model = PhysicalAxis(p, fast_path=fast)
        v = []
        for _ in range(40):
            model.advance(10.0)  # V: T_cmd = beta Kp g u = 28 N m >> 3.9 N m
            v.append(model.velocity)
        results.append(np.array(v))
        assert max(abs(model.motor_torque), 0.0) <= p.torque_limit + 1e-12
    np.testing.assert_allclose(results[0], results[1], rtol=0.0, atol=1e-9)
    accel = np.diff(results[0]) / TS  # mm/s^2
    limit = p.torque_limit / p.inertia * p.mm_per_rad
    assert np.max(accel) <= limit * 1.001
    assert np.max(accel) >= 0.9 * limit  # it really runs into the limit
    assert results[0][-1] == pytest.approx(10.0 * p.table_velocity_gain, rel=0.01)


# -- quadrant glitches ---------------------------------------------------------------------------


@pytest.mark.parametrize("radius", [CIRCLE_RADIUS])
@pytest.mark.parametrize("feed", [1000.0, 2000.0, 4000.0])  # mm/min
def test_quadrant_glitches_have_realistic_height(
    params: dict[str, PhysicalAxisParams], feed: float, radius: float
) -> None:
    models = {a: PhysicalAxis(p) for a, p in params.items()}
    angle, err, wall = circle(models, feed, radius=radius)
    heights = glitch_heights(angle, err)
    deg = np.degrees(angle)
    steady = 1e3 * float(np.median(err[(deg > 100) & (deg < 170)]))
    print(
        f"\nR = {radius} mm, F = {feed:.0f} mm/min: glitch after X reversal (180/360 deg) "
        f"{heights[180]:.2f}/{heights[360]:.2f} um, after Y reversal (90/270 deg) "
        f"{heights[90]:.2f}/{heights[270]:.2f} um; steady radial error {steady:.2f} um; "
        f"{2 * len(err) / wall:.0f} axis samples/s"
    )
    for h in heights.values():
        assert 2.0 <= h <= 20.0


def test_quadrant_glitch_with_encoder_quantization(params: dict[str, PhysicalAxisParams]) -> None:
    models = {a: PhysicalAxis(p) for a, p in params.items()}
    heights = glitch_heights(*circle(models, 1000.0, quantization=1e-3)[:2])
    print(f"\n1 um quantization, 1000 mm/min: glitches {heights} um")
    for h in heights.values():
        assert 2.0 <= h <= 20.0


def test_no_glitch_without_friction(params: dict[str, PhysicalAxisParams]) -> None:
    models = {a: PhysicalAxis(dataclasses.replace(p, friction=None)) for a, p in params.items()}
    heights = glitch_heights(*circle(models, 1000.0)[:2])
    assert max(abs(h) for h in heights.values()) < 0.05  # um


# -- speed -------------------------------------------------------------------------------------
