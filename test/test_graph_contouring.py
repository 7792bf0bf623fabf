"""Steady-state contour and following errors measured on the running graph.

References (thesis ch. 3-4, analytic): a type-1 axis with loop gain K = Kp Kv follows a ramp of
slope v with e_ss = v/K; a 45 deg line traced with unequal loop gains has the steady contour
error v sin(theta) cos(theta) (1/K_y - 1/K_x); with matched gains it is zero.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from graph_helpers import run_job

from cnc_axis_control.closed_loop import simulate
from cnc_axis_control.laws.p import ProportionalLaw
from cnc_axis_control.model import AxisModel
from cnc_common.table_a2 import TABLE_A2
from cnc_interpolator.program_format import program_from_dict
from cnc_interpolator.trajectory import sample_program
from cnc_sim_plant.discrete import DiscreteAxis
from cnc_sim_plant.machine import Machine, MeasurementChain

V = 3000.0 / 60.0  # mm/s
THETA = math.radians(45.0)
END = 40.0 / math.sqrt(2.0)
LINE = {"feedrate": 3000.0, "acceleration": 1000.0, "settle_time": 0.3,
        "segments": [{"type": "line", "start": [0.0, 0.0], "end": [END, END]}]}
LINEAR = {"quantization": 0.0, "saturation": 1000.0}
KV = {a: AxisModel.from_lists(v["b"], v["a"], 3, 1e-3).velocity_gain for a, v in TABLE_A2.items()}


def _line_segment(results: dict) -> dict:
    return results["segments"][0]


def test_matched_p_has_no_steady_contour_error(tmp_path) -> None:
    run = run_job({"name": "matched", "program": LINE, "machine": LINEAR}, tmp_path / "run")
    assert run.code == 0, run.output
    segment = _line_segment(run.results)
    assert segment["steady_samples"] > 200
    assert segment["steady_max_um"] < 0.01  # um
    for axis, following in zip("xy", segment["steady_following_um"], strict=True):
        expected_um = V * math.sqrt(0.5) / 100.0 * 1e3  # v_axis / K with K = 100/s
        assert following == pytest.approx(expected_um, rel=0.01), axis


def test_equal_gains_match_the_analytic_errors_and_the_core(tmp_path) -> None:
    kp = 4.0
    run = run_job({"name": "equal", "program": LINE, "machine": LINEAR,
                   "gains": {"x": kp, "y": kp}}, tmp_path / "run", "--execution", "composed")
    assert run.code == 0, run.output
    segment = _line_segment(run.results)
    kx, ky = kp * KV["x"], kp * KV["y"]
    expected_um = V * math.sin(THETA) * math.cos(THETA) * abs(1 / ky - 1 / kx) * 1e3
    assert segment["steady_max_um"] == pytest.approx(expected_um, rel=0.01)
    fx, fy = segment["steady_following_um"]
    assert fx == pytest.approx(V * math.cos(THETA) / kx * 1e3, rel=0.01)
    assert fy == pytest.approx(V * math.sin(THETA) / ky * 1e3, rel=0.01)

    # The graph computes exactly what the ROS-free core computes, bit for bit.
    traj = sample_program(program_from_dict(LINE), dt=1e-3)
    chain = MeasurementChain(saturation=1000.0, quantization=0.0)
    machine = Machine({a: DiscreteAxis(v["b"], v["a"], 3) for a, v in TABLE_A2.items()},
                      chains=dict.fromkeys(TABLE_A2, chain), ts=1e-3)
    core = simulate({a: ProportionalLaw(kp) for a in TABLE_A2}, machine,
                    np.stack([traj.position, traj.velocity, traj.acceleration]))
    np.testing.assert_array_equal(run.trace()["measured"], core.measured)
