"""Results of a run cut short (a fault): the first n samples judged as the full run judges them."""

from __future__ import annotations

import numpy as np
import pytest

from cnc_interpolator.program_format import program_from_dict
from cnc_interpolator.results import evaluate_run, evaluate_run_prefix
from cnc_interpolator.trajectory import sample_program

TS = 0.001
PROGRAM = program_from_dict({
    "feedrate": 1000.0, "acceleration": 1000.0, "settle_time": 0.3,
    "segments": [{"type": "line", "start": [0.0, 0.0], "end": [10.0, 0.0]},
                 {"type": "arc", "start": [10.0, 0.0], "end": [10.0, 10.0],
                  "center": [10.0, 5.0], "direction": "ccw"}]})


@pytest.fixture(scope="module")
def measured() -> np.ndarray:
    """The reference with seeded noise of a few µm, mm."""
    reference = sample_program(PROGRAM, dt=TS).position
    return reference + np.random.default_rng(7).normal(0.0, 0.003, reference.shape)


@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.9, 1.0])
def test_a_prefix_is_judged_as_the_full_run_judges_its_samples(measured: np.ndarray,
                                                                fraction: float) -> None:
    full = evaluate_run(PROGRAM, TS, ("x", "y"), measured)
    n = max(1, int(fraction * measured.shape[0]))
    cut = evaluate_run_prefix(PROGRAM, TS, ("x", "y"), measured[:n])
    np.testing.assert_allclose(cut.contour_error_um, full.contour_error_um[:n], atol=1e-9)
    np.testing.assert_allclose(cut.reference, full.reference[:n], atol=1e-12)
    assert cut.overall()["max_um"] == pytest.approx(float(full.contour_error_um[:n].max()))
    segment = sample_program(PROGRAM, dt=TS).segment[:n]
    for stats in cut.segments:  # each segment counts exactly its samples before the cut
        assert stats.samples == int((segment == stats.index).sum())
    if fraction == 1.0:
        assert cut.to_dict() == full.to_dict()
