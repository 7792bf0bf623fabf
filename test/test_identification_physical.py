"""Closed-loop identification of the physical drive model (physical-plant acceptance).

The experiments run on ``PhysicalAxis`` (0.2 µm noise, 1 µm encoder) through the ROS-free
loop; the reference is the frequency response of the drive's exact sampled linearization
(friction and torque limit off), up to 50 Hz.

Thesis experiment (Kp = 1 V/mm, PRBS n = 9, p = 2, N = 4000): without friction the model is
within 0.8 %. With the default friction a ±0.1 mm PRBS gives 15-19 % (the axis sticks at
many of the PRBS's small reversals); ±0.5 mm gives 3-4 %.

Planned experiment (``cnc identify --accuracy``). The matched identification gain the
planner chose before (Kp = 4.28 V/mm at ±0.5 mm) gave 52-137 %, with or without friction.
Why, measured (see :mod:`cnc_identification.planner`):

* not the (2, 2) structure: its best output-error fit to the order-4 linearization in that
  loop is within 0.14-0.35 % for every Kp from 0.5 to 4.28 V/mm (tested below);
* the drive's torque limit: PRBS steps of 2 Kp a = 4.3 V ask the velocity PI for about three
  times its 3.9 N m; the drive follows a command step linearly only up to 1.39 V (X) and
  1.17 V (Y). ``cnc identify`` now plans the physical drive with that linear range (90 % of
  it) and the friction floors (±0.45 mm, PRBS clock >= 2 samples);
* and, once the record is linear, the delay search: no delay passes the whiteness test on
  such an informative record, and the fallback ranking picked d = 4 (6-8 % off); with the
  refinement the delay now goes to the smallest output-error residual.

With these limits a 1 % request is refused on the physical drive (the command-step limit
keeps the amplitude at ±0.48 mm with Kp = 1.07 V/mm; the best within 60 s is about 1.6 %),
and the plan's experiments are within 5 %: the 5 % plan (6.7 s per axis) and the best
reachable 1 % plan (60 s per axis, run with CNC_SLOW_TESTS=1), both 3-4.2 %; what remains is
the friction bias.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import TYPE_CHECKING

import numpy as np
import pytest
from scipy import signal

from cnc_axis_control.closed_loop import simulate
from cnc_axis_control.laws.p import ProportionalLaw
from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY
from cnc_identification import RSTController, identify_axis, prbs
from cnc_identification.output_error import refine_output_error
from cnc_identification.planner import Design, Plan, PlanLimits, Prior, plan_experiment
from cnc_sim_plant.config import PHYSICAL_DEFAULTS
from cnc_sim_plant.machine import Machine, MeasurementChain
from cnc_sim_plant.physical import PhysicalAxis
from cnc_sim_plant.physical_linear import frequency_response, linear_discrete_model
from cnc_sim_plant.physical_ros import params_from_ros_parameters
from cnc_tools.jobs.identify import IdentifyOptions, plan_overrides

pytestmark = pytest.mark.ros_free

if TYPE_CHECKING:
    from cnc_sim_plant.physical_params import PhysicalAxisParams

TS = 1e-3
FREQS = np.linspace(0.5, 50.0, 200)  # Hz
NOISE = 0.0002  # mm
SLOW = os.environ.get("CNC_SLOW_TESTS") == "1"


def _params(axis: str, *, friction: bool = True) -> PhysicalAxisParams:
    values = {f"physical.{axis}.{k}": v for k, v in PHYSICAL_DEFAULTS[axis].items()}
    params = params_from_ros_parameters(values, axis)
    return params if friction else dataclasses.replace(params, friction=None)


def _linear(params: PhysicalAxisParams) -> np.ndarray:
    """The drive's exact sampled linearization (no friction, no torque limit) at FREQS."""
    return frequency_response(dataclasses.replace(params, friction=None,
                                                  torque_limit=math.inf), TS, FREQS)


def _planned(accuracy: float, *, following_error: float = 1.0) -> Plan:
    """The plan of ``cnc identify --accuracy`` on the physical drive (the CLI's own path).

    The acceptance's limits: ±2 mm travel, ±10 V (the node's defaults) and 1 mm following
    error (``--max-following-error 1``; the node's default is 0.5 mm).
    """
    options = IdentifyOptions(machine={"model": "physical", "noise_std": NOISE},
                              identification={"limits.max_following_error": following_error})
    plan, _ = plan_overrides(options, accuracy)
    return plan


def _identify(axis: str, *, friction: bool, amplitude: float,
              design: Design | None = None) -> float:
    """Return the worst relative frequency-response error of the identified model to 50 Hz."""
    params = _params(axis, friction=friction)
    chain = MeasurementChain(quantization=0.001, noise_std=NOISE, seed=1)
    machine = Machine({axis: PhysicalAxis(params, sample_time=TS)}, chains={axis: chain}, ts=TS)
    d = design or Design(1.0, 9, 2, amplitude, 4000)
    r = np.concatenate([np.zeros(200), prbs(d.bits, divider=d.divider, amplitude=d.amplitude,
                                            length=d.length)])
    reference = np.zeros((3, r.size, 1))
    reference[0, :, 0] = r
    run = simulate({axis: ProportionalLaw(d.kp)}, machine, reference, preview=0)
    result = identify_axis(run.command[200:, 0], run.measured[200:, 0], ts=TS,
                           reference=r[200:], controller=RSTController.proportional(d.kp),
                           refine=design is not None)
    linear = _linear(params)
    return float(np.max(np.abs(result.model.frequency_response(FREQS) - linear)
                        / np.abs(linear)))


@pytest.mark.parametrize("axis", ["x", "y"])
def test_identified_physical_drive_matches_its_linearization(axis: str) -> None:
    assert _identify(axis, friction=False, amplitude=0.1) < 0.01
    large = _identify(axis, friction=True, amplitude=0.5)
    assert large < 0.05
    # Friction biases the small-amplitude experiment (documented above).
    assert _identify(axis, friction=True, amplitude=0.1) > large


@pytest.mark.parametrize("axis", ["x", "y"])
def test_the_two_two_structure_fits_the_drive_in_a_high_gain_loop(axis: str) -> None:
    """Noise-free output-error fit of (2, 2), d = 3 to the linear drive in the P loop."""
    params = _params(axis, friction=False)
    b, a = linear_discrete_model(params, TS)  # the order-4 linearization (scipy ss2tf)
    prior = Prior.from_model(TABLE_A2[axis]["a"], TABLE_A2[axis]["b"], TABLE_A2_DELAY)
    for kp in (1.0, 4.28):
        r = prbs(8, divider=1, amplitude=0.5, length=6000)
        size = max(a.size, b.size)
        num = np.pad(kp * b, (0, size - b.size))
        y = signal.lfilter(num, np.pad(a, (0, size - a.size)) + num, r)
        u = kp * (r - y)
        fit = refine_output_error(prior.theta, u, y, n_a=2, delay=TABLE_A2_DELAY,
                                  iterations=50)
        theta = np.asarray(fit.theta)
        _, model = signal.freqz(np.concatenate([np.zeros(TABLE_A2_DELAY), theta[2:]]),
                                np.convolve(np.concatenate([[1.0], theta[:2]]), [1.0, -1.0]),
                                worN=FREQS, fs=1.0 / TS)
        linear = _linear(params)
        error = float(np.max(np.abs(model - linear) / np.abs(linear)))
        print(f"axis {axis}: kp {kp}: structure error of (2, 2) {100 * error:.3f} %")
        assert error < 0.005  # far below the 52-137 % the old plan gave


def test_the_plan_keeps_the_drive_linear_and_refuses_one_percent() -> None:
    plan = _planned(0.01)
    print("\n".join(plan.lines()))
    assert not plan.feasible
    assert "drive's linear range" in plan.reason
    assert "best is" in plan.reason
    d = plan.design
    for axis in ("x", "y"):
        p = _params(axis)
        onset = p.torque_limit / (p.setpoint_weight * p.velocity_kp * p.velocity_gain)
        assert 2.0 * d.kp * d.amplitude < onset  # every PRBS step within the torque limit
    assert d.amplitude >= 0.45
    assert d.divider >= 2
    # The reversal-free velocity offset would need far more than the 2 mm of travel.
    assert min(plan.reversal_free_travel.values()) > 100.0 * plan.max_excursion
    # Without the drive's limits (a linear plant) the same request is feasible.
    priors = {a: Prior.from_model(v["a"], v["b"], TABLE_A2_DELAY) for a, v in TABLE_A2.items()}
    assert plan_experiment(priors, accuracy=0.01, noise_std=NOISE,
                           limits=PlanLimits()).feasible


def test_the_friction_floor_refuses_the_default_following_error_limit() -> None:
    """0.5 mm of following error allows ±0.25 mm, below the drive's friction floor."""
    with pytest.raises(ValueError, match=r"following error limit allows at most \+-0\.2497 "
                       r"mm .*below the friction floor 0\.45 mm"):
        _planned(0.05, following_error=0.5)


@pytest.mark.parametrize("axis", ["x", "y"])
def test_the_planned_experiment_is_within_five_percent(axis: str) -> None:
    plan = _planned(0.05)
    assert plan.feasible
    error = _identify(axis, friction=True, amplitude=plan.design.amplitude, design=plan.design)
    print(f"axis {axis}: planned {plan.design}, max |G_hat - G|/|G| to 50 Hz "
          f"= {100 * error:.2f} %")
    assert error < 0.05


@pytest.mark.skipif(not SLOW, reason="60 s of experiment per axis (set CNC_SLOW_TESTS=1)")
@pytest.mark.parametrize("axis", ["x", "y"])
def test_the_best_reachable_one_percent_plan_is_within_five_percent(axis: str) -> None:
    plan = _planned(0.01)
    error = _identify(axis, friction=True, amplitude=plan.design.amplitude, design=plan.design)
    print(f"axis {axis}: best reachable {plan.design}, max |G_hat - G|/|G| to 50 Hz "
          f"= {100 * error:.2f} %")
    assert error < 0.05
