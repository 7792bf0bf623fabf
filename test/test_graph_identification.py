"""Closed-loop identification on the running graph.

``cnc identify`` runs the thesis experiment (P loop Kp = 1 V/mm, PRBS n = 9, p = 2, +-0.1 mm,
N = 4000 per axis) on the simulated machine with the linear ``identified`` Table A.2 model,
0.2 um measurement noise and the 1 um encoder of config/machine.yaml, and pushes the models
into the live axis nodes. A model-based law (ZPETC, else TSEEC) then runs the 10 mm circle at
2000 mm/min on the same machine twice, with the same gains: with the identified models (from
the params file the identification wrote) and with the true Table A.2 models. Acceptance: the
maximum contour error with the identified models is within 2x of the one with the true models.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from typing import TYPE_CHECKING, Any

import rclpy
import yaml
from graph_helpers import CNC, processes_mentioning, run_job
from rclpy.node import Node
from std_msgs.msg import String

from cnc_axis_control.gains import matched_gains
from cnc_axis_control.model import AxisModel
from cnc_axis_control.registry import LAWS
from cnc_common.ros_interface import LATCHED_QOS
from cnc_common.table_a2 import TABLE_A2, TABLE_A2_DELAY
from cnc_common.transfer_function import MODEL_PARAMETERS, PARAM_A, PARAM_B, PARAM_DELAY
from cnc_identification import DiscreteModel

if TYPE_CHECKING:
    from pathlib import Path

NOISE = 0.0002  # mm = 0.2 um (the plant's quantization stays at 1 um)
LAW = "zpetc" if "zpetc" in LAWS else "tseec"
CIRCLE = {"feedrate": 2000.0, "acceleration": 1000.0, "settle_time": 0.3,
          "segments": [{"type": "arc", "start": [0.0, 0.0], "end": [0.0, 0.0],
                        "center": [10.0, 0.0], "direction": "ccw"}]}
TRUE = {a: AxisModel.from_lists(v["b"], v["a"], TABLE_A2_DELAY, 1e-3)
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


def _circle(run_dir: Path, axis_overrides: dict[str, Any]) -> dict[str, float]:
    gains = matched_gains(TRUE)  # the same law and gains in both runs: only the model differs
    run = run_job({"name": run_dir.name, "program": CIRCLE, "controller": LAW,
                   "machine": {"noise_std": NOISE}, "gains": gains, "axis": axis_overrides},
                  run_dir, timeout=60.0)
    assert run.code == 0, run.output
    arc = run.results["segments"][0]
    return {"max": arc["max_um"], "rms": arc["rms_um"]}


def test_identified_models_contour_within_twice_the_true_models(tmp_path, ros_context):
    started = time.monotonic()
    node = Node("test_model_listener", context=ros_context)
    received: dict[str, dict[str, Any]] = {}
    for axis in TABLE_A2:
        node.create_subscription(String, f"/cnc/{axis}/model",
                                 lambda msg, a=axis: received.__setitem__(a, json.loads(msg.data)),
                                 LATCHED_QOS)
    executor = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    run_dir = tmp_path / "identify"
    process, log = _identify(run_dir, "--noise", str(NOISE), "--push")
    deadline = time.monotonic() + 120.0
    while process.poll() is None and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    output = _wait(process, log, timeout=5.0)
    identified_s = time.monotonic() - started
    assert process.returncode == 0, output
    assert "Traceback" not in output
    assert "Table A.1" in output
    assert "Table A.2" in output
    document = json.loads((run_dir / "identification.json").read_text())
    assert document["ok"], document["fault"]
    models = {}
    for axis in TABLE_A2:
        status = document["axes"][axis]
        assert status["status"] == "identified", status
        model = status["summary"]["model"]
        assert model["delay"] == TABLE_A2_DELAY
        assert model["passed_validation"]
        assert model["n_samples"] > 3900
        # The latched topic carried the same model ...
        assert DiscreteModel.from_dict(received[axis]) == DiscreteModel.from_dict(model)
        # ... and the live axis node accepted it in one atomic change.
        assert status["push"]["accepted"], status["push"]
        assert f"axis {axis}: now p from sample" in output
        assert abs(status["return_error_mm"]) <= 0.002  # back at its start (1 um encoder)
        models[axis] = model
    executor.remove_node(node)
    node.destroy_node()

    # The params file is what an axis node loads with --params-file (rcl's parser).
    params_file = run_dir / "identified_params.yaml"
    overrides = {}
    for axis in TABLE_A2:
        loader = Node(f"axis_{axis}", context=ros_context, use_global_arguments=False,
                      cli_args=["--ros-args", "--params-file", str(params_file)],
                      automatically_declare_parameters_from_overrides=True)
        values = {n: loader.get_parameter(n).value for n in MODEL_PARAMETERS}
        loader.destroy_node()
        assert values == {PARAM_B: models[axis]["b"], PARAM_A: models[axis]["a"],
                          PARAM_DELAY: TABLE_A2_DELAY}
        overrides[axis] = values
    assert yaml.safe_load(params_file.read_text())["axis_x"]["ros__parameters"] == overrides["x"]

    true = _circle(tmp_path / "true", {})
    ident = _circle(tmp_path / "identified", overrides)
    print(f"\n{LAW} on the 10 mm circle at 2000 mm/min, arc contour error [um]: true model "
          f"max {true['max']:.3f} rms {true['rms']:.3f}; identified max {ident['max']:.3f} "
          f"rms {ident['rms']:.3f} (ratio {ident['max'] / true['max']:.2f}); identification "
          f"{identified_s:.1f} s")
    for axis, model in models.items():
        print(f"axis {axis}: {model['method']} d={model['delay']} A={model['a']} B={model['b']}")
    assert ident["max"] <= 2.0 * true["max"]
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
