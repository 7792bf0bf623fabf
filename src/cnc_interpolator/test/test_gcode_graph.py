"""A G-code part on the graph: the same run as the ROS-free core, and a bad file refused.

Runs real processes, so it needs the loopback-only network namespace of the graph tests
(scripts/test.sh); outside one the module is skipped, so the package's ROS-free tests still
run with plain pytest.
"""

from __future__ import annotations

import os
import socket
from pathlib import Path

import numpy as np
import pytest
from graph_helpers import run_job

from cnc_axis_control.closed_loop import simulate
from cnc_axis_control.laws.p import ProportionalLaw
from cnc_axis_control.model import AxisModel
from cnc_common.table_a2 import TABLE_A2
from cnc_interpolator.contour import contour_error
from cnc_interpolator.gcode import load_gcode
from cnc_interpolator.part_program import plan_part
from cnc_sim_plant.discrete import DiscreteAxis
from cnc_sim_plant.machine import Machine, MeasurementChain

pytestmark = pytest.mark.skipif(
    [name for _, name in socket.if_nameindex()] != ["lo"]
    or os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST",
    reason="graph test: needs a loopback-only network namespace (scripts/test.sh)")
PART = Path(__file__).resolve().parents[3] / "config" / "parts" / "corner_arcs.ngc"
LINEAR = {"quantization": 0.0, "saturation": 1000.0}
TS = 1e-3


def test_gcode_part_on_the_graph_matches_the_core(tmp_path) -> None:
    run = run_job({"name": "corner_arcs", "program": str(PART), "machine": LINEAR},
                  tmp_path / "run")
    assert run.code == 0, run.output
    results = run.results
    assert results["kind"] == "gcode"
    part = plan_part(load_gcode(PART), ts=TS)
    assert results["n_samples"] == part.n_samples
    # Matched P gains (loop gain 100/s, the scenario default), linear plant: the core.
    chain = MeasurementChain(saturation=1000.0, quantization=0.0)
    machine = Machine({a: DiscreteAxis(v["b"], v["a"], 3) for a, v in TABLE_A2.items()},
                      chains=dict.fromkeys(TABLE_A2, chain), ts=TS)
    laws = {a: ProportionalLaw(100.0 / AxisModel.from_lists(v["b"], v["a"], 3, TS).velocity_gain)
            for a, v in TABLE_A2.items()}
    core = simulate(laws, machine, np.stack([part.position, part.velocity, part.acceleration]))
    trace = run.trace()
    np.testing.assert_allclose(trace["measured"], core.measured, atol=1e-9)  # mm
    expected_um = contour_error(part.commanded.segments, core.measured) * 1e3
    assert results["overall"]["max_um"] == pytest.approx(float(expected_um.max()), abs=1e-6)
    assert results["part"]["blend_deviation_mm"] == pytest.approx(part.blend_deviation_mm)
    # The contour-error trace carries the G-code line of every sample.
    moving = trace["line"] > 0
    programmed = {b.line for b in load_gcode(PART)}
    assert set(np.unique(trace["line"][moving]).tolist()) <= programmed
    assert results["worst_lines"][0]["max_um"] == pytest.approx(results["overall"]["max_um"])


def test_malformed_gcode_reaches_no_node(tmp_path) -> None:
    bad = tmp_path / "bad.ngc"
    bad.write_text("G21 G90\nG1 X1 Y1 F100\nG2 X2 Y2 Q4\n")
    run = run_job({"name": "bad", "program": str(bad)}, tmp_path / "run", timeout=60.0)
    assert run.code == 2, run.output
    assert "bad.ngc:3: Q4: " in run.output
    assert not (tmp_path / "run" / "results.json").exists()
