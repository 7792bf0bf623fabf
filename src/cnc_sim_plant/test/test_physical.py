"""The physical drive model against the identified Table A.2 models (friction off).

The outside reference is scipy: ``scipy.signal.freqz`` and ``scipy.signal.lfilter`` of the
Table A.2 coefficients. The physical model is checked two ways: its exact sampled
linearization (tight frequency-response check) and the simulated PhysicalAxis itself
(multisine identification and step responses), which must equal the linearization.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.signal import freqz, lfilter

from cnc_sim_plant.dynamics import AxisDynamics
from cnc_sim_plant.errors import PhysicalParameterError, PlantError
from cnc_sim_plant.friction import FrictionParams
from cnc_sim_plant.physical import PhysicalAxis
from cnc_sim_plant.physical_fit import (
    REFINED,
    TABLE_A2,
    analytic_prototype,
    default_axis_params,
    fit_error,
    fit_physical_to_model,
    table_frequency_response,
)
from cnc_sim_plant.physical_linear import frequency_response, linear_discrete_model
from cnc_sim_plant.physical_params import PhysicalAxisParams
from cnc_sim_plant.physical_ros import (
    axis_from_ros_parameters,
    params_from_ros_parameters,
    params_to_ros_parameters,
)

TS = 1e-3  # s
AXES = ("x", "y")
MAG_TOL = 0.5  # percent
PHASE_TOL = 0.5  # degrees
F_MIN, F_MAX = 0.5, 100.0  # Hz; the integrator makes the response infinite at DC
CONFIG = Path(__file__).resolve().parents[3] / "config" / "physical_axes.yaml"


@pytest.fixture(scope="module", params=AXES)
def axis(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture(scope="module")
def fitted(axis: str) -> PhysicalAxisParams:
    t = TABLE_A2[axis]
    return fit_physical_to_model(t.b, t.a, t.delay, t.sample_time)


def table_response(axis: str, f: np.ndarray) -> np.ndarray:
    t = TABLE_A2[axis]
    _, h = freqz(np.r_[np.zeros(t.delay), t.b], t.a, worN=f, fs=1.0 / t.sample_time)
    return np.asarray(h)


def simulate(params: PhysicalAxisParams, u: np.ndarray, **kwargs: object) -> np.ndarray:
    """y[k] = position at sample k, before u[k] is applied (lfilter convention for d >= 1)."""
    model = PhysicalAxis(params, **kwargs)  # type: ignore[arg-type]
    y = np.empty_like(u)
    for k, uk in enumerate(u):
        y[k] = model.position
        model.advance(float(uk))
    return y


def errors(ratio: np.ndarray) -> tuple[float, float]:
    return (
        100.0 * float(np.max(np.abs(np.abs(ratio) - 1.0))),
        float(np.max(np.abs(np.angle(ratio, deg=True)))),
    )


# -- the fit ---------------------------------------------------------------------------------


def test_analytic_prototype_maps_table_poles_to_continuous_time(axis: str) -> None:
    t = TABLE_A2[axis]
    proto = analytic_prototype(t.b, t.a, t.delay, t.sample_time)
    # Map back: the continuous poles sampled with z = exp(s Ts) must be the roots of A1.
    wn, zeta = proto.natural_frequency, proto.damping_ratio
    s = -zeta * wn + 1j * wn * math.sqrt(1.0 - zeta * zeta)
    a1 = np.polydiv(t.a, [1.0, -1.0])[0]
    z = np.exp(s * TS)
    assert abs(np.polyval(a1, z)) < 1e-12
    # Kv = B(1) / (A1(1) Ts): 25.5 mm/s/V (X), 23.4 mm/s/V (Y).
    assert proto.velocity_gain == pytest.approx(sum(t.b) / (sum(a1) * TS), rel=1e-12)
    assert proto.velocity_gain == pytest.approx({"x": 25.497, "y": 23.378}[axis], abs=1e-3)
    assert 1.0e-3 < proto.delay < 2.0e-3


def test_linearization_matches_table_up_to_100_hz(axis: str, fitted: PhysicalAxisParams) -> None:
    f = np.linspace(F_MIN, F_MAX, 2000)
    ratio = frequency_response(fitted, TS, f) / table_response(axis, f)
    mag, phase = errors(ratio)
    print(f"\n{axis}: linearization vs Table A.2, 0.5..100 Hz: {mag:.3f} %, {phase:.4f} deg")
    assert mag < MAG_TOL
    assert phase < PHASE_TOL
    # The fit's own report agrees with this independent computation.
    report = fit_error(fitted, TABLE_A2[axis], f_min=F_MIN, f_max=F_MAX, n_points=2000)
    assert report.magnitude_percent == pytest.approx(mag, rel=1e-9)
    assert report.phase_degrees == pytest.approx(phase, rel=1e-9)


def test_velocity_response_matches_down_to_low_frequency(
    axis: str, fitted: PhysicalAxisParams
) -> None:
    # (1 - q^-1) y / u = q^-d B / A1 is finite at DC; compare it from 0.01 Hz.
    f = np.geomspace(0.01, F_MAX, 400)
    z = np.exp(2j * np.pi * f * TS)
    t = TABLE_A2[axis]
    a1 = np.polydiv(t.a, [1.0, -1.0])[0]
    _, table_vel = freqz(np.r_[np.zeros(t.delay), t.b], a1, worN=f, fs=1.0 / TS)
    phys_vel = (1.0 - 1.0 / z) * frequency_response(fitted, TS, f)
    mag, phase = errors(phys_vel / table_vel)
    assert mag < MAG_TOL
    assert phase < PHASE_TOL
    # The DC velocity gain is exact by construction: Kv = g p / (2 pi).
    assert fitted.table_velocity_gain == pytest.approx(sum(t.b) / (sum(a1) * TS), rel=1e-12)


def test_linear_discrete_model_polynomials_equal_the_frequency_response(
    fitted: PhysicalAxisParams,
) -> None:
    b, a = linear_discrete_model(fitted, TS)
    assert a[0] == pytest.approx(1.0)
    assert np.sum(a) == pytest.approx(0.0, abs=1e-12)  # the integrator
    f = np.linspace(0.5, 400.0, 300)
    _, h = freqz(b, a, worN=f, fs=1.0 / TS)
    np.testing.assert_allclose(h, frequency_response(fitted, TS, f), rtol=1e-9)


def test_table_frequency_response_helper_is_freqz(axis: str) -> None:
    t = TABLE_A2[axis]
    f = np.linspace(0.5, 100.0, 50)
    np.testing.assert_allclose(
        table_frequency_response(t.b, t.a, t.delay, TS, f), table_response(axis, f), rtol=1e-14
    )


# -- the simulation equals the linearization ---------------------------------------------------


@pytest.mark.parametrize("fast_path", [True, False])
def test_simulation_equals_linearization_on_random_input(
    fitted: PhysicalAxisParams, fast_path: bool
) -> None:
    u = np.random.default_rng(3).uniform(-1.0, 1.0, 3000)  # V
    b, a = linear_discrete_model(fitted, TS)
    expected = lfilter(b, a, u)
    got = simulate(fitted, u, fast_path=fast_path)
    # Positions reach ~1 mm; 1e-9 mm = 1 pm (rounding of the exact discretization).
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-9)


def test_simulated_multisine_response_matches_table(axis: str, fitted: PhysicalAxisParams) -> None:
    # Periodic multisine, period N samples (0.5 Hz resolution), zero mean, Schroeder phases.
    n = 2000
    bins = np.unique(np.r_[1, 2, 4, 10, 20, 40, 60, 100, 140, np.arange(20, 201, 20)])
    freqs = bins / (n * TS)  # 0.5 .. 100 Hz
    k = np.arange(n)
    phases = -np.pi * np.arange(len(bins)) ** 2 / len(bins)
    period = sum(np.cos(2 * np.pi * kb * k / n + ph) for kb, ph in zip(bins, phases, strict=True))
    period *= 0.5 / np.max(np.abs(period))  # 0.5 V peak
    settle = 1  # periods; the slowest mode decays in ~0.1 s
    u = np.tile(period, settle + 2)
    y = simulate(fitted, u, fast_path=False)  # the internal steps of the real simulation
    ys, us = y[settle * n :], u[settle * n :]
    Y = np.fft.rfft(ys.reshape(2, n).mean(axis=0))
    U = np.fft.rfft(us[:n])
    measured = Y[bins] / U[bins]
    # The simulation is the linearization (to the simulation's rounding) ...
    np.testing.assert_allclose(measured, frequency_response(fitted, TS, freqs), rtol=1e-7)
    # ... and the table model within the tolerance.
    mag, phase = errors(measured / table_response(axis, freqs))
    print(f"\n{axis}: simulated multisine vs Table A.2: {mag:.3f} %, {phase:.4f} deg")
    assert mag < MAG_TOL
    assert phase < PHASE_TOL


@pytest.mark.parametrize("amplitude", [0.1, 1.0])  # V: 2.5 and 25 mm/s velocity steps
def test_step_response_matches_table_in_micrometres(
    axis: str, fitted: PhysicalAxisParams, amplitude: float
) -> None:
    t = TABLE_A2[axis]
    u = np.full(500, amplitude)
    table = lfilter(np.r_[np.zeros(t.delay), t.b], t.a, u)
    got = simulate(fitted, u)
    worst_um = 1e3 * float(np.max(np.abs(got - table)))
    print(f"\n{axis}: {amplitude} V step, physical vs Table A.2: max {worst_um:.3f} um")
    # 0.3 um per V (X), 0.2 um per V (Y): the first samples (the physical delay of 1.55 ms
    # lets motion start one sample earlier than q^-3) and a constant offset after 20 ms.
    assert worst_um < 0.5 * amplitude


# -- the config file and the ROS parameters ------------------------------------------------------


def load_config() -> dict[str, object]:
    with CONFIG.open() as stream:
        data = yaml.safe_load(stream)
    params = data["plant"]["ros__parameters"]
    assert isinstance(params, dict)
    return params


def test_config_holds_the_default_fit(axis: str) -> None:
    params = load_config()
    assert all(isinstance(v, float) for v in params.values())
    from_file = params_from_ros_parameters(params, axis)
    expected = default_axis_params(axis)
    for field in dataclasses.fields(PhysicalAxisParams):
        got, want = getattr(from_file, field.name), getattr(expected, field.name)
        if field.name == "friction":
            assert dataclasses.astuple(got) == pytest.approx(dataclasses.astuple(want), rel=1e-12)
        elif field.name not in REFINED:
            assert got == pytest.approx(want, rel=1e-8), field.name
    # The refined fields are pinned by what the fit determines, the sampled response (REFINED).
    f = np.linspace(0.5, 100.0, 400)
    ratio = frequency_response(from_file, TS, f) / frequency_response(expected, TS, f)
    assert np.abs(ratio - 1.0).max() < 1e-8
    report = fit_error(from_file, TABLE_A2[axis])
    assert report.magnitude_percent < MAG_TOL
    assert report.phase_degrees < PHASE_TOL


def test_config_lines_carry_a_unit_comment() -> None:
    lines = [ln for ln in CONFIG.read_text().splitlines() if "physical." in ln and ":" in ln]
    assert len(lines) == 2 * 15
    assert all("  # " in ln for ln in lines)


def test_ros_parameters_round_trip(axis: str) -> None:
    params = default_axis_params(axis)
    flat = params_to_ros_parameters(params, axis, internal_step=20e-6)
    assert params_from_ros_parameters(flat, axis) == params
    model = axis_from_ros_parameters(flat, axis)
    assert model.internal_step == 20e-6
    no_friction = dataclasses.replace(params, friction=None)
    flat = params_to_ros_parameters(no_friction, axis)
    assert params_from_ros_parameters(flat, axis).friction is None
    flat[f"physical.{axis}.lead"] = "5"  # type: ignore[assignment]
    with pytest.raises(PhysicalParameterError, match=rf"physical\.{axis}\.lead.*'5'"):
        params_from_ros_parameters(flat, axis)


# -- protocol and validation ----------------------------------------------------------------------


def test_implements_axis_dynamics_and_resets_to_rest(fitted: PhysicalAxisParams) -> None:
    model = PhysicalAxis(dataclasses.replace(fitted, friction=FrictionParams(0.065, 0.085, 0.6)))
    assert isinstance(model, AxisDynamics)
    for _ in range(50):
        model.advance(1.0)
    assert model.position > 0.5e-3
    model.reset(12.5)
    assert model.position == 12.5
    assert model.velocity == 0.0
    assert model.motor_torque == 0.0
    assert model.stuck
    model.advance(0.0)
    assert model.position == 12.5  # rest is an equilibrium
    with pytest.raises(PlantError, match="command u must be a finite number of V, got nan"):
        model.advance(float("nan"))


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("inertia", 0.0, r"inertia J must be > 0 kg m\^2, got 0\.0"),
        ("lead", -5.0, r"lead p must be > 0 mm/rev, got -5\.0"),
        ("damping", -1e-4, r"damping b must be >= 0 N m s/rad, got -0\.0001"),
        ("setpoint_weight", 1.5, r"setpoint weight beta must be in \[0, 1\], got 1\.5"),
        ("delay", -1e-3, r"delay tau must be >= 0 s, got -0\.001"),
        ("torque_lag", 0.0, r"torque lag Tc must be > 0 s, got 0\.0"),
        ("integral_time", float("nan"), r"integral time Tvi must be > 0 s, got nan"),
        ("torque_limit", 0.05, r"static friction Fs .* must be < torque limit 0\.05 N m"),
    ],
)
def test_invalid_parameters_name_quantity_value_and_limit(
    fitted: PhysicalAxisParams, field: str, value: float, message: str
) -> None:
    base = dataclasses.replace(fitted, friction=FrictionParams(0.065, 0.085, 0.6))
    with pytest.raises(PhysicalParameterError, match=message) as info:
        dataclasses.replace(base, **{field: value})  # type: ignore[arg-type]
    assert isinstance(info.value, ValueError)


def test_invalid_friction_and_timing_are_rejected(fitted: PhysicalAxisParams) -> None:
    with pytest.raises(PhysicalParameterError, match=r"Fs must be >= coulomb friction Fc"):
        FrictionParams(coulomb=0.1, static=0.05, stribeck_velocity=0.6)
    with pytest.raises(PhysicalParameterError, match=r"Stribeck velocity vs .* got 0\.0"):
        FrictionParams(coulomb=0.05, static=0.06, stribeck_velocity=0.0)
    with pytest.raises(PhysicalParameterError, match=r"internal step h .* in \(0, 5e-05\] s"):
        PhysicalAxis(fitted, internal_step=60e-6)
    with pytest.raises(PhysicalParameterError, match=r"integer divisor of the sample time"):
        PhysicalAxis(fitted, internal_step=30e-6)


def test_fit_rejects_a_model_without_integrator() -> None:
    with pytest.raises(PlantError, match=r"A\(1\) of the table model must be 0"):
        fit_physical_to_model([0.01, 0.005], [1.0, -0.8, 0.2], 3, TS)


def test_fit_is_insensitive_to_the_unidentifiable_integral_time(axis: str) -> None:
    # Every integral time fits equally well (the setpoint weight cancels the PI doublet);
    # the table cannot pin it, so it is fixed (10 ms by default).
    t = TABLE_A2[axis]
    for tvi in (3e-3, 30e-3):
        params = fit_physical_to_model(t.b, t.a, t.delay, TS, integral_time=tvi)
        report = fit_error(params, t)
        assert report.magnitude_percent < 0.2
        assert report.phase_degrees < 0.1


def test_fit_accounts_for_viscous_friction(axis: str) -> None:
    t = TABLE_A2[axis]
    friction = FrictionParams(coulomb=0.065, static=0.085, stribeck_velocity=0.6, viscous=2e-3)
    params = fit_physical_to_model(t.b, t.a, t.delay, TS, friction=friction)
    assert params.friction == friction
    assert params.total_damping == pytest.approx(params.damping + 2e-3)
    report = fit_error(params, t)
    assert report.magnitude_percent < MAG_TOL
    assert report.phase_degrees < PHASE_TOL
