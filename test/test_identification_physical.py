"""Closed-loop identification of the physical drive model (physical-plant acceptance).

The experiment of Appendix A (P loop with Kp = 1 V/mm, PRBS 9 bits, clock divider 2 on the
reference, 0.2 µm noise, 1 µm encoder) runs on ``PhysicalAxis`` through the ROS-free loop; the
reference is the frequency response of the drive's exact sampled linearization (friction off).

Measured: without friction the identified model is within 0.8 % up to 50 Hz. With the default
friction a ±0.1 mm PRBS (the thesis's amplitude) gives 15-19 %: the axis sticks at many of the
PRBS's small reversals, which the linear model cannot describe. A ±0.5 mm PRBS keeps the axis
moving long enough and gives 3-4 %, inside the 5 % of the acceptance.

The planner's default experiment (``cnc identify --accuracy 1%`` with ±2 mm travel, 1 mm
following error, ±10 V, planned on Table A.2 at 0.2 µm) uses the largest amplitude those
limits admit (about ±0.5 mm, the friction-robust excitation) and the matched identification
gain Kp = 4.28 V/mm. KNOWN FAILURE (open): on the physical drive that gain gives a
model 50-130 % off the linearization up to 50 Hz, with or without friction (measured: kp 4.28
without refinement 52-56 %, with it 114-137 %; kp 2: 15 % / 69 %; kp 1 at ±0.5 mm: 3.9 % /
4.6 %), so the high-gain closed loop shows dynamics the (nA, nB) = (2, 2) structure does not
describe; the planner needs the identification gain limited (or the structure raised) for
this drive. The test below is a strict xfail until then.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cnc_axis_control.closed_loop import simulate
from cnc_axis_control.laws.p import ProportionalLaw
from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY
from cnc_identification import RSTController, identify_axis, prbs
from cnc_identification.planner import Design, PlanLimits, Prior, plan_experiment
from cnc_sim_plant.config import PHYSICAL_DEFAULTS
from cnc_sim_plant.machine import Machine, MeasurementChain
from cnc_sim_plant.physical import PhysicalAxis
from cnc_sim_plant.physical_linear import frequency_response
from cnc_sim_plant.physical_ros import params_from_ros_parameters

TS = 1e-3
FREQS = np.linspace(0.5, 50.0, 200)  # Hz


def _planned() -> Design:
    """The planner's experiment for 1 % (the acceptance limits, Table A.2 priors, 0.2 um)."""
    priors = {a: Prior.from_model(v["a"], v["b"], TABLE_A2_DELAY) for a, v in TABLE_A2.items()}
    limits = PlanLimits(max_excursion=2.0, max_following_error=1.0, max_command=10.0)
    return plan_experiment(priors, accuracy=0.01, noise_std=0.0002, limits=limits).design


def _identify(axis: str, *, friction: bool, amplitude: float,
              design: Design | None = None) -> float:
    """Return the worst relative frequency-response error of the identified model to 50 Hz."""
    values = {f"physical.{axis}.{k}": v for k, v in PHYSICAL_DEFAULTS[axis].items()}
    params = params_from_ros_parameters(values, axis)
    if not friction:
        params = dataclasses.replace(params, friction=None)
    chain = MeasurementChain(quantization=0.001, noise_std=0.0002, seed=1)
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
    linear = frequency_response(dataclasses.replace(params, friction=None), TS, FREQS)
    return float(np.max(np.abs(result.model.frequency_response(FREQS) - linear)
                        / np.abs(linear)))


@pytest.mark.parametrize("axis", ["x", "y"])
def test_identified_physical_drive_matches_its_linearization(axis: str) -> None:
    assert _identify(axis, friction=False, amplitude=0.1) < 0.01
    large = _identify(axis, friction=True, amplitude=0.5)
    assert large < 0.05
    # Friction biases the small-amplitude experiment (documented above).
    assert _identify(axis, friction=True, amplitude=0.1) > large


@pytest.mark.xfail(strict=True, reason="open: the matched identification gain of the plan "
                   "does not suit the physical drive's (2, 2) model (see the module docstring)")
@pytest.mark.parametrize("axis", ["x", "y"])
def test_the_planned_experiment_is_friction_robust(axis: str) -> None:
    design = _planned()
    assert design.amplitude >= 0.45  # the largest amplitude the following-error limit admits
    error = _identify(axis, friction=True, amplitude=design.amplitude, design=design)
    print(f"axis {axis}: planned {design}, max |G_hat - G|/|G| to 50 Hz = {100 * error:.2f} %")
    assert error < 0.05
