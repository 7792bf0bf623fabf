"""The one robustness check of every law: closed-loop poles at the model's delay d and at d + 1.

References from outside the check: the characteristic polynomial written out with numpy's
polynomial arithmetic, the damping ratio of z = exp(s Ts) from its analytic s-plane pole, and
each law's declared feedback against the law itself, run on a measured-position perturbation
and compared with ``scipy.signal.lfilter`` of the declared R/S.
"""

import dataclasses
import math

import numpy as np
import pytest
from law_harness import KP, LINEAR, MODELS, PREVIEW, TS, context, run
from scipy.signal import lfilter

from cnc_axis_control.gains import kp_stability_limit
from cnc_axis_control.laws.base import AxisSample
from cnc_axis_control.laws.robustness import (
    DAMPING_LIMIT,
    FAST_RADIUS,
    closed_loop_poles,
    damping_ratios,
    pole_margin,
)
from cnc_axis_control.model import AxisModel
from cnc_axis_control.registry import LAWS, build_law, switch_problem
from cnc_axis_control.settings import context_from_values, node_specs
from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY
from cnc_interpolator.standard_parts import circle_program
from cnc_sim_plant.discrete import DiscreteAxis
from cnc_sim_plant.machine import Machine

NAMES = list(LAWS)
MODES = {"lockstep": False, "realtime": True}


def _sorted(z: np.ndarray) -> np.ndarray:
    return np.sort_complex(np.round(z, 10))


@pytest.mark.parametrize("axis", list(MODELS))
@pytest.mark.parametrize("extra", [0, 1])
def test_p_loop_poles_are_the_roots_of_a_plus_delayed_kp_b(axis: str, extra: int) -> None:
    model = MODELS[axis]
    feedback = LAWS["p"].feedback(context(axis))
    # z^n (A + Kp z^-(d+j) B), written out: numpy.polynomial in q^-1, ascending powers.
    delayed = np.concatenate([np.zeros(model.delay + extra), KP[axis] * np.asarray(model.b)])
    char = np.polynomial.polynomial.polyadd(model.a, delayed)
    expected = np.roots(char)
    got = closed_loop_poles(model, feedback, model.delay + extra)
    np.testing.assert_allclose(_sorted(got[np.abs(got) > 1e-12]),
                               _sorted(expected[np.abs(expected) > 1e-12]), atol=1e-9)


@pytest.mark.parametrize("zeta", [0.05, 0.3, 0.7])
def test_damping_ratio_of_a_sampled_second_order_pole(zeta: float) -> None:
    # s = -zeta w0 +- j w0 sqrt(1 - zeta^2) at w0 = 300 rad/s, sampled: z = exp(s Ts).
    w0 = 300.0
    s = complex(-zeta * w0, w0 * math.sqrt(1.0 - zeta**2))
    z = np.exp(np.array([s, s.conjugate()]) * TS)
    np.testing.assert_allclose(damping_ratios(z, TS), [zeta, zeta], atol=1e-12)
    assert damping_ratios(np.array([0.9, 0.0, 1.0]), TS).tolist() == [1.0, 1.0, 0.0]


def _law_response(name: str, axis: str, realtime: bool, y: np.ndarray,
                  **params: object) -> np.ndarray:
    """u(k) of law ``name`` at rest on r = 0 for the measured positions ``y`` (mm)."""
    law = build_law(name, context(axis, realtime=realtime, **params))
    zeros = np.zeros(PREVIEW + 1)
    return np.array([law.update(AxisSample(k, float(yk), zeros, zeros, zeros))
                     for k, yk in enumerate(y)])


@pytest.mark.parametrize("mode", list(MODES))
@pytest.mark.parametrize("axis", list(MODELS))
@pytest.mark.parametrize("name", NAMES)
def test_declared_feedback_is_what_the_law_does(name: str, axis: str, mode: str) -> None:
    # A seeded perturbation of the measurement, small enough for ISMC's boundary layer.
    y = np.zeros(300)
    y[1:] = 1e-6 * np.random.default_rng(3).standard_normal(299)  # mm
    u = _law_response(name, axis, MODES[mode], y)
    feedback = LAWS[name].feedback(context(axis, realtime=MODES[mode]))
    expected = lfilter(-np.asarray(feedback.r), np.asarray(feedback.s), y)
    np.testing.assert_allclose(u, expected, rtol=0.0, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("ki", [0.0, 1.0])
def test_ismc_feedback_at_the_ends_of_the_ki_range(ki: float) -> None:
    # ki = 0 has no integral (D_v = 1), ki = 1 the deadbeat disturbance estimate.
    y = np.zeros(200)
    y[1:] = 1e-6 * np.random.default_rng(5).standard_normal(199)  # mm
    u = _law_response("ismc", "y", False, y, **{"ismc.ki": ki})
    feedback = LAWS["ismc"].feedback(context("y", **{"ismc.ki": ki}))
    expected = lfilter(-np.asarray(feedback.r), np.asarray(feedback.s), y)
    np.testing.assert_allclose(u, expected, rtol=0.0, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("mode", list(MODES))
@pytest.mark.parametrize("name", NAMES)
def test_every_law_with_defaults_passes_in_both_modes(name: str, mode: str) -> None:
    for axis in MODELS:
        assert switch_problem(name, context(axis, realtime=MODES[mode])) is None


@pytest.mark.parametrize("axis", list(MODELS))
def test_lockstep_ismc_is_unstable_one_sample_late_and_the_realtime_design_is_damped(
        axis: str) -> None:
    model = MODELS[axis]
    lockstep = LAWS["ismc"].feedback(context(axis))
    realtime = LAWS["ismc"].feedback(context(axis, realtime=True))
    assert pole_margin(model, lockstep, model.delay).radius < 1.0
    assert pole_margin(model, lockstep, model.delay + 1).radius > 1.0  # 1.13 (X), 1.04 (Y)
    for delay in (model.delay, model.delay + 1):
        margin = pole_margin(model, realtime, delay)
        assert margin.radius < 1.0
        assert margin.damping >= DAMPING_LIMIT


def test_refusal_names_axis_law_delay_pole_and_limit() -> None:
    # ki = 0.5 on the real-time surface: a pole pair of damping ratio ~0.02 one sample late.
    problem = switch_problem("ismc", context("x", realtime=True, **{"ismc.realtime_ki": 0.5}))
    assert problem is not None
    assert problem.startswith(f"axis x: ismc in real time at delay {TABLE_A2_DELAY + 1} "
                              "(one sample late)")
    assert "radius" in problem
    assert "damping ratio" in problem
    assert f"zeta >= {DAMPING_LIMIT} for poles with |z| > {FAST_RADIUS}" in problem
    with pytest.raises(ValueError, match="one sample late"):
        build_law("ismc", context("x", realtime=True, **{"ismc.realtime_ki": 0.5}))


def test_a_stable_but_badly_damped_gain_passes_lockstep_and_is_refused_in_real_time() -> None:
    kp = 0.9 * kp_stability_limit(MODELS["x"])  # stable at d, but barely damped
    assert switch_problem("p", context("x", kp=kp)) is None
    problem = switch_problem("p", context("x", realtime=True, kp=kp))
    assert problem is not None
    assert problem.startswith(f"axis x: p in real time at delay {TABLE_A2_DELAY}")


def test_realtime_ismc_needs_an_integrating_model() -> None:
    stable = AxisModel.from_lists([0.01], [1.0, -0.9], TABLE_A2_DELAY, TS)
    ctx = dataclasses.replace(context("x", realtime=True), model=stable)
    problem = switch_problem("ismc", ctx)
    assert problem is not None
    assert "needs an integrating axis model" in problem


def test_realtime_ismc_keeps_the_past_reference_its_longer_surface_needs() -> None:
    # With d = 1 the real-time surface C = A1 (1 - lambda q^-1) (degree 3) needs r(k-1) and
    # r(k-2) besides the preview; on the nominal plant the axis then tracks r. A reference one
    # sample off would cost v Ts = 17 um at 1000 mm/min.
    models = {a: AxisModel.from_lists(v["b"], v["a"], 1, TS) for a, v in TABLE_A2.items()}
    lawset = {a: build_law("ismc", dataclasses.replace(context(a, realtime=True), model=m))
              for a, m in models.items()}
    axes = {a: DiscreteAxis(v["b"], v["a"], 1) for a, v in TABLE_A2.items()}
    machine = Machine(axes, chains=dict.fromkeys(TABLE_A2, LINEAR), ts=TS)
    result, traj = run(lawset, machine, circle_program(10.0, 1000.0))
    assert np.abs(traj.position - result.measured).max() * 1e3 < 1.0  # um


def test_the_mode_parameter_selects_the_real_time_check() -> None:
    values = {name: spec.default for name, spec in node_specs().items()}
    assert node_specs()["mode"].read_only
    assert not context_from_values(values).realtime
    assert context_from_values(values | {"mode": "realtime"}).realtime
