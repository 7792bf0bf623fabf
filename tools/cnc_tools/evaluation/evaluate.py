"""The evaluation matrix: every control law on every standard test, side by side.

``cnc evaluate`` runs, without ROS (``closed_loop.simulate`` performs exactly the per-sample
computation of the lockstep graph), the matrix

* tests: 45 deg and 30 deg lines (60 mm) at 1000/3000/6000 mm/min and circles of radius 10 mm
  at 1000/2000/4000 mm/min;
* conditions: (a) the linear Table A.2 plant with the exact model in the controller, no
  quantization or saturation; (b) the same plant with its gains off (+20 % on both axes,
  -20 % on both, +20 % on X and -20 % on Y) while the controllers keep the nominal model;
  (c) the physical drive with its default friction, a 1 µm encoder and the +-10 V DAC;
* laws: every registered law, with matched P gains (K = 100/s) and its defaults; the stiction
  law's d_b and u_max are measured first on the nominal physical plant with the procedures of
  :mod:`cnc_axis_control.procedures` (never tuned on the tests). One more row,
  ``stiction:torque_step``, runs the stiction law's torque_step variant with its constants
  from ``calibrate_torque_step`` on the same plant.

Figures per run: max, RMS and mean |contour error| (µm, measured positions against the exact
path, over the whole run), the steady-state max, the quadrant-glitch height of circles
(:mod:`cnc_interpolator.circular`: largest deviation from the circle's median radial error
within 20 deg after an axis reversal) and the peak |command| (V).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from cnc_axis_control.closed_loop import simulate
from cnc_axis_control.gains import matched_gains
from cnc_axis_control.laws.base import LawContext
from cnc_axis_control.laws.parameters import LawSettings
from cnc_axis_control.model import AxisModel
from cnc_axis_control.procedures import (
    SimulatedExperiment,
    calibrate_torque_step,
    calibrate_u_max,
    measure_breakaway,
)
from cnc_axis_control.registry import build_law, law_names
from cnc_axis_control.typed_settings import replace_values
from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY, TABLE_A2_TS
from cnc_interpolator.circular import circle_figures
from cnc_interpolator.contour import contour_error
from cnc_interpolator.geometry import Arc, Program
from cnc_interpolator.standard_parts import circle_program, line_program
from cnc_interpolator.trajectory import sample_program, steady_state_mask
from cnc_sim_plant.config import PHYSICAL_DEFAULTS
from cnc_sim_plant.discrete import DiscreteAxis
from cnc_sim_plant.machine import Machine, MeasurementChain
from cnc_sim_plant.physical_ros import axis_from_ros_parameters

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator, Mapping

    from cnc_sim_plant.dynamics import AxisDynamics

__all__ = ["CONDITIONS", "TESTS", "Case", "CaseResult", "evaluate"]

TS = TABLE_A2_TS
PREVIEW = 20
RADIUS = 10.0
LINE_LENGTH = 60.0  # mm: at 6000 mm/min this leaves 0.5 s of cruise for the steady state
MODELS = {a: AxisModel.from_lists(v["b"], v["a"], TABLE_A2_DELAY, TS) for a, v in TABLE_A2.items()}
KP = matched_gains(MODELS)
LINEAR_CHAIN = MeasurementChain(saturation=math.inf, quantization=0.0)
ENCODER_CHAIN = MeasurementChain(saturation=10.0, quantization=0.001)


@dataclass(frozen=True)
class Test:
    """One standard test contour."""

    name: str
    program: Program


@dataclass(frozen=True)
class Condition:
    """A plant condition: how the machine differs from the controllers' model."""

    name: str
    description: str
    physical: bool = False
    gain: tuple[float, float] = (1.0, 1.0)  # X, Y plant gain over the model


TESTS = tuple(
    [Test(f"line{a:.0f}@{f:.0f}", line_program(a, f, length=LINE_LENGTH)) for a in (45.0, 30.0)
     for f in (1000.0, 3000.0, 6000.0)]
    + [Test(f"circle@{f:.0f}", circle_program(RADIUS, f)) for f in (1000.0, 2000.0, 4000.0)]
)
CONDITIONS = (
    Condition("a", "linear Table A.2 plant, exact model, no quantization"),
    Condition("b+20", "linear plant, both axis gains +20 %", gain=(1.2, 1.2)),
    Condition("b-20", "linear plant, both axis gains -20 %", gain=(0.8, 0.8)),
    Condition("b+-20", "linear plant, X gain +20 %, Y gain -20 %", gain=(1.2, 0.8)),
    Condition("c", "physical drive, default friction, 1 um encoder, +-10 V", physical=True),
)


def machine_for(condition: Condition) -> Machine:
    """Return a fresh machine at rest for ``condition``."""
    models: dict[str, AxisDynamics] = {}
    for (axis, table), gain in zip(TABLE_A2.items(), condition.gain, strict=True):
        if condition.physical:
            values = {f"physical.{axis}.{k}": v for k, v in PHYSICAL_DEFAULTS[axis].items()}
            values[f"physical.{axis}.velocity_gain"] *= gain
            models[axis] = axis_from_ros_parameters(values, axis, sample_time=TS)
        else:
            models[axis] = DiscreteAxis([c * gain for c in table["b"]], table["a"],
                                        TABLE_A2_DELAY)
    chain = ENCODER_CHAIN if condition.physical else LINEAR_CHAIN
    return Machine(models, chains=dict.fromkeys(models, chain), ts=TS)


def base_contexts(extra: Mapping[str, Mapping[str, object]] | None = None
                  ) -> dict[str, LawContext]:
    """Law contexts per axis: default law settings, matched Kp, the nominal Table A.2 model.

    ``extra`` overrides law parameters per axis by name (``{"x": {"stiction.d_b": 1e-3}}``).
    """
    overrides = extra or {}
    settings = {a: replace_values(LawSettings(), {"kp": KP[a], **overrides.get(a, {})})
                for a in MODELS}
    return {a: LawContext(a, TS, settings[a], MODELS[a], PREVIEW) for a in MODELS}


VARIANT_ROWS = {"stiction:torque_step": "stiction"}
"""Extra rows: a law run with one of its variants (label: law)."""


def measured_stiction_params() -> dict[str, dict[str, dict[str, float | str]]]:
    """Stiction parameters per row label and axis, measured on the nominal physical plant.

    ``stiction``: d_b and u_max (§5.3-5.4); ``stiction:torque_step``: d_b and the torque-step
    constants of :func:`~cnc_axis_control.procedures.calibrate_torque_step`.
    """
    experiment = SimulatedExperiment(lambda: machine_for(CONDITIONS[-1]), base_contexts())
    breakaway = measure_breakaway(experiment, KP)
    u_max = calibrate_u_max(experiment, KP, MODELS, breakaway.d_b)
    steps = calibrate_torque_step(experiment, KP, MODELS, breakaway.d_b)
    return {
        "stiction": {a: {"stiction.d_b": breakaway.d_b[a], "stiction.u_max": u_max[a]}
                     for a in MODELS},
        "stiction:torque_step": {a: {"stiction.d_b": breakaway.d_b[a], **steps.params(a)}
                                 for a in MODELS},
    }


@dataclass(frozen=True)
class Case:
    """One cell of the matrix."""

    law: str
    test: Test
    condition: Condition


@dataclass(frozen=True)
class CaseResult:
    """Figures of one case (µm, V); NaN where a figure does not apply."""

    law: str
    test: str
    condition: str
    max_um: float
    rms_um: float
    mean_abs_um: float
    steady_max_um: float
    glitch_um: float
    peak_command_v: float
    angle_deg: np.ndarray
    contour_um: np.ndarray
    radial_um: np.ndarray

    def row(self) -> dict[str, Any]:
        """The scalar figures, for tables and JSON."""
        return {k: v for k, v in dataclasses.asdict(self).items()
                if not isinstance(v, np.ndarray)}


def run_case(case: Case, contexts: Mapping[str, LawContext]) -> CaseResult:
    """Simulate one case (row label ``case.law``) and compute its figures."""
    traj = sample_program(case.test.program, dt=TS)
    law = VARIANT_ROWS.get(case.law, case.law)
    laws = {a: build_law(law, c) for a, c in contexts.items()}
    run = simulate(laws, machine_for(case.condition),
                   np.stack([traj.position, traj.velocity, traj.acceleration]), preview=PREVIEW)
    error_um = contour_error(case.test.program.segments, run.measured) * 1e3
    steady = steady_state_mask(traj, settle_time=0.2)
    segment = case.test.program.segments[0]
    angle = radial = np.empty(0)
    glitch = math.nan
    if isinstance(segment, Arc):
        on_arc = traj.segment == 0
        figures = circle_figures(segment, run.measured[on_arc])
        angle, radial, glitch = figures.angle_deg, figures.radial_um, figures.max_glitch_um
    return CaseResult(
        case.law, case.test.name, case.condition.name, float(error_um.max()),
        float(np.sqrt(np.mean(error_um**2))), float(np.mean(error_um)),
        float(error_um[steady].max()) if steady.any() else math.nan, glitch,
        float(np.abs(run.command).max()), angle, error_um[traj.segment == 0], radial)


def row_labels(laws: tuple[str, ...] | None = None) -> list[str]:
    """The rows: ``laws`` (default every registered law), each followed by its variant rows."""
    labels = []
    for law in laws or law_names():
        labels.append(law)
        labels += [label for label, of in VARIANT_ROWS.items() if of == law]
    return labels


def cases(laws: tuple[str, ...] | None = None) -> Iterator[Case]:
    """Every case of the matrix, condition by condition (``Case.law`` is the row label)."""
    for condition in CONDITIONS:
        for test in TESTS:
            for label in row_labels(laws):
                yield Case(label, test, condition)


def evaluate(*, laws: tuple[str, ...] | None = None,
             progress: Callable[[int, int], None] | None = None) -> list[CaseResult]:
    """Run the whole matrix; ``progress(done, total)`` is called after each case."""
    measured = measured_stiction_params()
    default = base_contexts(measured["stiction"])
    contexts = {label: base_contexts(measured[label]) for label in VARIANT_ROWS}
    todo = list(cases(laws))
    results = []
    for i, case in enumerate(todo):
        results.append(run_case(case, contexts.get(case.law, default)))
        if progress is not None:
            progress(i + 1, len(todo))
    return results
