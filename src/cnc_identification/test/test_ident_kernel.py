"""The compiled per-sample loop against the pure-Python reference loop (bit for bit).

The reference is the loop the package had before :mod:`cnc_identification.cloe_kernel`
(``kernel="python"``); both must give the same numbers for every method and gain profile,
including the per-pass history, the X-CLOE noise parameters and the divergence error.
"""

from __future__ import annotations

import numpy as np
import pytest
from ident_cases import AXES, record

from cnc_identification import ALL_METHODS, ConfigurationError, PredictorDivergedError, estimate
from cnc_identification.cloe_kernel import _numpy_sum
from cnc_identification.paa import AdaptationGain, GainProfile
from cnc_identification.preprocess import IdentificationData, preprocess


@pytest.fixture(scope="module")
def short_data() -> IdentificationData:
    """1000 samples of the 0.2 um X experiment (short: the reference loop is slow)."""
    rec = record(AXES["X"], n_samples=1000)
    return preprocess(rec.u, rec.y, ts=1e-3, reference=rec.r)


@pytest.mark.parametrize("profile", list(GainProfile))
@pytest.mark.parametrize("method", ALL_METHODS)
def test_compiled_kernel_equals_reference(short_data, method, profile) -> None:
    gain = AdaptationGain(profile=profile, forgetting=0.998)
    options = {"gain": gain, "passes": 3, "require_stable": False}
    want = estimate(short_data, method, kernel="python", **options)
    got = estimate(short_data, method, kernel="compiled", **options)
    assert got == want


def test_divergence_is_reported_identically(short_data) -> None:
    # An initial estimate with a huge gain makes the closed-loop predictor explode.
    options = {"initial": [0.0, 0.0, 1e6, 1e6, 1e6], "passes": 1}
    messages = []
    for kernel in ("python", "compiled"):
        with pytest.raises(PredictorDivergedError) as info:
            estimate(short_data, "cloe", kernel=kernel, **options)
        messages.append(str(info.value))
    assert messages[0] == messages[1]


def test_unknown_kernel_is_named(short_data) -> None:
    with pytest.raises(ConfigurationError, match="kernel"):
        estimate(short_data, "cloe", kernel="fortran")


@pytest.mark.parametrize("n", range(1, 20))
def test_trace_sum_follows_numpy_order(n) -> None:
    # Reference: numpy's own pairwise summation, as ndarray.trace uses it.
    rng = np.random.default_rng(n)
    matrix = rng.standard_normal((n, n)) * 10.0 ** rng.uniform(-8, 8, (n, n))
    assert _numpy_sum(np.diag(matrix).copy()) == matrix.trace()
