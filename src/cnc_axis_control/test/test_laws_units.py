"""Unit tests of the law cores: Taylor coefficients, filters, designs, validators, helpers."""

import dataclasses
import math

import numpy as np
import pytest
from law_harness import KP as MATCHED
from law_harness import MODELS, PREVIEW, TS, context, laws, linear_machine

from cnc_axis_control.closed_loop import simulate
from cnc_axis_control.errors import ControllerError
from cnc_axis_control.laws import feedforward, ismc, stiction, tseec, zpetc
from cnc_axis_control.laws.base import AxisSample, Handover, LawContext
from cnc_axis_control.laws.handover import HANDOVER
from cnc_axis_control.laws.p import KP
from cnc_axis_control.laws.parameters import LawSettings
from cnc_axis_control.laws.preview import gaussian_taps
from cnc_axis_control.laws.series import (
    closed_loop,
    error_coefficients,
    inverse_coefficients,
    radial_curvature,
)
from cnc_axis_control.model import AxisModel
from cnc_axis_control.registry import LAWS

AXES = sorted(MODELS)


def _gcl(model: AxisModel, kp: float, omega: float) -> complex:
    """Gcl(e^{j w Ts}) evaluated directly (outside reference for the series)."""
    num, den = closed_loop(model, kp)
    z_inv = np.exp(-1j * omega * model.ts)
    return complex(np.polyval(num[::-1], z_inv) / np.polyval(den[::-1], z_inv))


# ----------------------------------------------------------------------------- common


@pytest.mark.parametrize("axis", AXES)
def test_inverse_series_matches_the_frequency_response(axis: str) -> None:
    model, kp = MODELS[axis], MATCHED[axis]
    phi = inverse_coefficients(model, kp, 6)
    for omega in (1.0, 5.0, 20.0):  # rad/s, well inside the radius of convergence
        series = sum(p * (1j * omega) ** i for i, p in enumerate(phi))
        assert series == pytest.approx(1.0 / _gcl(model, kp, omega), rel=1e-7)


@pytest.mark.parametrize("axis", AXES)
def test_first_error_coefficient_is_the_ramp_lag(axis: str) -> None:
    # e_ss = v / K for a ramp (gains.py): eps_1 = 1 / (Kp Kv) = 10 ms for K = 100/s.
    eps = error_coefficients(MODELS[axis], MATCHED[axis], 3)
    assert eps[0] == pytest.approx(0.0, abs=1e-12)
    assert eps[1] == pytest.approx(1.0 / 100.0, rel=1e-9)


@pytest.mark.parametrize("axis", AXES)
def test_radial_curvature_is_the_small_w_limit(axis: str) -> None:
    model, kp = MODELS[axis], MATCHED[axis]
    c0 = radial_curvature(model, kp)
    omega = 0.5  # rad/s
    direct = (1.0 / abs(_gcl(model, kp, omega)) - 1.0) / omega**2
    assert c0 == pytest.approx(direct, rel=1e-4)
    assert 0.0 < c0 < 1.0 / (2.0 * 100.0**2)  # less than the first-order loop's 1/(2 K^2)


def test_gaussian_taps_are_a_unit_gain_zero_phase_low_pass() -> None:
    taps = gaussian_taps(50.0, TS)
    np.testing.assert_allclose(taps, taps[::-1])
    assert taps.sum() == pytest.approx(1.0)
    j = np.arange(len(taps)) - len(taps) // 2
    gain = abs(np.sum(taps * np.exp(-2j * np.pi * 50.0 * j * TS)))
    assert gain == pytest.approx(1.0 / math.sqrt(2.0), rel=0.01)  # -3 dB at the cutoff
    np.testing.assert_array_equal(gaussian_taps(500.0, TS), [1.0])  # Nyquist: off
    with pytest.raises(ControllerError, match="cutoff"):
        gaussian_taps(0.0, TS)


# ----------------------------------------------------------------------------- feedforward


@pytest.mark.parametrize("axis", AXES)
def test_coefficient_from_radial_error_inverts_the_model(axis: str) -> None:
    model, kp = MODELS[axis], MATCHED[axis]
    omega, radius = 6.0, 10.0
    for used in (0.0, 1e-5):
        dr = feedforward.radial_error(model, kp, radius, omega, coefficient=used)
        c = feedforward.coefficient_from_radial_error(dr, radius, omega, used=used)
        assert feedforward.radial_error(model, kp, radius, omega, coefficient=c) == (
            pytest.approx(0.0, abs=1e-12))


def test_achievable_angular_velocity_meets_the_tolerance() -> None:
    model, kp = MODELS["x"], MATCHED["x"]
    omega = feedforward.achievable_angular_velocity(model, kp, 10.0, 0.001)
    assert feedforward.radial_error(model, kp, 10.0, omega) == pytest.approx(0.001, rel=1e-6)
    # The first-order estimate K sqrt(1/(1 - tol/R)^2 - 1) is conservative for this loop.
    first = feedforward.achievable_angular_velocity_first_order(100.0, 10.0, 0.001)
    assert first == pytest.approx(100.0 * math.sqrt(1.0 / 0.9999**2 - 1.0))
    assert first < omega
    with pytest.raises(ControllerError, match="tolerance"):
        feedforward.achievable_angular_velocity(model, kp, 10.0, 20.0)
    with pytest.raises(ControllerError, match="radial error"):
        feedforward.coefficient_from_radial_error(0.1, 10.0, 0.0)


# ----------------------------------------------------------------------------- zpetc


def test_zpetc_cancels_every_table_a2_zero() -> None:
    for axis in AXES:
        design = zpetc.design_zpetc(MODELS[axis], MATCHED[axis], 0.9)
        np.testing.assert_array_equal(design.uncancelled, [1.0])
        assert design.lead == 3
        assert design.taylor[0] == pytest.approx(1.0)  # unit DC gain


def test_zpetc_gives_zero_phase_and_unit_dc_gain_with_an_unstable_zero() -> None:
    # B = 0.01 (1 + 1.5 q^-1): a zero at -1.5 that must not be cancelled.
    base = MODELS["x"]
    model = AxisModel((0.01, 0.015), base.a, 3, base.ts)
    kp = 0.5
    design = zpetc.design_zpetc(model, kp, 0.9)
    np.testing.assert_allclose(design.uncancelled, [1.0, 1.5])
    assert design.lead == 4
    for f in (1e-6, 5.0, 50.0, 200.0):  # Hz
        z_inv = np.exp(-2j * np.pi * f * TS)
        prefilter = (z_inv ** -design.lead * np.polyval(design.numerator[::-1], z_inv)
                     / (kp * np.polyval(design.cancelled[::-1], z_inv)))
        overall = _gcl(model, kp, 2.0 * np.pi * f) * prefilter
        assert abs(overall.imag) < 1e-9  # zero phase error
        assert overall.real > 0.0
        if f < 1.0:
            assert overall.real == pytest.approx(1.0)  # unit DC gain


# ----------------------------------------------------------------------------- ismc


@pytest.mark.parametrize("axis", AXES)
def test_diophantine_identity(axis: str) -> None:
    model = MODELS[axis]
    c = np.array([1.0, -0.8])
    f, g = ismc.diophantine(c, np.asarray(model.a), model.delay)
    lhs = np.convolve(model.a, f)
    rhs = np.zeros(max(len(lhs), model.delay + len(g)))
    rhs[: len(lhs)] += lhs
    rhs[model.delay : model.delay + len(g)] += g
    expected = np.zeros(len(rhs))
    expected[: len(c)] = c
    np.testing.assert_allclose(rhs, expected, atol=1e-12)
    assert f[0] == 1.0


@pytest.mark.parametrize("delay", [1, 2, 3])
@pytest.mark.parametrize("gamma", [0.5, 0.8, 1.0, 1.2, 1.5, 2.0])
def test_default_ki_keeps_the_sliding_loop_stable_for_gain_errors(delay: int,
                                                                  gamma: float) -> None:
    # ismc docstring, eq. (5): z^d - (1 - ki) z^(d-1) + ki (gamma - 1) = 0.
    ki = LawSettings().ismc.ki
    poly = np.zeros(delay + 1)
    poly[0], poly[1] = 1.0, -(1.0 - ki)
    poly[delay] += ki * (gamma - 1.0)
    assert np.abs(np.roots(poly)).max() < 0.95


def test_ismc_output_is_bounded_without_windup() -> None:
    # A 1 mm step with the command limited to 1 V: the output stays within the limit and the
    # axis arrives without overshoot (the integral does not wind up while limited).
    reference = np.zeros((3, 1500, 2))
    reference[0, 20:] = 1.0
    result = simulate(laws("ismc", **{"ismc.u_limit": 1.0}), linear_machine(), reference,
                      preview=PREVIEW)
    assert np.abs(result.command).max() <= 1.0 + 1e-12
    assert result.measured.max() <= 1.0 + 1e-6  # mm: no overshoot
    np.testing.assert_allclose(result.measured[-1], 1.0, atol=1e-6)


# ----------------------------------------------------------------------------- stiction


@pytest.mark.parametrize(("velocity", "direction", "expected"), [
    ([1.0, 0.5, -0.2, -1.0], 1.0, (2, -1.0)),   # reversal
    ([0.0, 0.0, 0.3], 0.0, (2, 1.0)),           # start from rest
    ([0.4, 0.0, 0.3], 1.0, (2, 1.0)),           # restart after an exact stop
    ([1.0, 1.0, 1.0], 1.0, None),               # steady motion
    ([0.0, 0.0], 0.0, None),                    # at rest
])
def test_next_reversal(velocity: list[float], direction: float,
                       expected: tuple[int, float] | None) -> None:
    assert stiction.next_reversal(np.array(velocity), direction) == expected


def test_stiction_switched_in_mid_motion_sends_no_start_pulse() -> None:
    law = laws("stiction", **{"handover.blend_time": 0.0})["x"]
    law.handover(Handover(k=99, last_command=0.5, last_error=0.1, last_measured=1.0))
    velocity = np.full(21, 10.0)
    for k in range(100, 130):
        sample = AxisSample(k, 1.0, np.full(21, 1.1), velocity, np.zeros(21))
        assert law.update(sample) == pytest.approx(MATCHED["x"] * 0.1)  # P alone, no pulse


# ----------------------------------------------------------------------------- validators


def _without_model(ctx: LawContext) -> LawContext:
    return dataclasses.replace(ctx, model=None)


def test_validators_accept_the_default_contexts() -> None:
    for spec in LAWS.values():
        assert spec.validate(context("x")) is None, spec.name


def test_check_feedforward() -> None:
    assert "needs" not in str(feedforward.check_feedforward(context("x")))
    problem = feedforward.check_feedforward(_without_model(context("x")))
    assert problem is not None
    assert "computes c from the axis model" in problem
    assert feedforward.check_feedforward(_without_model(
        context("x", **{"feedforward.coefficient": 1e-5}))) is None
    assert "outside the stable range" in str(feedforward.check_feedforward(context("x", kp=50.0)))


def test_check_zpetc() -> None:
    assert "needs an axis model" in str(zpetc.check_zpetc(_without_model(context("x"))))
    short = dataclasses.replace(context("x"), preview=2)
    assert "needs a preview of d + s = 3" in str(zpetc.check_zpetc(short))


def test_check_tseec() -> None:
    assert "needs an axis model" in str(tseec.check_tseec(_without_model(context("x"))))
    short = dataclasses.replace(context("x"), preview=5)
    assert "needs a preview of 9 samples" in str(tseec.check_tseec(short))
    assert tseec.check_tseec(dataclasses.replace(
        context("x", **{"tseec.filter_cutoff": 500.0}), preview=1)) is None


def test_check_ismc() -> None:
    assert "needs an axis model" in str(ismc.check_ismc(_without_model(context("x"))))
    unstable_zero = AxisModel((0.01, 0.015), MODELS["x"].a, 3, TS)
    problem = ismc.check_ismc(dataclasses.replace(context("x"), model=unstable_zero))
    assert problem is not None
    assert "inside the unit circle" in problem
    short = dataclasses.replace(context("x"), preview=2)
    assert "needs a preview of d = 3" in str(ismc.check_ismc(short))


def test_check_stiction() -> None:
    assert "needs an axis model" in str(stiction.check_stiction(_without_model(context("x"))))
    bad = context("x", **{"stiction.variant": "magic"})
    assert "is not one of displacement, tracking_error" in str(stiction.check_stiction(bad))


def test_law_parameters_are_prefixed_by_the_law_or_shared() -> None:
    shared = {KP.name, *(spec.name for spec in HANDOVER)}
    for name, spec in LAWS.items():
        for param in spec.params:
            assert param.name in shared or param.name.startswith(f"{name}."), param.name
