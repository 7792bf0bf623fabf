"""The transfer-function type against outside references (scipy.signal, analytic values)."""

import math

import numpy as np
import pytest
from scipy import signal

from cnc_common.errors import TransferFunctionError
from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY, TABLE_A2_TS
from cnc_common.transfer_function import (
    MODEL_PARAMETERS,
    PARAM_A,
    PARAM_B,
    PARAM_DELAY,
    TransferFunction,
    causality_problem,
    closed_loop_polynomial,
    integrator_problem,
    static_gain_problem,
)

TABLE = {axis: TransferFunction.from_coefficients(v["b"], v["a"], TABLE_A2_DELAY, TABLE_A2_TS)
         for axis, v in TABLE_A2.items()}
FREQS = np.array([0.1, 1.0, 12.5, 100.0, 333.0, 499.9])  # Hz, up to just below Nyquist


def _random_model(seed: int, delay: int) -> TransferFunction:
    """A stable, integrating model with random poles inside |z| < 0.9 (seeded)."""
    rng = np.random.default_rng(seed)
    poles = rng.uniform(-0.9, 0.9, 3)
    a = np.convolve(np.poly(poles), [1.0, -1.0])
    return TransferFunction.from_coefficients(rng.normal(0.01, 0.005, 3), a, delay, 1e-3)


MODELS = [*TABLE.values(), *(_random_model(seed, d) for seed, d in ((1, 0), (2, 1), (3, 5)))]
CAUSAL = [m for m in MODELS if m.delay >= 1]
# scipy warns that d leading zeros of B are "badly conditioned"; they are the delay, exactly.
pytestmark = pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")


def _sorted(z: np.ndarray) -> np.ndarray:
    """Complex values in a canonical order (by real, then imaginary part)."""
    return z[np.lexsort((z.imag, z.real))]


@pytest.mark.parametrize("model", MODELS)
def test_frequency_response_matches_scipy_freqz(model: TransferFunction) -> None:
    omega = 2.0 * np.pi * FREQS * model.ts
    # Outside reference: freqz of q^-d B / A, the delay written as d leading zeros of B.
    _, expected = signal.freqz(np.r_[np.zeros(model.delay), model.b], model.a, worN=omega)
    np.testing.assert_allclose(model.frequency_response(FREQS), expected, rtol=1e-11)


@pytest.mark.parametrize("model", MODELS)
def test_frequency_response_matches_scipy_dlti(model: TransferFunction) -> None:
    # dlti takes polynomials in z: multiply num and den by z^n, n the longer length - 1.
    num = np.r_[np.zeros(model.delay), model.b]
    n = max(num.size, len(model.a))
    system = signal.dlti(np.r_[num, np.zeros(n - num.size)],
                         np.r_[model.a, np.zeros(n - len(model.a))], dt=model.ts)
    _, expected = system.freqresp(w=2.0 * np.pi * FREQS * model.ts)
    np.testing.assert_allclose(model.frequency_response(FREQS), expected, rtol=1e-9)


def test_integrating_model_is_infinite_at_dc() -> None:
    assert np.isinf(TABLE["x"].frequency_response(np.array([0.0, 1.0]))[0])


@pytest.mark.parametrize("model", MODELS)
def test_a1_times_the_difference_is_a(model: TransferFunction) -> None:
    assert model.has_integrator
    np.testing.assert_allclose(np.convolve(model.a1, [1.0, -1.0]), model.a, rtol=0.0,
                               atol=1e-14)
    assert model.a1[0] == 1.0


@pytest.mark.parametrize("axis", sorted(TABLE))
def test_velocity_gain_is_the_slope_of_the_step_response(axis: str) -> None:
    model = TABLE[axis]
    # Outside reference: scipy.signal.lfilter of a 1 V step; the integrating model settles to a
    # constant velocity (y(k) - y(k-1)) / Ts, the velocity gain in mm/s/V.
    y = signal.lfilter(np.r_[np.zeros(model.delay), model.b], model.a, np.ones(5000))
    slope = (y[-1] - y[-2]) / model.ts
    assert model.velocity_gain == pytest.approx(slope, rel=1e-9)


def test_velocity_gain_of_a_first_order_drive_is_analytic() -> None:
    # A = (1 - p q^-1)(1 - q^-1), B = b0: Kv = B(1) / (A1(1) Ts) = b0 / ((1 - p) Ts).
    b0, p, ts = 0.004, 0.6, 5e-4
    model = TransferFunction.from_coefficients([b0], np.convolve([1.0, -p], [1.0, -1.0]), 2, ts)
    assert model.velocity_gain == pytest.approx(b0 / ((1.0 - p) * ts), rel=1e-12)


@pytest.mark.parametrize("model", CAUSAL)
@pytest.mark.parametrize("kp", [0.5, 4.0, 30.0])
def test_p_loop_poles_match_the_scipy_state_space_closed_loop(
    model: TransferFunction, kp: float
) -> None:
    num = np.r_[np.zeros(model.delay), model.b]
    n = max(num.size, len(model.a))
    a_ss, b_ss, c_ss, d_ss = signal.tf2ss(np.r_[num, np.zeros(n - num.size)],
                                          np.r_[model.a, np.zeros(n - len(model.a))])
    assert np.allclose(d_ss, 0.0)
    # Outside reference: the eigenvalues of x+ = (A - kp B C) x, the loop u = kp (r - y).
    expected = np.linalg.eigvals(a_ss - kp * b_ss @ c_ss)
    got = model.closed_loop_poles(r=(kp,))
    # Compare as sorted multisets; the polynomial may carry extra roots at z = 0 from
    # trailing zeros of B, which the minimal state-space realisation does not have.
    if got.size > expected.size:
        got = got[np.abs(got) > 1e-9]
    np.testing.assert_allclose(_sorted(got), _sorted(expected), atol=1e-9)


@pytest.mark.parametrize("model", MODELS)
def test_rst_polynomial_matches_its_definition_on_the_unit_circle(
    model: TransferFunction,
) -> None:
    r, s = np.array([2.0, -1.5, 0.4]), np.array([1.0, -0.3])
    omega = 2.0 * np.pi * FREQS * model.ts
    # Outside reference: freqz of each factor, P = A S + q^-d B R evaluated term by term.
    _, a_s = signal.freqz(np.convolve(model.a, s), [1.0], worN=omega)
    _, b_r = signal.freqz(np.r_[np.zeros(model.delay), np.convolve(model.b, r)], [1.0],
                          worN=omega)
    _, p = signal.freqz(model.closed_loop_polynomial(r=r, s=s), [1.0], worN=omega)
    np.testing.assert_allclose(p, a_s + b_r, rtol=1e-12, atol=1e-15)


def test_the_free_builder_accepts_a_zero_numerator() -> None:
    # The identification's predictors start from B = 0: P is then A S.
    np.testing.assert_array_equal(
        closed_loop_polynomial([1.0, -0.5], [0.0, 0.0], delay=3, r=[1.0], s=[1.0]),
        [1.0, -0.5, 0.0, 0.0, 0.0])


def test_parameters_round_trip_with_the_names_defined_once() -> None:
    model = TABLE["y"]
    params = model.to_parameters()
    assert tuple(params) == MODEL_PARAMETERS == (PARAM_B, PARAM_A, PARAM_DELAY)
    # The wire names, pinned once: params files (config/controllers.yaml) nest them as model: b.
    assert MODEL_PARAMETERS == ("model.b", "model.a", "model.delay")
    assert params[PARAM_B] == list(TABLE_A2["y"]["b"])
    assert params[PARAM_A] == list(TABLE_A2["y"]["a"])
    assert params[PARAM_DELAY] == TABLE_A2_DELAY
    assert isinstance(params[PARAM_DELAY], int)
    assert TransferFunction.from_parameters(params, ts=model.ts) == model
    plant = model.to_parameters(prefix="y")
    assert set(plant) == {"y.b", "y.a", "y.delay"}
    assert TransferFunction.from_parameters(plant, ts=model.ts, prefix="y") == model


def test_missing_parameters_are_named() -> None:
    with pytest.raises(TransferFunctionError, match=r"model\.delay"):
        TransferFunction.from_parameters({PARAM_B: [0.01], PARAM_A: [1.0]}, ts=1e-3)


def test_trimmed_drops_trailing_zeros_of_b_only() -> None:
    model = TABLE["x"]
    assert model.b[-1] == 0.0
    assert model.trimmed().b == model.b[:-1]
    assert model.trimmed().a == model.a
    np.testing.assert_allclose(model.trimmed().frequency_response(FREQS),
                               model.frequency_response(FREQS), rtol=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"a": (2.0, 1.0)}, "a0 of A = 2.0 must be 1.0"),
        ({"a": (1.0 + 1e-13, -1.0)}, "monic"),
        ({"b": ()}, "number of coefficients of B = 0"),
        ({"a": ()}, "number of coefficients of A = 0"),
        ({"b": (0.01, math.nan)}, r"coefficient B\[1\] = nan must be finite"),
        ({"a": (1.0, math.inf)}, r"coefficient A\[1\] = inf must be finite"),
        ({"b": (0.0, 0.0)}, "nonzero coefficient"),
        ({"delay": -1}, "delay d = -1 samples must be >= 0"),
        ({"delay": 1.5}, "integer"),
        ({"delay": True}, "integer"),
        ({"ts": 0.0}, "sample time Ts = 0.0 s must be positive"),
        ({"ts": math.nan}, "sample time"),
        ({"ts": "fast"}, "sample time Ts = 'fast' s must be positive"),
        ({"b": "x"}, "coefficients of B"),
    ],
)
def test_bad_models_are_refused_naming_quantity_and_value(
    kwargs: dict[str, object], words: str
) -> None:
    base: dict[str, object] = {"b": (0.01,), "a": (1.0, -1.0), "delay": 1, "ts": 1e-3}
    with pytest.raises(TransferFunctionError, match=words):
        TransferFunction(**(base | kwargs))  # type: ignore[arg-type]


def test_coefficients_are_normalised_to_float_tuples() -> None:
    model = TransferFunction([np.float32(0.5), 1], np.array([1, -1]), np.int64(2), 1)  # type: ignore[arg-type]
    assert model.b == (0.5, 1.0)
    assert model.a == (1.0, -1.0)
    assert type(model.delay) is int
    assert type(model.ts) is float
    assert hash(model) == hash(TransferFunction((0.5, 1.0), (1.0, -1.0), 2, 1.0))


def test_named_validators_return_reasons() -> None:
    good = TABLE["x"]
    assert causality_problem(good) is None
    assert static_gain_problem(good) is None
    assert integrator_problem(good) is None
    feedthrough = TransferFunction((0.01,), (1.0, -1.0), 0, 1e-3)
    assert causality_problem(feedthrough) == (
        "model delay d = 0 samples must be >= 1 (no direct feedthrough)")
    zero_dc = TransferFunction((0.01, -0.01), (1.0, -1.0), 1, 1e-3)
    assert "static gain B(1) = 0.0 mm/V must be nonzero" in str(static_gain_problem(zero_dc))
    no_integrator = TransferFunction((0.01,), (1.0, -0.5), 1, 1e-3)
    assert "integrator" in str(integrator_problem(no_integrator))
    with pytest.raises(TransferFunctionError, match="integrator"):
        _ = no_integrator.a1
