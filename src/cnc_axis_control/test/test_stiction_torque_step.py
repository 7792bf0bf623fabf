"""The stiction law's torque_step variant: its online loop-gain estimate and its torque steps.

The acceptance figures on the physical drive are in ``test_acceptance_physical.py``.
"""

import numpy as np
import pytest
from law_harness import KP, MODELS, PREVIEW, TS, laws, linear_machine, run

from cnc_axis_control.laws.base import AxisSample, Handover
from cnc_axis_control.laws.series import error_coefficients
from cnc_axis_control.laws.stiction import LoopGainEstimate
from cnc_interpolator.standard_parts import circle_program

U_STATIC, U_MAX, TAU, D_B = 0.03, 0.05, 0.008, 0.001
TORQUE_STEP = {"stiction.variant": "torque_step", "stiction.u_static": U_STATIC,
               "stiction.u_max": U_MAX, "stiction.tau": TAU, "stiction.d_b": D_B}


def _model_eps(axis: str) -> tuple[float, float]:
    eps = error_coefficients(MODELS[axis], KP[axis], 2)
    return float(eps[1]), float(eps[2])


@pytest.mark.parametrize("theta", [0.8, 1.0, 1.25])
def test_gain_estimate_recovers_theta_of_the_second_order_loop(theta: float) -> None:
    # Error of eq. (6) with a known theta on a circle's sinusoidal velocity (2000 mm/min).
    eps1, eps2 = _model_eps("x")
    lag = eps1 + eps2 / eps1
    estimate = LoopGainEstimate((eps1, eps2), TS)
    omega, speed = 3.33, 33.3
    for k in range(3000):
        velocity = speed * np.sin(omega * k * TS)
        acceleration = speed * omega * np.cos(omega * k * TS)
        error = theta * eps1 * (velocity + lag * acceleration) - (theta * eps1) ** 2 * acceleration
        estimate.update(error, velocity, acceleration)
    assert estimate.theta == pytest.approx(theta, abs=1e-6)
    assert estimate.coefficients()[0] == pytest.approx(theta * eps1, rel=1e-6)


@pytest.mark.parametrize("gain", [0.8, 1.0, 1.2])
@pytest.mark.parametrize("feed", [1000.0, 4000.0])
def test_gain_estimate_finds_the_drive_gain_of_the_linear_plant(feed: float, gain: float
                                                                ) -> None:
    # Outside reference: the plant's gain; the estimate sees only r, r', r'' and y and should
    # be theta = 1 / gain at every reversal. Its bias, at most 1.3 % (Y's first reversal at
    # 4000 mm/min), comes from the acceleration step of Y's start at full feed and the
    # third-order terms that (6) leaves out.
    result, traj = run(laws("p"), linear_machine({"x": gain, "y": gain}),
                       circle_program(10.0, feed))
    for i, axis in enumerate(MODELS):
        estimate = LoopGainEstimate(_model_eps(axis), TS)
        errors = traj.position[:, i] - result.measured[:, i]
        velocity, acceleration = traj.velocity[:, i], traj.acceleration[:, i]
        reversals = np.nonzero(np.sign(velocity[1:]) * np.sign(velocity[:-1]) < 0)[0]
        at_reversals = []
        for k, (e, v, a) in enumerate(zip(errors, velocity, acceleration, strict=True)):
            if k in reversals:
                at_reversals.append(estimate.theta)
            estimate.update(float(e), float(v), float(a))
        assert at_reversals
        np.testing.assert_allclose(at_reversals, 1.0 / gain, rtol=0.015, err_msg=axis)


def _reference(start: float, samples: int = 120) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constant -100 mm/s^2 from ``start`` mm/s (3: through a reversal; 0: from rest)."""
    n = samples + PREVIEW + 1
    acceleration = np.full(n, -100.0)
    velocity = start + acceleration * np.arange(n) * TS
    if start == 0.0:
        acceleration[:10], velocity[:10] = 0.0, 0.0
        velocity[10:] -= velocity[10]
    position = np.concatenate(([0.0], np.cumsum(0.5 * (velocity[1:] + velocity[:-1])) * TS))
    return position, velocity, acceleration


def _pulse(*, stuck: bool = False, start: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """Run the law over :func:`_reference`; return u_c(k) (V) and the measured positions (mm).

    The axis follows the frictionless P loop exactly (y = r - e^ of the model, so the loop-gain
    estimate stays at 1), or, with ``stuck``, holds still from the reference reversal on.
    """
    law = laws("stiction", **TORQUE_STEP, **{"handover.blend_time": 0.0})["x"]
    if start:
        law.handover(Handover())  # taken as moving already: no start pulse, only the reversal's
    eps1, eps2 = _model_eps("x")
    position, velocity, acceleration = _reference(start)
    frictionless = position - eps1 * velocity - eps2 * acceleration
    reversal = int(np.argmax(velocity < 0.0))
    commands, measured = [], []
    for k in range(position.size - PREVIEW - 1):
        y = float(frictionless[min(k, reversal)] if stuck else frictionless[k])
        window = slice(k, k + PREVIEW + 1)
        sample = AxisSample(k, y, position[window], velocity[window], acceleration[window])
        commands.append(law.update(sample) - KP["x"] * sample.error)
        measured.append(y)
    return np.array(commands), np.array(measured)


@pytest.mark.parametrize(("start", "stage1", "stage2"), [
    (3.0, U_STATIC + 0.5 * U_MAX, U_MAX),   # reversal: Fc held in the old direction
    (0.0, U_STATIC, 0.5 * U_MAX),           # from standstill: nothing held
])
def test_torque_step_holds_the_drive_torque_of_each_stage(start: float, stage1: float,
                                                          stage2: float) -> None:
    # Eq. (5): u_c(k) + (Ts / tau) sum_{j<k} u_c(j) is the stage's torque step in command
    # volts, in the new direction (-1): until the axis has moved d_b the breakaway step (Fs
    # plus the Fc held in the old direction), then the Coulomb step (2 Fc, or Fc from rest).
    u_c, measured = _pulse(start=start)
    active = np.nonzero(u_c)[0]
    start = int(active[0])
    torque = -(u_c[active] + TS / TAU * (np.cumsum(u_c[active]) - u_c[active]))
    turning = measured[start:].max()
    moved = turning - measured[active] >= D_B
    sliding = np.maximum.accumulate(moved)
    np.testing.assert_allclose(torque[~sliding], stage1, rtol=1e-12)
    np.testing.assert_allclose(torque[sliding], stage2, rtol=1e-12)
    assert sliding.any()
    assert not sliding[0]
    assert abs(u_c[active[-1]]) < 0.01 * U_MAX  # decayed with tau when the pulse ends


def test_torque_step_holds_the_command_while_the_axis_sticks() -> None:
    # Once the frictionless loop has moved d_b and the axis has not, u_c stays constant, so the
    # drive's integrator raises the torque like the thesis's constant pulse.
    u_c, _ = _pulse(stuck=True)
    active = np.nonzero(u_c)[0]
    steps = np.diff(u_c[active])
    held = np.nonzero(np.abs(steps) < 1e-15)[0]
    assert held.size > 10
    np.testing.assert_allclose(steps[held[0] :], 0.0, atol=1e-15)  # held until the timeout
    assert np.all(steps[: held[0]] > 0.0)  # decaying (towards 0 from below) before


def test_torque_step_on_the_linear_plant_stays_bounded() -> None:
    # Without friction the pulses only disturb the P loop: the circle stays within a few um
    # of matched P's and the run ends at the end point.
    result, traj = run(laws("stiction", **TORQUE_STEP), linear_machine(),
                       circle_program(10.0, 2000.0))
    plain, _ = run(laws("p"), linear_machine(), circle_program(10.0, 2000.0))
    assert np.all(np.isfinite(result.command))
    assert np.abs(result.measured - plain.measured).max() < 0.01  # mm
    np.testing.assert_allclose(result.measured[-1], traj.position[-1], atol=1e-3)
