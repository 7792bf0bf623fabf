"""Matched P on the Table A.2 machine against the analytic steady-state errors (thesis ch. 3-4).

References: for a type-1 loop with loop gain K = Kp Kv, a ramp of slope v has the steady-state
following error e_ss = v/K exactly; a line at angle theta traced by two such axes has the
steady-state contour error v sin(theta) cos(theta) (1/K_y - 1/K_x).
"""

import math

import numpy as np
import pytest

from cnc_axis_control.closed_loop import simulate
from cnc_axis_control.gains import matched_gains
from cnc_axis_control.laws.p import ProportionalLaw
from cnc_axis_control.model import AxisModel
from cnc_common.table_a2 import TABLE_A2
from cnc_interpolator.contour import contour_error
from cnc_interpolator.standard_parts import line_program
from cnc_interpolator.trajectory import sample_program, steady_state_mask
from cnc_sim_plant.discrete import DiscreteAxis
from cnc_sim_plant.machine import Machine, MeasurementChain

MODELS = {a: AxisModel.from_lists(v["b"], v["a"], 3, 1e-3) for a, v in TABLE_A2.items()}
LINEAR = MeasurementChain(saturation=math.inf, quantization=0.0)


def _run_line(gains: dict[str, float], feed: float = 3000.0, angle: float = 45.0):
    program = line_program(angle, feed, length=40.0)
    traj = sample_program(program, dt=1e-3)
    machine = Machine({a: DiscreteAxis(v["b"], v["a"], 3) for a, v in TABLE_A2.items()},
                      chains=dict.fromkeys(TABLE_A2, LINEAR), ts=1e-3)
    reference = np.stack([traj.position, traj.velocity, traj.acceleration])
    run = simulate({a: ProportionalLaw(k) for a, k in gains.items()}, machine, reference)
    steady = steady_state_mask(traj, settle_time=0.3)
    return program, traj, run, steady


def test_matched_gains_give_no_steady_contour_error() -> None:
    program, _, run, steady = _run_line(matched_gains(MODELS))
    eps_um = contour_error(program.segments, run.measured[steady]) * 1e3
    assert eps_um.max() < 0.01  # um


def test_equal_gains_give_the_analytic_contour_and_following_errors() -> None:
    kp = 4.0  # V/mm on both axes
    program, traj, run, steady = _run_line({"x": kp, "y": kp})
    kx, ky = (kp * MODELS[a].velocity_gain for a in ("x", "y"))
    v = 3000.0 / 60.0
    theta = math.radians(45.0)
    expected = v * math.sin(theta) * math.cos(theta) * abs(1 / ky - 1 / kx)
    eps = contour_error(program.segments, run.measured[steady])
    np.testing.assert_allclose(eps, expected, rtol=0.01)
    following = (traj.position - run.measured)[steady]
    np.testing.assert_allclose(following[:, 0], v * math.cos(theta) / kx, rtol=0.01)
    np.testing.assert_allclose(following[:, 1], v * math.sin(theta) / ky, rtol=0.01)


@pytest.mark.parametrize("angle", [0.0, 30.0, 90.0])
def test_lines_end_where_they_should(angle: float) -> None:
    program, _, run, _ = _run_line(matched_gains(MODELS), angle=angle)
    end = np.array(program.end_point)
    assert np.abs(run.measured[-1] - end).max() < 1e-3  # mm: within 1 um after the hold
    assert np.isfinite(run.command).all()
