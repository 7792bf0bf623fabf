"""``cnc identify``: closed-loop identification of the machine axes (thesis Appendix A).

Starts the graph through the launcher: the simulated machine (config/machine.yaml with the
``--machine`` overrides, e.g. ``{model: physical}`` for the physical drive; left out with
``--external-plant`` to identify any running plant node), one axis node per machine axis
running ``controller: p`` with Kp = 1 V/mm (R = S = T = 1), and the identification node, which
excites the axes one after the other with the PRBS and identifies them. Prints per axis the
Tables A.1 (per method R(0) and max |R_N|) and A.2 (the selected model) and keeps in the run
folder (``results/identify-<time>/`` or ``--out``):

* ``params.yaml`` -- the graph's parameters;
* ``identification.json`` -- per axis the model JSON, every candidate's validation figures,
  the experiment and the push outcome;
* ``identified_params.yaml`` -- the models as a ROS params file for the axis nodes
  (``axis_<name>: ros__parameters: {model.b, model.a, model.delay}``);
* ``records.npz`` -- u, y and r of every axis's PRBS window;
* ``tables.txt`` -- what was printed.

``--accuracy 1%`` plans the experiment first (:mod:`cnc_identification.planner`: the shortest
experiment whose Cramér-Rao bound meets the request on every axis, computed on the axes'
configured models or Table A.2, with the plant's noise level and the identification limits;
on the physical drive (``model: physical``) also with the drive's linear range and friction
floors, :func:`drive_limits`),
runs it with the output-error refinement and reports each coefficient ± 3σ; ``--plan-only``
prints the plan and its predicted standard deviations and starts nothing; ``--preset
thesis`` is the experiment of the thesis (Kp = 1 V/mm, n = 9, p = 2, ±0.1 mm, N = 4000).

A bad request (e.g. an amplitude beyond the safety limits) is rejected before the graph
starts; a bad experiment (aborted, or the core rejects the record) prints one ``error:`` line
per axis and exits with status 1.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from yaml import YAMLError

from cnc_common import yaml_io
from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY
from cnc_identification.config import defaults, settings_from_values
from cnc_identification.plan import ExperimentPlan
from cnc_identification.planner import PRESETS, Design, Plan, PlanLimits, Prior, plan_experiment
from cnc_identification.report import format_tables
from cnc_sim_plant.config import PHYSICAL_DEFAULTS
from cnc_sim_plant.physical_ros import params_from_ros_parameters
from cnc_tools.launching.launcher import EXECUTIONS, launch
from cnc_tools.launching.scenario import (
    CONFIG,
    ScenarioError,
    build_graph,
    checked_parameters,
    config_parameters,
    write_params_file,
)
from cnc_tools.launching.workspace import ROOT

if TYPE_CHECKING:
    from pathlib import Path

__all__ = ["IdentifyOptions", "drive_command_step", "drive_limits", "identification_parameters",
           "parse_accuracy", "parse_machine", "plan_overrides", "preset_overrides", "report_text",
           "run_identification"]

RESULTS_FILE = "identification.json"
#: Fraction of the physical drive's torque limit a planned command step may ask for at once
#: (the drive already holds some torque when a step arrives; measured on the frictionless
#: Y drive, whose computed onset is 1.17 V: 0.1 % at 1.03 V, 7.7 % at 1.2 V).
LINEAR_RANGE_MARGIN = 0.9
#: Friction floors of the physical drive's plan (measured on it, Kp = 1 V/mm, against its
#: linearization to 50 Hz: ±0.1 mm 15-19 %, ±0.5 mm 3-4.6 % with the PRBS clocked every
#: 2 or 3 samples, 4.2-6.5 % clocked every sample).
FRICTION_MIN_AMPLITUDE = 0.45  # mm
FRICTION_MIN_DIVIDER = 2


@dataclass(frozen=True)
class IdentifyOptions:
    """What ``cnc identify`` was asked for; None keeps the configured value.

    Attributes:
        axes: Axes to identify, in order (None: every machine axis).
        machine: Overrides of plant parameters (noise_std, quantization, seed, ...).
        identification: Overrides of identification-node parameters (prbs.*, limits.*, ...).
        push: Push the models into the running axis nodes.
        execution: isolated | composed.
        mode: lockstep | realtime.
        external_plant: Do not start the simulated machine (a plant is already running).
    """

    axes: tuple[str, ...] | None = None
    machine: Mapping[str, Any] = field(default_factory=dict)
    identification: Mapping[str, Any] = field(default_factory=dict)
    push: bool = False
    execution: str = "isolated"
    mode: str = "lockstep"
    external_plant: bool = False


def identification_parameters(options: IdentifyOptions, run_dir: Path
                              ) -> dict[str, dict[str, Any]]:
    """Return every node's parameters (flat names) of the identification graph.

    Raises:
        ValueError: an unknown axis, a bad override or an inadmissible experiment (checked
            here with the core, before any process starts).
    """
    if options.execution not in EXECUTIONS:
        raise ScenarioError(f"execution={options.execution!r} is not one of "
                            f"{', '.join(EXECUTIONS)}")
    plant = config_parameters(CONFIG / "machine.yaml", "plant") | dict(options.machine)
    plant["mode"] = options.mode
    axes = [str(a) for a in plant["axes"]]
    identify = list(options.axes or axes)
    ident = dict(options.identification)
    unknown = sorted(set(ident) - set(defaults()))
    if unknown:
        raise ScenarioError(f"unknown identification parameters {unknown}")
    for name, value in ident.items():  # 1 for a double parameter is 1.0 (ROS types strictly)
        if isinstance(defaults()[name], float) and isinstance(value, int) and \
                not isinstance(value, bool):
            ident[name] = float(value)
    ident |= {"axes": axes, "identify": identify, "ts": plant["ts"], "push": options.push,
              "output_dir": str(run_dir)}
    values = defaults() | ident
    settings, _ = settings_from_values(values)  # raises on an inadmissible experiment
    ExperimentPlan(axes, identify, settings)  # raises on unknown or repeated axes
    controllers = CONFIG / "controllers.yaml"
    params: dict[str, dict[str, Any]] = {}
    if not options.external_plant:
        plant["min_subscribers"] = len(axes) + 1  # the axes and the identification node
        params["plant"] = plant
    for axis in axes:
        params[f"axis_{axis}"] = config_parameters(controllers, f"axis_{axis}") | {
            "axis": axis, "ts": plant["ts"], "controller": "p", "kp": float(values["kp"])}
    params["identification"] = ident
    return checked_parameters(params)


def report_text(document: Mapping[str, Any], *, planned_noise: float | None = None
                ) -> tuple[str, list[str]]:
    """Return the tables of the identified axes and one error line per problem.

    Args:
        document: The results file.
        planned_noise: σ the experiment was planned with [mm] (None: not planned); each
            axis's noise measured at standstill is compared with it (the bound scales
            with σ).
    """
    tables, errors = [], []
    for axis, status in document["axes"].items():
        if status["status"] == "identified":
            tables.append(format_tables(axis, status["summary"]))
        measured = status.get("standstill_noise_mm")
        if measured is not None:
            line = f"  axis {axis}: noise at standstill {1e3 * measured:.3g} um"
            if planned_noise:
                line += (f" (planned with {1e3 * planned_noise:.3g} um: the predicted "
                         f"standard deviations scale by {measured / planned_noise:.3g})")
            tables.append(line)
        if status["error"]:
            errors.append(str(status["error"]))
        push = status.get("push")
        if push and push["accepted"]:
            tables.append(f"  model pushed into /{push['node'].lstrip('/')} "
                          "(model.b, model.a, model.delay)")
    abort = document.get("abort")
    if abort and abort["message"] not in errors:
        errors.insert(0, str(abort["message"]))
    return "\n".join(tables), errors


def run_identification(options: IdentifyOptions, *, out: Path | None = None
                       ) -> tuple[int, Path]:
    """Run the identification graph; print the tables; return (exit code, run folder)."""
    run_dir = out or ROOT / "results" / f"identify-{time.strftime('%Y%m%d-%H%M%S')}"
    run_dir.mkdir(parents=True, exist_ok=True)
    params = identification_parameters(options, run_dir)
    params_file = write_params_file(params, run_dir / "params.yaml")
    code = launch(build_graph(params, params_file), execution=options.execution,
                  workdir=run_dir)
    results = run_dir / RESULTS_FILE
    if not results.is_file():
        print(f"error: the identification graph ended (exit code {code}) without writing "
              f"{results}; see the messages above", flush=True)
        return code or 1, run_dir
    tables, errors = report_text(json.loads(results.read_text()),
                                 planned_noise=_planned_noise(options))
    (run_dir / "tables.txt").write_text(tables + "\n" + "".join(f"error: {e}\n"
                                                                for e in errors))
    if tables:
        print(tables, flush=True)
    for error in errors:
        print(f"error: {error}", flush=True)
    if not errors and code == 0:
        print(f"models: {results}\nparams: {run_dir / 'identified_params.yaml'}", flush=True)
        return 0, run_dir
    return code or 1, run_dir


def _planned_noise(options: IdentifyOptions) -> float | None:
    """σ a planned experiment assumed (the plant's noise_std; None: not planned)."""
    if not options.identification.get("estimate.refine"):
        return None
    plant = config_parameters(CONFIG / "machine.yaml", "plant") | dict(options.machine)
    noise = float(plant.get("noise_std", 0.0))
    return noise if noise > 0.0 else None


def parse_accuracy(text: str) -> float:
    """``"1%"`` -> 0.01, ``"0.5 %"`` -> 0.005 (a bare number is a percentage too).

    Raises:
        ScenarioError: not a number, or outside (0, 100) %.
    """
    word = text.strip().removesuffix("%").strip()
    try:
        value = float(word) / 100.0
    except ValueError:
        raise ScenarioError(f"--accuracy {text!r} must be a percentage, e.g. 1%") from None
    if not 0.0 < value < 1.0:
        raise ScenarioError(f"--accuracy {text!r} must be between 0 and 100 %")
    return value


def _priors(axes: Sequence[str]) -> dict[str, Prior]:
    """Prior model per axis: the axis node's configured model.*, else Table A.2."""
    out = {}
    for axis in axes:
        values = config_parameters(CONFIG / "controllers.yaml", f"axis_{axis}")
        if all(f"model.{k}" in values for k in ("a", "b", "delay")):
            a, b, delay = values["model.a"], values["model.b"], int(values["model.delay"])
        elif axis in TABLE_A2:
            a, b, delay = TABLE_A2[axis]["a"], TABLE_A2[axis]["b"], TABLE_A2_DELAY
        else:
            raise ScenarioError(f"axis {axis}: no model.* configured and not in Table A.2; "
                                "the planner needs a prior model")
        out[axis] = Prior.from_model(a, b, delay)
    return out


def plan_overrides(options: IdentifyOptions, accuracy: float, *, max_duration: float = 60.0
                   ) -> tuple[Plan, dict[str, Any]]:
    """Plan the experiment for ``accuracy`` and return it with its parameter overrides.

    The noise is the plant's ``noise_std`` (``--noise``); the limits are the identification
    node's ``limits.*`` (defaults, or ``--max-*``) and the machine's (:func:`drive_limits`).

    Raises:
        ScenarioError: a bad machine override, no noise level or no prior model.
        ValueError: the planner's errors (they name value and limit).
    """
    plant = config_parameters(CONFIG / "machine.yaml", "plant") | dict(options.machine)
    checked_parameters({"plant": plant})  # a misspelt --machine key must not plan silently
    noise = float(plant.get("noise_std", 0.0))
    if not noise > 0.0:
        raise ScenarioError("--accuracy needs the measurement noise: give --noise MM "
                            "(the plant's noise_std is 0)")
    axes = list(options.axes or [str(a) for a in plant["axes"]])
    values = defaults() | dict(options.identification)
    limits = PlanLimits(max_excursion=float(values["limits.max_excursion"]),
                        max_following_error=float(values["limits.max_following_error"]),
                        max_command=float(values["limits.max_command"]),
                        max_duration=max_duration, **drive_limits(plant, axes))
    plan = plan_experiment(_priors(axes), accuracy=accuracy, noise_std=noise, limits=limits)
    return plan, _design_overrides(plan.design) | {"estimate.refine": True}


def drive_command_step(values: Mapping[str, Any], axis: str) -> float:
    r"""Largest command step [V] the physical drive of ``axis`` follows linearly.

    A step :math:`\Delta u` of the command asks the drive's velocity PI at once for the
    torque :math:`\beta K_{p,v} g\, \Delta u` (setpoint weight, proportional gain, velocity
    per volt); beyond the torque limit the drive saturates. Returns
    :data:`LINEAR_RANGE_MARGIN` times :math:`T_{max} / (\beta K_{p,v} g)` (1.25 V on X,
    1.05 V on Y with the default drive).

    Args:
        values: Plant parameters (``physical.<axis>.*``; missing ones take the defaults).
        axis: The axis.
    """
    defaults_ = {f"physical.{axis}.{k}": v
                 for k, v in PHYSICAL_DEFAULTS.get(axis, PHYSICAL_DEFAULTS["x"]).items()}
    params = params_from_ros_parameters(defaults_ | dict(values), axis)
    per_volt = params.setpoint_weight * params.velocity_kp * params.velocity_gain
    return LINEAR_RANGE_MARGIN * params.torque_limit / per_volt


def drive_limits(plant: Mapping[str, Any], axes: Sequence[str]) -> dict[str, Any]:
    """Plan limits the machine adds: on the physical drive its linear range and friction.

    Returns:
        PlanLimits fields (``max_command_step``, ``min_amplitude``, ``min_divider``); empty
        for a linear model.
    """
    if plant.get("model") != "physical":
        return {}
    out: dict[str, Any] = {"max_command_step": min(drive_command_step(plant, a) for a in axes)}
    defaults_ = PHYSICAL_DEFAULTS["x"]
    frictional = any(float(plant.get(f"physical.{a}.{k}", defaults_[k])) > 0.0
                     for a in axes for k in ("coulomb_friction", "static_friction"))
    if frictional:
        out |= {"min_amplitude": FRICTION_MIN_AMPLITUDE, "min_divider": FRICTION_MIN_DIVIDER}
    return out


def preset_overrides(name: str) -> dict[str, Any]:
    """Parameter overrides of a named experiment (``thesis``)."""
    if name not in PRESETS:
        raise ScenarioError(f"--preset {name!r} is not one of {', '.join(PRESETS)}")
    return _design_overrides(PRESETS[name])


def _design_overrides(design: Design) -> dict[str, Any]:
    return {"kp": float(design.kp), "prbs.bits": int(design.bits),
            "prbs.divider": int(design.divider), "prbs.amplitude": float(design.amplitude),
            "prbs.length": int(design.length)}


def parse_machine(text: str) -> dict[str, Any]:
    """Parse ``--machine``: plant parameter overrides as a YAML mapping of flat names.

    ``"{model: physical}"`` selects the physical drive; ``"{model: physical,
    physical.x.coulomb_friction: 0.0}"`` also changes one of its parameters. The names and
    values are checked against the plant's declarations where the graph is built.

    Raises:
        ScenarioError: not YAML, or not a mapping.
    """
    try:
        value = yaml_io.safe_load(text)
    except YAMLError as error:
        problem = getattr(error, "problem", None) or error
        raise ScenarioError(f"--machine {text!r} is not YAML: {problem}") from None
    if not isinstance(value, Mapping):
        raise ScenarioError(f"--machine {text!r} must be a YAML mapping of plant parameters, "
                            "e.g. '{model: physical}'")
    return {str(name): item for name, item in value.items()}


def parse_overrides(words: Sequence[str]) -> dict[str, Any]:
    """Parse ``name=value`` words (values as YAML) into a mapping.

    Raises:
        ScenarioError: a word without ``=``.
    """
    out: dict[str, Any] = {}
    for word in words:
        name, sep, text = word.partition("=")
        if not sep or not name:
            raise ScenarioError(f"override {word!r} must be name=value")
        out[name] = yaml_io.safe_load(text)
    return out
