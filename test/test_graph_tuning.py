"""The gain-matching procedure of thesis ch. 4, run on the running graph.

The plant's X axis is 20 % stronger than the controllers' model (x.b scaled by 1.2), so the
matched gains computed from the model give K_x = 120/s. The procedure measures each axis's
steady-state ramp following error e_ss = v/K on the graph and must bring both loop gains to
100/s: analytically Kp_x = 100 / (1.2 Kv_x) and Kp_y = 100 / Kv_y.
"""

from __future__ import annotations

import pytest

from cnc_axis_control.gains import matched_gains
from cnc_axis_control.model import AxisModel
from cnc_axis_control.procedures import match_gains
from cnc_common.table_a2 import TABLE_A2
from cnc_tools.jobs.tune import GraphExperiment

MODELS = {a: AxisModel.from_lists(v["b"], v["a"], 3, 1e-3) for a, v in TABLE_A2.items()}


def test_gain_matching_on_the_graph_finds_the_plant_gains(tmp_path) -> None:
    strong_x = [1.2 * c for c in TABLE_A2["x"]["b"]]
    experiment = GraphExperiment(tmp_path, machine={"quantization": 0.0, "x.b": strong_x})
    nominal = matched_gains(MODELS)
    result = match_gains(experiment, nominal, loop_gain=100.0)
    assert result.kp["x"] == pytest.approx(nominal["x"] / 1.2, rel=2e-3)
    assert result.kp["y"] == pytest.approx(nominal["y"], rel=2e-3)
    for axis in ("x", "y"):
        assert result.loop_gain[axis] == pytest.approx(100.0, rel=2e-3)
    assert result.iterations >= 2  # the first ramp found the mismatch
