"""``cnc identify``: closed-loop identification of the machine axes (thesis Appendix A).

Starts the graph through the launcher: the simulated machine (config/machine.yaml; left out
with ``--external-plant`` to identify any running plant node), one axis node per machine axis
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
configured models or Table A.2, with the plant's noise level and the identification limits),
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

import yaml

from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY
from cnc_identification.config import defaults, settings_from_values
from cnc_identification.plan import ExperimentPlan
from cnc_identification.planner import PRESETS, Design, Plan, PlanLimits, Prior, plan_experiment
from cnc_identification.report import format_tables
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

__all__ = ["IdentifyOptions", "identification_parameters", "parse_accuracy", "plan_overrides",
           "preset_overrides", "report_text", "run_identification"]

RESULTS_FILE = "identification.json"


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


def report_text(document: Mapping[str, Any]) -> tuple[str, list[str]]:
    """Return the tables of the identified axes and one error line per problem."""
    tables, errors = [], []
    for axis, status in document["axes"].items():
        if status["status"] == "identified":
            tables.append(format_tables(axis, status["summary"]))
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
    tables, errors = report_text(json.loads(results.read_text()))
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
    node's ``limits.*`` (defaults, or ``--max-*``).

    Raises:
        ScenarioError: no noise level or no prior model.
        ValueError: the planner's errors (they name value and limit).
    """
    plant = config_parameters(CONFIG / "machine.yaml", "plant") | dict(options.machine)
    noise = float(plant.get("noise_std", 0.0))
    if not noise > 0.0:
        raise ScenarioError("--accuracy needs the measurement noise: give --noise MM "
                            "(the plant's noise_std is 0)")
    axes = list(options.axes or [str(a) for a in plant["axes"]])
    values = defaults() | dict(options.identification)
    limits = PlanLimits(max_excursion=float(values["limits.max_excursion"]),
                        max_following_error=float(values["limits.max_following_error"]),
                        max_command=float(values["limits.max_command"]),
                        max_duration=max_duration)
    plan = plan_experiment(_priors(axes), accuracy=accuracy, noise_std=noise, limits=limits)
    return plan, _design_overrides(plan.design) | {"estimate.refine": True}


def preset_overrides(name: str) -> dict[str, Any]:
    """Parameter overrides of a named experiment (``thesis``)."""
    if name not in PRESETS:
        raise ScenarioError(f"--preset {name!r} is not one of {', '.join(PRESETS)}")
    return _design_overrides(PRESETS[name])


def _design_overrides(design: Design) -> dict[str, Any]:
    return {"kp": float(design.kp), "prbs.bits": int(design.bits),
            "prbs.divider": int(design.divider), "prbs.amplitude": float(design.amplitude),
            "prbs.length": int(design.length)}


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
        out[name] = yaml.safe_load(text)
    return out
