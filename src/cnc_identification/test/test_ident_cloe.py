"""The CLOE family: correctness on noise-free data, predictor, gain profiles, failures."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from ident_cases import AXES, DELAY, TS, record, reference

from cnc_identification import (
    AdaptationGain,
    DataTooShortError,
    GainProfile,
    GainReset,
    Method,
    PredictorDivergedError,
    RSTController,
    UnstableEstimateError,
    closed_loop_prediction,
    estimate,
    identify_axis,
    prbs,
    preprocess,
    simulate_closed_loop_experiment,
)
from cnc_identification.cloe import Kernel, _Filter, _run_pass, check_structure


def _true_theta(axis, alpha):
    return np.concatenate([axis.a1[1:], alpha * axis.b3])


@pytest.fixture(scope="module")
def noise_free():
    """Noise-free 4000-sample experiments on both axes (pre-processed)."""
    out = {}
    for name, axis in AXES.items():
        rec = record(axis, noise=0.0)
        out[name] = preprocess(rec.u, rec.y, ts=TS, reference=rec.r)
    return out


@pytest.mark.parametrize("method", list(Method))
def test_noise_free_data_give_the_exact_model(noise_free, axis, method):
    """Without noise every method converges to the true parameters (no structural bias)."""
    data = noise_free[axis.name]
    est = estimate(data, method, orders=(2, 2), delay=DELAY)
    assert est.converged
    np.testing.assert_allclose(est.theta, _true_theta(axis, data.alpha), rtol=2e-4, atol=1e-5)


@pytest.mark.parametrize("method", ["fcloe", "afcloe"])
def test_general_rst_controller(method):
    """Any RST loop works: the predictor runs the declared R, S, T (here lead R, S with a
    pole, T != R), through the equivalent controller of Fig. A.3."""
    axis = AXES["X"]
    ctrl = RSTController(r=(1.2, -0.4), s=(1.0, -0.2), t=(0.8,))
    rec = simulate_closed_loop_experiment(axis.a, axis.b, DELAY, reference(), controller=ctrl)
    res = identify_axis(rec.u, rec.y, ts=TS, reference=rec.r, controller=ctrl,
                        methods=(method,), delays=(DELAY,))
    np.testing.assert_allclose(res.model.a, axis.a, atol=1e-5)
    np.testing.assert_allclose(res.model.b[:3], axis.b3, rtol=1e-3, atol=1e-7)


@pytest.mark.parametrize(
    "gain",
    [
        AdaptationGain(profile=GainProfile.DECREASING),
        AdaptationGain(profile=GainProfile.CONSTANT_FORGETTING, forgetting=0.998),
        AdaptationGain(profile=GainProfile.VARIABLE_FORGETTING, forgetting=0.99,
                       initial_forgetting=0.97, initial_gain=100.0),
        AdaptationGain(profile=GainProfile.CONSTANT_TRACE, trace_per_parameter=0.5),
    ],
    ids=lambda g: g.profile.value,
)
def test_every_gain_profile_converges(noise_free, gain):
    axis = AXES["X"]
    data = noise_free["X"]
    est = estimate(data, Method.FCLOE, delay=DELAY, gain=gain, passes=15)
    np.testing.assert_allclose(est.theta, _true_theta(axis, data.alpha), rtol=1e-3, atol=1e-4)


@pytest.mark.parametrize("reset", list(GainReset))
def test_every_gain_reset_policy_converges(noise_free, reset):
    """Scaled and full resets converge in a few passes; carrying F over only slowly.

    Without a reset the gain keeps decreasing like 1/(passes x N), so each pass moves the
    estimate less (harmonic steps): after 15 passes it is still a few % away.
    """
    axis = AXES["Y"]
    data = noise_free["Y"]
    true = _true_theta(axis, data.alpha)
    est = estimate(data, Method.AFCLOE, delay=DELAY, reset=reset, passes=15, tolerance=0.0)
    assert est.passes == len(est.history) == 15
    errors = [np.max(np.abs(np.asarray(h) - true)) / np.max(np.abs(true))
              for h in est.history]
    if reset is GainReset.NONE:
        assert errors[-1] < 0.05
        assert errors[-1] < 0.2 * errors[0]
        assert all(b < a for a, b in itertools.pairwise(errors))
    else:
        np.testing.assert_allclose(est.theta, true, rtol=2e-3, atol=2e-4)


@pytest.mark.parametrize("kernel", list(Kernel))
def test_predictor_runs_on_its_own_output(kernel):
    """With no adaptation (F ~ 0) the recursive predictor is the frozen closed loop.

    Its output equals :func:`closed_loop_prediction` (lfilter), i.e. it is driven by the
    excitation and its own predictions, not by the measured output (eqs. A-3 ... A-5).
    """
    axis = AXES["X"]
    rec = record(axis, n_samples=1500)
    data = preprocess(rec.u, rec.y, ts=TS, reference=rec.r)
    theta = [-0.7, 0.2, 0.25, 0.12, 0.05]  # wrong on purpose
    layout = check_structure((2, 2), DELAY)
    gain = AdaptationGain(initial_gain=1e-300)
    out = _run_pass(data, kernel=kernel, layout=layout, theta=list(theta),
                    gain_matrix=np.eye(5) * 1e-300, gain=gain, filt=_Filter(mode=0),
                    limit=1e9)
    assert out.theta == pytest.approx(theta, abs=1e-250)
    reference, _ = closed_loop_prediction(data, a1=[1.0, *theta[:2]], b1=theta[2:],
                                              delay=DELAY)
    np.testing.assert_allclose(out.prediction, reference, atol=1e-10)


def test_unstable_a1_estimate_is_rejected():
    """An open-loop-unstable A1 (pole 1.05), stabilised by the P loop, is rejected.

    Plant q^-1 (1.2 - 0.3 q^-1) / ((1 - 1.05 q^-1)(1 - q^-1)); with Kp = 1 the closed
    loop 1 - 0.85 q^-1 + 0.75 q^-2 is stable, so the experiment runs and the estimate is
    right, but the axis model must be stable for the model-based controllers.
    """
    a = np.convolve([1.0, -1.05], [1.0, -1.0])
    rec = simulate_closed_loop_experiment(a, [1.2, -0.3], 1, prbs(9, divider=2, length=3000),
                                          noise_std=1e-4, seed=2)
    with pytest.raises(UnstableEstimateError, match="root magnitude of the estimated A1") as info:
        identify_axis(rec.u, rec.y, ts=TS, orders=(1, 1), delays=(1,),
                      methods=("cloe", "fcloe"))
    assert info.value.limit == 1.0
    assert info.value.value == pytest.approx(1.05, abs=0.01)
    # The check can be disabled: the estimate is then the true unstable A1.
    data = preprocess(rec.u, rec.y, ts=TS)
    est = estimate(data, "fcloe", orders=(1, 1), delay=1, require_stable=False)
    assert est.a1[1] == pytest.approx(-1.05, abs=0.01)


def test_diverging_predictor_is_detected():
    """An initial estimate with an unstable closed loop and no adaptation diverges."""
    axis = AXES["X"]
    data = preprocess(record(axis, n_samples=1000).u, record(axis, n_samples=1000).y, ts=TS)
    bad = [-0.8, 0.25, -2.0 * data.alpha, 0.0, 0.0]
    with pytest.raises(PredictorDivergedError, match="predictor output") as info:
        estimate(data, "cloe", delay=DELAY, initial=bad, gain=AdaptationGain(initial_gain=1e-9))
    assert info.value.value >= info.value.limit
    with pytest.raises(PredictorDivergedError, match="spectral radius"):
        estimate(data, "fcloe", delay=DELAY, initial=bad)


def test_too_short_record_for_the_parameter_count():
    axis = AXES["Y"]
    rec = record(axis, n_samples=200)
    data = preprocess(rec.u, rec.y, ts=TS)
    with pytest.raises(DataTooShortError, match="number of samples N = 198") as info:
        estimate(data, "afcloe", orders=(2, 2), delay=DELAY)
    assert info.value.limit == 250  # 50 per parameter x 5 parameters
    estimate(data, "afcloe", orders=(2, 2), delay=DELAY, min_samples_per_parameter=20)
