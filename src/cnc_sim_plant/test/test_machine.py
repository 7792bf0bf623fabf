"""The measurement chain: saturation, quantization and seeded noise."""

import math

import numpy as np
import pytest

from cnc_common.table_a2 import TABLE_A2
from cnc_sim_plant.discrete import DiscreteAxis
from cnc_sim_plant.errors import PlantError
from cnc_sim_plant.machine import Machine, MeasurementChain


def _machine(chain: MeasurementChain) -> Machine:
    models = {a: DiscreteAxis(v["b"], v["a"], 3) for a, v in TABLE_A2.items()}
    return Machine(models, chains=dict.fromkeys(models, chain), ts=1e-3)


def test_saturation_clips_commands_to_the_dac_limit() -> None:
    machine = _machine(MeasurementChain(saturation=10.0, quantization=0.0))
    assert machine.advance([25.0, -12.0]) == [10.0, -10.0]


def test_quantization_rounds_to_whole_blu() -> None:
    machine = _machine(MeasurementChain(quantization=0.001))
    for _ in range(50):
        machine.advance([0.37, -0.21])
    positions, velocities = machine.measure()
    for y, true in zip(positions, machine.true_positions(), strict=True):
        assert abs(y / 0.001 - round(y / 0.001)) < 1e-9  # a whole number of BLU
        assert abs(y - true) <= 0.0005 + 1e-12  # within half a BLU (0.5 um) of the truth
    assert all(math.isfinite(v) for v in velocities)


def test_noise_is_seeded_and_reproducible() -> None:
    runs = []
    for _ in range(2):
        machine = _machine(MeasurementChain(quantization=0.0, noise_std=2e-4, seed=3))
        trace = []
        for _ in range(200):
            machine.advance([0.1, 0.1])
            trace.append(machine.measure()[0])
        runs.append(np.array(trace))
    np.testing.assert_array_equal(runs[0], runs[1])
    residual = runs[0][:, 0] - runs[0][:, 0].mean()
    assert 1e-4 < residual.std() < 1.0  # the noise is there (the drift dominates the spread)


def test_nan_command_is_rejected_and_names_the_axis() -> None:
    machine = _machine(MeasurementChain())
    with pytest.raises(PlantError, match="axis y at sample 0"):
        machine.advance([0.0, float("nan")])
    assert machine.k == 0  # nothing was applied


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [({"saturation": 0.0}, "saturation"), ({"quantization": -1.0}, "quantization"),
     ({"noise_std": float("nan")}, "noise_std")],
)
def test_bad_chains_are_rejected(kwargs: dict[str, float], words: str) -> None:
    with pytest.raises(PlantError, match=words):
        MeasurementChain(**kwargs)
