"""The discrete axis model against scipy.signal.lfilter (the outside reference)."""

import numpy as np
import pytest
from scipy.signal import lfilter

from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY
from cnc_sim_plant.discrete import DiscreteAxis
from cnc_sim_plant.errors import PlantError


@pytest.mark.parametrize("axis", sorted(TABLE_A2))
@pytest.mark.parametrize("delay", [1, 3, 5])
def test_matches_lfilter_on_random_input(axis: str, delay: int) -> None:
    b, a = TABLE_A2[axis]["b"], TABLE_A2[axis]["a"]
    u = np.random.default_rng(7).uniform(-10.0, 10.0, 5000)  # V
    # lfilter with d leading zeros in B is y/u = q^-d B/A; with d >= 1 its y[k] depends on
    # u[0..k-1] only, which is our position at sample k (before u[k] is applied).
    expected = lfilter(np.r_[np.zeros(delay), b], a, u)
    model = DiscreteAxis(b, a, delay)
    got = np.empty_like(u)
    for k, uk in enumerate(u):
        got[k] = model.position
        model.advance(uk)
    # Positions reach ~1e2 mm on this input (the integrator); 1e-12 mm absolute = 1e-9 um.
    scale = max(1.0, np.abs(expected).max())
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-12 * scale)


def test_rest_at_initial_position_is_an_equilibrium() -> None:
    b, a = TABLE_A2["x"]["b"], TABLE_A2["x"]["a"]
    model = DiscreteAxis(b, a, TABLE_A2_DELAY)
    model.reset(12.5)
    for _ in range(100):
        model.advance(0.0)
    assert model.position == pytest.approx(12.5, abs=1e-12)


@pytest.mark.parametrize(
    ("b", "a", "delay", "words"),
    [
        ([1.0], [2.0, 1.0], 1, "monic"),
        ([1.0], [1.0, -1.0], 0, "delay"),
        ([float("nan")], [1.0, -1.0], 1, "finite"),
        ([], [1.0], 1, "at least one"),
    ],
)
def test_rejects_bad_models(b: list[float], a: list[float], delay: int, words: str) -> None:
    with pytest.raises(PlantError, match=words):
        DiscreteAxis(b, a, delay)
