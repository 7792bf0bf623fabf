"""Identified physical-drive models in the model-based laws (ROS-free closed loop).

The drive of ``model: physical`` (default friction, 1 µm encoder, ±10 V) is identified with
the experiment ``cnc identify --accuracy 5% --max-following-error 1`` plans for it
(:mod:`test_identification_physical`), the models go into ZPETC and TSEEC, and the 10 mm
circle at 2000 mm/min runs on the same drive, through ``cnc evaluate``'s own case runner.
Reference: the same laws with the drive's exact sampled linearization as their model
(``linear_discrete_model``, order 4). Acceptance: the identified models' maximum contour
error within 1.2 times the linearization's (and the rms too: on this drive the maximum is
the friction's quadrant glitch, 5.5 µm for ZPETC and TSEEC alike). The same acceptance on
the graph, with the models pushed into live axis nodes: ``test_graph_identification``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np
import pytest
from test_identification_physical import NOISE, TS, _params

from cnc_axis_control.closed_loop import simulate
from cnc_axis_control.laws.p import ProportionalLaw
from cnc_axis_control.model import AxisModel
from cnc_identification import RSTController, identify_axis, prbs
from cnc_sim_plant.machine import Machine, MeasurementChain
from cnc_sim_plant.physical import PhysicalAxis
from cnc_sim_plant.physical_linear import linear_discrete_model
from cnc_tools.evaluation.evaluate import (
    CONDITIONS,
    TESTS,
    Case,
    base_contexts,
    run_case,
)
from cnc_tools.jobs.identify import IdentifyOptions, plan_overrides

pytestmark = pytest.mark.ros_free

if TYPE_CHECKING:
    from cnc_axis_control.laws.base import LawContext

LAWS = ("zpetc", "tseec")


def _identified(axis: str) -> AxisModel:
    options = IdentifyOptions(machine={"model": "physical", "noise_std": NOISE},
                              identification={"limits.max_following_error": 1.0})
    d = plan_overrides(options, 0.05)[0].design
    chain = MeasurementChain(quantization=0.001, noise_std=NOISE, seed=3)
    machine = Machine({axis: PhysicalAxis(_params(axis), sample_time=TS)},
                      chains={axis: chain}, ts=TS)
    r = np.concatenate([np.zeros(200), prbs(d.bits, divider=d.divider,
                                            amplitude=d.amplitude, length=d.length)])
    reference = np.zeros((3, r.size, 1))
    reference[0, :, 0] = r
    run = simulate({axis: ProportionalLaw(d.kp)}, machine, reference, preview=0)
    model = identify_axis(run.command[200:, 0], run.measured[200:, 0], ts=TS,
                          reference=r[200:], controller=RSTController.proportional(d.kp),
                          refine=True).model
    return AxisModel.from_lists(model.b, model.a, model.delay, TS)


def _linearization(axis: str) -> AxisModel:
    params = dataclasses.replace(_params(axis), friction=None, torque_limit=math.inf)
    b, a = linear_discrete_model(params, TS)
    delay = int(np.argmax(np.abs(b) > 0.0))
    return AxisModel.from_lists(np.trim_zeros(b[delay:], "b"), a, delay, TS)


def _with_models(models: dict[str, AxisModel]) -> dict[str, LawContext]:
    return {a: dataclasses.replace(c, model=models[a]) for a, c in base_contexts().items()}


@pytest.fixture(scope="module")
def contexts() -> dict[str, dict[str, LawContext]]:
    return {"identified": _with_models({a: _identified(a) for a in ("x", "y")}),
            "linearization": _with_models({a: _linearization(a) for a in ("x", "y")})}


@pytest.mark.parametrize("law", LAWS)
def test_identified_models_contour_within_1_2_of_the_linearization(law, contexts):
    [circle] = [t for t in TESTS if t.name == "circle@2000"]
    [physical] = [c for c in CONDITIONS if c.physical]
    runs = {name: run_case(Case(law, circle, physical), ctx) for name, ctx in contexts.items()}
    ident, lin = runs["identified"], runs["linearization"]
    print(f"\n{law} on the physical drive, 10 mm circle at 2000 mm/min, contour error: "
          f"identified max {ident.max_um:.3f} rms {ident.rms_um:.3f} um, linearization max "
          f"{lin.max_um:.3f} rms {lin.rms_um:.3f} um")
    assert ident.max_um <= 1.2 * lin.max_um
    # The maximum is the friction's quadrant glitch, nearly the same for every law; the rms
    # shows the model's part.
    assert ident.rms_um <= 1.2 * lin.rms_um
