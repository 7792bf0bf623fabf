"""Acceptance (c): stiction compensation and ISMC on the physical drive model with friction.

Plant: ``cnc_sim_plant.physical.PhysicalAxis`` with the project defaults
(``physical_fit.default_axis_params``: Table A.2 fit, Coulomb 0.065 N m, breakaway 0.085 N m,
Stribeck 0.5 mm/s), a 1 um encoder and the +-10 V DAC. The laws use the Table A.2 models
and matched P gains (K = 100/s), and the stiction parameters are measured on the nominal
plant with the procedures (``measure_breakaway``, ``calibrate_u_max``) - never tuned on the
circles below. Errors are taken from the true table positions (the encoder's quantization
is a measurement artefact of up to 0.5 um per axis, not a contour error of the part).

Quadrant-glitch height: the largest deviation of the radial error from that of the
frictionless plant under matched P, within 80 ms after each reference velocity reversal of
a 10 mm circle. "Model gain" cases: the X drive is 20 % stronger or weaker than its model.

Cases that miss the target are strict xfails with the measured numbers in the reason.

The thesis's variants (the default ``tracking_error``) miss the model-gain cases; the
``torque_step`` variant, with its constants measured on the nominal plant by
``calibrate_torque_step``, meets every case (the ``torque_step`` tests below). There a wrong
friction estimate scales both its friction constants, u_static and u_max.
"""

from functools import cache

import numpy as np
import pytest
from law_harness import KP, MODELS, context, laws, physical_machine, radial_um, reversals, run
from scipy.signal import lfilter

from cnc_axis_control.laws.series import closed_loop
from cnc_axis_control.procedures import (
    SimulatedExperiment,
    TorqueStepCalibration,
    calibrate_torque_step,
    calibrate_u_max,
    measure_breakaway,
)
from cnc_interpolator.contour import contour_error
from cnc_interpolator.standard_parts import circle_program
from cnc_interpolator.trajectory import sample_program
from cnc_sim_plant.physical_breakaway import breakaway_command
from cnc_sim_plant.physical_fit import default_axis_params

FEEDS = (1000.0, 2000.0, 4000.0)
CENTRE, RADIUS = (10.0, 0.0), 10.0
WINDOW = 80  # samples after a reversal


@cache
def _stiction_params() -> dict[str, dict[str, float]]:
    """d_b and u_max measured on the nominal physical plant."""
    experiment = SimulatedExperiment(physical_machine, {a: context(a) for a in MODELS})
    breakaway = measure_breakaway(experiment, KP)
    u_max = calibrate_u_max(experiment, KP, MODELS, breakaway.d_b)
    return {a: {"stiction.d_b": breakaway.d_b[a], "stiction.u_max": u_max[a]} for a in MODELS}


@cache
def _true_run(name: str, feed: float, gain: float = 1.0, friction: bool = True,
              u_scale: float = 1.0) -> np.ndarray:
    """True positions (N, 2) of a 10 mm circle under law ``name``."""
    per_axis = None
    if name == "stiction":
        per_axis = {a: {**p, "stiction.u_max": p["stiction.u_max"] * u_scale}
                    for a, p in _stiction_params().items()}
    machine = physical_machine(gain={"x": gain}, friction=friction)
    run(laws(name, per_axis), machine, circle_program(RADIUS, feed))
    return np.array(machine.true)


def _glitch_um(name: str, feed: float, *, gain: float = 1.0, u_scale: float = 1.0) -> float:
    reference = radial_um(_true_run("p", feed, gain, False), CENTRE, RADIUS)
    points = _true_run(name, feed, gain, True, u_scale)
    deviation = radial_um(points, CENTRE, RADIUS) - reference
    traj = sample_program(circle_program(RADIUS, feed), dt=1e-3)
    return max(float(np.abs(deviation[k : k + WINDOW]).max()) for k in reversals(traj))


def _reduction(name: str, feed: float, *, gain: float = 1.0, u_scale: float = 1.0) -> float:
    base = _glitch_um("p", feed, gain=gain)
    return 1.0 - _glitch_um(name, feed, gain=gain, u_scale=u_scale) / base


def _max_contour_um(name: str, feed: float, gain: float = 1.0) -> float:
    points = _true_run(name, feed, gain)
    return float(contour_error(circle_program(RADIUS, feed).segments, points).max() * 1e3)


def _miss(reason: str) -> pytest.MarkDecorator:
    return pytest.mark.xfail(strict=True, reason=reason)


# ----------------------------------------------------------------------------- procedures


def test_breakaway_displacement_is_the_encoder_resolution() -> None:
    # The friction model has no presliding, so d_b is the creep (0) plus 1 BLU.
    for axis, params in _stiction_params().items():
        assert params["stiction.d_b"] == pytest.approx(0.001, rel=1e-6), axis


def test_calibrated_pulse_is_near_the_static_breakaway_command() -> None:
    # Outside reference: Fs / (beta Kp g) of the drive (physical_breakaway.breakaway_command),
    # 30 mV (X) and 26 mV (Y); the experiment only sees positions.
    for axis, params in _stiction_params().items():
        static = breakaway_command(default_axis_params(axis))
        assert params["stiction.u_max"] == pytest.approx(static, rel=0.25), axis


def test_closed_loop_model_predicts_the_frictionless_plant() -> None:
    # The excess error of calibrate_u_max is measured against this prediction.
    traj = sample_program(circle_program(RADIUS, 2000.0), dt=1e-3)
    true = _true_run("p", 2000.0, 1.0, False)
    for i, axis in enumerate(MODELS):
        num, den = closed_loop(MODELS[axis], KP[axis])
        predicted = lfilter(num, den, traj.position[:, i])
        assert np.abs(predicted - true[:, i]).max() < 1e-3  # mm: within 1 um


# ----------------------------------------------------------------------------- stiction


@pytest.mark.parametrize("feed", FEEDS)
def test_stiction_lowers_the_quadrant_glitch(feed: float) -> None:
    assert _reduction("stiction", feed) >= 0.70


@pytest.mark.parametrize("u_scale", [0.8, 1.2])
@pytest.mark.parametrize("feed", FEEDS)
def test_stiction_with_a_wrong_friction_estimate(feed: float, u_scale: float) -> None:
    assert _reduction("stiction", feed, u_scale=u_scale) >= 0.65


@pytest.mark.parametrize(("feed", "gain"), [
    pytest.param(1000.0, 1.2, marks=_miss(
        "measured 52 %: the stronger drive breaks away 7 ms into the pulse, which is dropped "
        "at d_b while the drive's integrator holds 2/3 of the 2 Fc the reversal needs, so the "
        "axis sticks again (timing the pulse for the true 8.3 ms lag gives 41 %)")),
    (2000.0, 1.2), (4000.0, 1.2), (1000.0, 0.8), (2000.0, 0.8),
    pytest.param(4000.0, 0.8, marks=_miss(
        "measured 55 %: against the model's 10 ms lag the weaker drive (12.5 ms) shows a "
        "negative excess error at breakaway, so the pulse is dropped at once and the axis "
        "sticks again")),
])
def test_stiction_with_a_wrong_model_gain(feed: float, gain: float) -> None:
    assert _reduction("stiction", feed, gain=gain) >= 0.65


# ----------------------------------------------------------------------------- torque_step


@cache
def _torque_step_calibration() -> tuple[dict[str, float], TorqueStepCalibration]:
    """d_b and the torque_step constants measured on the nominal physical plant."""
    experiment = SimulatedExperiment(physical_machine, {a: context(a) for a in MODELS})
    d_b = measure_breakaway(experiment, KP).d_b
    return d_b, calibrate_torque_step(experiment, KP, MODELS, d_b)


@cache
def _torque_step_run(feed: float, gain: float, u_scale: float) -> np.ndarray:
    """True positions (N, 2) of a 10 mm circle under stiction with variant torque_step."""
    d_b, calibration = _torque_step_calibration()
    per_axis = {}
    for a in MODELS:
        params: dict[str, object] = {**calibration.params(a), "stiction.d_b": d_b[a]}
        for name in ("stiction.u_static", "stiction.u_max"):
            params[name] = float(calibration.params(a)[name]) * u_scale
        per_axis[a] = params
    machine = physical_machine(gain={"x": gain})
    run(laws("stiction", per_axis), machine, circle_program(RADIUS, feed))
    return np.array(machine.true)


def _torque_step_reduction(feed: float, *, gain: float = 1.0, u_scale: float = 1.0) -> float:
    reference = radial_um(_true_run("p", feed, gain, False), CENTRE, RADIUS)
    deviation = radial_um(_torque_step_run(feed, gain, u_scale), CENTRE, RADIUS) - reference
    traj = sample_program(circle_program(RADIUS, feed), dt=1e-3)
    glitch = max(float(np.abs(deviation[k : k + WINDOW]).max()) for k in reversals(traj))
    return 1.0 - glitch / _glitch_um("p", feed, gain=gain)


def test_torque_step_calibration_finds_the_drives_constants() -> None:
    # Outside references (cnc_sim_plant.physical_fit.default_axis_params): the integral time
    # beta Tvi of the velocity PI, 8.4 ms (X) and 8.8 ms (Y), and the Coulomb torque step
    # 2 Fc / (beta Kp g), 46 mV (X) and 39 mV (Y); the experiment only sees positions.
    _, calibration = _torque_step_calibration()
    for axis in MODELS:
        drive = default_axis_params(axis)
        friction = drive.friction
        assert friction is not None
        per_volt = drive.setpoint_weight * drive.velocity_kp * drive.velocity_gain
        beta_tvi = drive.setpoint_weight * drive.integral_time
        assert calibration.tau[axis] == pytest.approx(beta_tvi, rel=0.15), axis
        assert calibration.u_max[axis] == pytest.approx(2.0 * friction.coulomb / per_volt,
                                                        rel=0.10), axis


@pytest.mark.parametrize("feed", FEEDS)
def test_torque_step_lowers_the_quadrant_glitch(feed: float) -> None:
    assert _torque_step_reduction(feed) >= 0.70


@pytest.mark.parametrize("u_scale", [0.8, 1.2])
@pytest.mark.parametrize("feed", FEEDS)
def test_torque_step_with_a_wrong_friction_estimate(feed: float, u_scale: float) -> None:
    assert _torque_step_reduction(feed, u_scale=u_scale) >= 0.65


@pytest.mark.parametrize("gain", [0.8, 1.2])
@pytest.mark.parametrize("feed", FEEDS)
def test_torque_step_with_a_wrong_model_gain(feed: float, gain: float) -> None:
    assert _torque_step_reduction(feed, gain=gain) >= 0.65


# ----------------------------------------------------------------------------- ismc


@pytest.mark.parametrize("feed", [
    1000.0,
    pytest.param(2000.0, marks=_miss("measured 33 % (3.8 -> 2.5 um): P's maximum is small "
                                     "there and ISMC's own glitch of about 2.5 um is left")),
    4000.0,
])
def test_ismc_lowers_the_max_contour_error(feed: float) -> None:
    assert _max_contour_um("ismc", feed) <= 0.40 * _max_contour_um("p", feed)


@pytest.mark.parametrize("gain", [0.8, 1.2])
@pytest.mark.parametrize("feed", FEEDS)
def test_ismc_with_a_wrong_model_gain(feed: float, gain: float) -> None:
    assert _max_contour_um("ismc", feed, gain) <= 0.30 * _max_contour_um("p", feed, gain)
