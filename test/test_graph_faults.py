"""Faults stop the whole graph with a message naming the culprit, fast and without orphans."""

from __future__ import annotations

import os
import signal
import time

import pytest
from graph_helpers import node_pid, processes_mentioning, read_until, start_job

pytestmark = pytest.mark.timing

# A 60 mm line at 1000 mm/min: long enough (about 4 s of samples) to kill a node mid-run.
LONG = {"feedrate": 1000.0, "acceleration": 1000.0, "settle_time": 0.3,
        "segments": [{"type": "line", "start": [0.0, 0.0], "end": [60.0, 0.0]}]}


@pytest.mark.parametrize("node", ["plant", "axis_x", "interpolator", "contour_monitor"])
def test_killing_a_node_stops_the_graph_naming_it(tmp_path, node: str) -> None:
    run_dir = tmp_path / "run"
    process = start_job({"name": "kill", "program": LONG, "execution": "isolated"},
                        run_dir)
    read_until(process, "every axis answered sample 0, running", timeout=60.0)
    time.sleep(0.3)  # mid-run
    os.kill(node_pid(run_dir, node), signal.SIGKILL)
    killed_at = time.monotonic()
    output, _ = process.communicate(timeout=30.0)
    stopped_after = time.monotonic() - killed_at
    assert process.returncode != 0
    assert f"node {node} died (killed by SIGKILL)" in output
    print(f"{node}: graph stopped {stopped_after:.2f} s after the kill")
    # A hang guard, not the time to a safe stop (the plant's, in the fault catalogue): the
    # launcher polls its children, and on a loaded machine stopping takes a few seconds.
    assert stopped_after < 5.0, f"graph took {stopped_after:.2f} s to stop"
    assert processes_mentioning(str(run_dir)) == []  # no orphans


def test_a_silent_axis_is_a_plant_fault_naming_it(tmp_path) -> None:
    run_dir = tmp_path / "run"
    scenario = {"name": "silent", "program": LONG, "machine": {"peer_timeout": 0.5},
                "execution": "isolated"}
    process = start_job(scenario, run_dir)
    read_until(process, "every axis answered sample 0, running", timeout=60.0)
    time.sleep(0.3)
    os.kill(node_pid(run_dir, "axis_y"), signal.SIGSTOP)  # alive but silent: no exit code
    output, _ = process.communicate(timeout=30.0)
    assert process.returncode != 0
    assert "from axis_y (no message on /cnc/y/command)" in output
    assert "node plant died (exit code 1)" in output
    assert processes_mentioning(str(run_dir)) == []


def test_ctrl_c_stops_the_graph_cleanly(tmp_path) -> None:
    run_dir = tmp_path / "run"
    # Real time: the run lasts its 3.9 s of wall clock, so the interrupt surely lands mid-run
    # (a lockstep run may finish first on a fast machine).
    process = start_job({"name": "interrupt", "program": LONG, "mode": "realtime"}, run_dir)
    read_until(process, "every axis answered sample 0, running", timeout=60.0)
    os.killpg(process.pid, signal.SIGINT)  # what Ctrl-C in the terminal does
    output, _ = process.communicate(timeout=30.0)
    assert process.returncode == 130, output
    assert "launcher: interrupted; stopping the graph" in output
    assert processes_mentioning(str(run_dir)) == []
