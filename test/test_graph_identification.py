"""Closed-loop identification on the running graph, on the physical drive.

``cnc identify --machine '{model: physical}' --noise 0.0002 --accuracy 5%
--max-following-error 1 --push`` plans the experiment for the drive of ``model: physical``
(default friction, torque limit, 1 um encoder, here 0.2 um measurement noise) within 90 % of
its linear range and above its friction floors, runs it on the graph, pushes the models into
the live axis nodes and writes them as a params file. ZPETC and TSEEC then run the 10 mm
circle at 2000 mm/min on the same machine, each twice with the same gains (matched on Table
A.2): with the identified models (read from the params file with rcl's parser, given to
``cnc run`` as axis overrides) and with the drive's exact sampled linearization (friction and
torque limit off, order 4, ``cnc_sim_plant.physical_linear``). Acceptance: the identified
models' maximum and rms contour errors within 1.2x of the linearization's. The same
experiment without ROS: :mod:`test_identified_physical_contour`.

That test's graphs run lockstep with the nodes composed in one process, which
:mod:`test_graph_determinism` shows bit for bit equal to one process per node; it halves the
CPU time (measured: the identification 44 s isolated, 21 s composed; a circle 13 s and 7 s).
The other tests here run the default (linear) machine, one process per node: the refusals of
the core and of the limits, before and during the experiment.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import subprocess
import time
from typing import TYPE_CHECKING, Any

import numpy as np
import rclpy
import yaml
from graph_helpers import CNC, processes_mentioning, run_job
from rclpy.node import Node
from std_msgs.msg import String

from cnc_axis_control.gains import matched_gains
from cnc_axis_control.model import AxisModel
from cnc_common.ros_interface import LATCHED_QOS
from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY, TABLE_A2_TS
from cnc_common.transfer_function import MODEL_PARAMETERS, PARAM_A, PARAM_B, PARAM_DELAY
from cnc_identification import DiscreteModel
from cnc_sim_plant.config import PHYSICAL_DEFAULTS
from cnc_sim_plant.physical_linear import linear_discrete_model
from cnc_sim_plant.physical_ros import params_from_ros_parameters

if TYPE_CHECKING:
    from pathlib import Path

NOISE = 0.0002  # mm = 0.2 um (the plant's quantization stays at 1 um)
PHYSICAL = {"model": "physical", "noise_std": NOISE}
LAWS = ("zpetc", "tseec")
CIRCLE = {"feedrate": 2000.0, "acceleration": 1000.0, "settle_time": 0.3,
          "segments": [{"type": "arc", "start": [0.0, 0.0], "end": [0.0, 0.0],
                        "center": [10.0, 0.0], "direction": "ccw"}]}
TRUE = {a: AxisModel.from_lists(v["b"], v["a"], TABLE_A2_DELAY, TABLE_A2_TS)
        for a, v in TABLE_A2.items()}


def _identify(run_dir: Path, *args: str) -> tuple[subprocess.Popen[str], Path]:
    run_dir.mkdir(parents=True, exist_ok=True)
    log = run_dir / "output.txt"
    process = subprocess.Popen([str(CNC), "identify", "--out", str(run_dir), *args],
                               stdout=log.open("w"), stderr=subprocess.STDOUT, text=True,
                               start_new_session=True)
    return process, log


def _wait(process: subprocess.Popen[str], log: Path, timeout: float = 120.0) -> str:
    try:
        process.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    return log.read_text()


def _errors(output: str) -> list[str]:
    return [line for line in output.splitlines() if line.startswith("error:")]


def _linearization(axis: str) -> dict[str, Any]:
    """The physical drive's exact sampled linearization as ``model.*`` parameter values.

    The drive is the plant's (``physical.<axis>.*`` defaults, config/machine.yaml sets none);
    friction and the torque limit are left out, the viscous friction stays.
    """
    values = {f"physical.{axis}.{k}": v for k, v in PHYSICAL_DEFAULTS[axis].items()}
    params = dataclasses.replace(params_from_ros_parameters(values, axis), friction=None,
                                 torque_limit=math.inf)
    b, a = linear_discrete_model(params, TABLE_A2_TS)
    delay = int(np.argmax(np.abs(b) > 0.0))  # B's leading zeros are the delay
    return {PARAM_B: [float(c) for c in np.trim_zeros(b[delay:], "b")],
            PARAM_A: [float(c) for c in a], PARAM_DELAY: delay}


def _circle(run_dir: Path, law: str, models: dict[str, dict[str, Any]]) -> dict[str, float]:
    """Run the circle under ``law`` with ``models`` (model.* per axis); the arc's error [um]."""
    gains = matched_gains(TRUE)  # the same law and gains in both runs: only the model differs
    run = run_job({"name": run_dir.name, "program": CIRCLE, "controller": law,
                   "machine": PHYSICAL, "gains": gains, "axis": models,
                   "execution": "composed"}, run_dir, timeout=120.0)
    assert run.code == 0, run.output
    arc = run.results["segments"][0]
    return {"max": arc["max_um"], "rms": arc["rms_um"]}


def _identify_with_push(run_dir: Path, context: Any) -> tuple[str, dict[str, Any]]:
    """Run the planned identification of the physical drive with ``--push``.

    Returns:
        What it printed, and per axis the model JSON received on ``/cnc/<axis>/model``.
    """
    node = Node("test_model_listener", context=context)
    received: dict[str, Any] = {}
    for axis in TABLE_A2:
        node.create_subscription(String, f"/cnc/{axis}/model",
                                 lambda msg, a=axis: received.__setitem__(a, json.loads(msg.data)),
                                 LATCHED_QOS)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    process, log = _identify(run_dir, "--machine", "{model: physical}", "--noise", str(NOISE),
                             "--accuracy", "5%", "--max-following-error", "1", "--push",
                             "--execution", "composed")
    deadline = time.monotonic() + 240.0
    while process.poll() is None and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    output = _wait(process, log, timeout=5.0)
    executor.remove_node(node)
    node.destroy_node()
    assert process.returncode == 0, output
    return output, received


def _params_file_models(params_file: Path, context: Any) -> dict[str, dict[str, Any]]:
    """model.* per axis as an axis node loads ``params_file`` (rcl's parser)."""
    models = {}
    for axis in TABLE_A2:
        loader = Node(f"axis_{axis}", context=context, use_global_arguments=False,
                      cli_args=["--ros-args", "--params-file", str(params_file)],
                      automatically_declare_parameters_from_overrides=True)
        models[axis] = {n: loader.get_parameter(n).value for n in MODEL_PARAMETERS}
        loader.destroy_node()
    return models


def test_identified_physical_models_contour_within_1_2_of_the_linearization(tmp_path,
                                                                           ros_context):
    started = time.monotonic()
    run_dir = tmp_path / "identify"
    output, received = _identify_with_push(run_dir, ros_context)
    identified_s = time.monotonic() - started
    assert "Traceback" not in output
    assert "amplitude set by the drive's linear range" in output  # the physical drive's plan
    assert "Table A.1" in output
    document = json.loads((run_dir / "identification.json").read_text())
    assert document["ok"], document["fault"]
    models = {}
    for axis in TABLE_A2:
        status = document["axes"][axis]
        assert status["status"] == "identified", status
        model = status["summary"]["model"]
        assert model["passed_validation"]
        # The latched topic carried the same model ...
        assert DiscreteModel.from_dict(received[axis]) == DiscreteModel.from_dict(model)
        # ... and the live axis node accepted it in one atomic change.
        assert status["push"]["accepted"], status["push"]
        assert f"axis {axis}: now p from sample" in output
        assert abs(status["return_error_mm"]) <= 0.002  # back at its start (1 um encoder)
        models[axis] = model

    # The params file is what an axis node loads with --params-file.
    params_file = run_dir / "identified_params.yaml"
    identified = _params_file_models(params_file, ros_context)
    for axis, model in models.items():
        assert identified[axis] == {PARAM_B: model["b"], PARAM_A: model["a"],
                                    PARAM_DELAY: model["delay"]}
    assert yaml.safe_load(params_file.read_text())["axis_x"]["ros__parameters"] == \
        identified["x"]

    linearization = {axis: _linearization(axis) for axis in TABLE_A2}
    lines = [f"\nidentification {identified_s:.1f} s; 10 mm circle at 2000 mm/min on the "
             "physical drive, arc contour error [um]:"]
    failures = []
    for law in LAWS:
        ident = _circle(tmp_path / f"{law}_identified", law, identified)
        lin = _circle(tmp_path / f"{law}_linearization", law, linearization)
        lines.append(f"  {law}: identified max {ident['max']:.3f} rms {ident['rms']:.3f}; "
                     f"linearization max {lin['max']:.3f} rms {lin['rms']:.3f} (ratios "
                     f"{ident['max'] / lin['max']:.2f}, {ident['rms'] / lin['rms']:.2f})")
        failures += [f"{law} {k}" for k in ("max", "rms") if ident[k] > 1.2 * lin[k]]
    for axis, model in models.items():
        lines.append(f"  axis {axis}: {model['method']} d={model['delay']} A={model['a']} "
                     f"B={model['b']}")
    print("\n".join(lines))
    assert failures == [], "\n".join(lines)
    assert processes_mentioning(str(tmp_path)) == []


def test_too_small_an_excitation_is_one_clear_error(tmp_path):
    """+-0.01 mm read by the 1 um encoder: y' spans 2 counts, the core needs 5."""
    process, log = _identify(tmp_path / "run", "--axes", "x", "--amplitude", "0.01",
                             "--length", "1000")
    output = _wait(process, log)
    assert process.returncode == 1, output
    assert "Traceback" not in output
    [error] = _errors(output)
    assert error.startswith("error: axis x: span of the output variation")
    assert "below the minimum 5 quantization steps" in error
    assert "raise the PRBS amplitude" in error
    assert "plant: program complete" in output  # the machine was stopped cleanly first


def test_a_limit_aborts_with_the_reference_held(tmp_path):
    run_dir = tmp_path / "run"
    process, log = _identify(run_dir, "--max-excursion", "0.02", "--length", "1000")
    output = _wait(process, log)
    assert process.returncode == 1, output
    assert "Traceback" not in output
    [error] = _errors(output)
    assert "error: axis x: abort (travel_limit)" in error
    assert "|y - y_start| [mm]" in error
    assert "exceeds the limit 0.02" in error
    assert "reference held from sample" in error
    assert "not run: axis y" in error
    assert "plant: program complete" in output  # the run ended normally, holding
    abort = json.loads((run_dir / "identification.json").read_text())["abort"]
    assert abort["reason"] == "travel_limit"
    assert 0 < abort["hold_from"] - abort["sample"] <= 50 + 25  # lookahead + one chunk
    assert processes_mentioning(str(run_dir)) == []


def test_an_inadmissible_plan_is_rejected_before_anything_starts(tmp_path):
    process, log = _identify(tmp_path / "run", "--amplitude", "0.3")
    output = _wait(process, log, timeout=60.0)
    assert process.returncode == 2, output
    assert output.strip().splitlines() == [
        "error: worst-case |r - y| = 2a [mm] = 0.6 exceeds the limit 0.5 (lower the PRBS "
        "amplitude or raise the limit)"]
