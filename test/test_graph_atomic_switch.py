"""Atomic multi-axis switching on the running graph: ``cnc switch``'s core.

Two circles (R10, 1000 mm/min, Table A.2 plant without quantization or saturation). One
request switches both axes to TSEEC: both must log the same sample k_s (the one the request
chose), and the switch must be as bumpless as a per-axis one (the bound of
test_graph_switching: the first new command repeats the last old one, and no change of the
handover exceeds the new law's own steady change). Then a switch that one axis refuses (a gain
between the two axes' stability limits, sent without the local check so that the nodes decide)
must leave both axes on TSEEC: the other axis's accepted switch is cancelled before k_s.
The same single switch runs once in real time. There an axis answers only the newest sample,
so where k_s itself came late to one axis, that axis computes no command for k_s and its new
law starts at the next sample it answers: every command for a sample >= k_s is the new law's
on both axes, and each logs k_s and its first sample (within a few of k_s).
"""

from __future__ import annotations

import itertools
import re
import time
from typing import TYPE_CHECKING

import numpy as np
import pytest
import rclpy
from graph_helpers import finish, start_job
from rclpy.node import Node
from sensor_msgs.msg import JointState
from test_graph_switching import LINEAR, TOLERANCE, _steady_step, shift_rate

from cnc_axis_control.gains import kp_stability_limit
from cnc_axis_control.model import AxisModel
from cnc_common.table_a2 import TABLE_A2
from cnc_interpolator.program_format import program_from_dict, program_to_dict
from cnc_interpolator.standard_parts import circle_program
from cnc_interpolator.trajectory import sample_program, steady_state_mask
from cnc_tools.params.switch import switch_axes, switch_sequence

pytestmark = pytest.mark.timing

if TYPE_CHECKING:
    import subprocess
    from collections.abc import Callable
    from pathlib import Path

    from rclpy.context import Context

PROGRAM = circle_program(10.0, 1000.0)
AXES = ("x", "y")
LOCKSTEP_CIRCLES = 6
TIMEOUT_S = 90.0  # discovery from a new process on a loaded 2-core machine


def _program(circles: int) -> dict[str, object]:
    """``circles`` circles: time for discovery before the switch, and steady state after it."""
    program = program_to_dict(PROGRAM)
    segments = program["segments"]
    assert isinstance(segments, list)
    return {**program, "segments": segments * circles}


def _start(tmp_path: Path, node: Node,
           mode: str) -> tuple[dict[str, dict[int, float]], subprocess.Popen[str]]:
    """Subscribe to both axes' commands, then start the job (the plant waits for nobody)."""
    commands: dict[str, dict[int, float]] = {axis: {} for axis in AXES}

    def keep(axis: str) -> Callable[[JointState], None]:
        def on_command(msg: JointState) -> None:
            k = msg.header.stamp.sec * 1000 + msg.header.stamp.nanosec // 1_000_000
            commands[axis][k] = msg.effort[0]
        return on_command

    for axis in AXES:
        node.create_subscription(JointState, f"/cnc/{axis}/command", keep(axis), 10000)
    # Real time does not wait for discovery: four circles (15 s) leave time for it. Lockstep
    # runs faster than the wall clock: six circles leave time for two switches on a loaded
    # machine (the second must reach the axes before the program ends; with three, one run in
    # five beside the other tests' workers switched too late to check 2,000 samples after it).
    circles = 4 if mode == "realtime" else LOCKSTEP_CIRCLES
    scenario = {"name": f"atomic_switch_{mode}", "program": _program(circles), "machine": LINEAR,
                "mode": mode, "execution": "isolated"}
    return commands, start_job(scenario, tmp_path / "run")


def _wait_for_commands(executor: rclpy.executors.Executor, commands: dict[int, float],
                       count: int, timeout: float = TIMEOUT_S) -> None:
    deadline = time.monotonic() + timeout
    while len(commands) < count and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    assert len(commands) >= count, f"only {len(commands)} commands after {timeout} s"


def _switch_samples(output: str, law: str) -> dict[str, list[tuple[int, int]]]:
    """(first sample computed by ``law``, scheduled sample) of each axis's switch to ``law``."""
    found: dict[str, list[tuple[int, int]]] = {axis: [] for axis in AXES}
    pattern = rf"axis (\w+): now {law} from sample (\d+) \(switch at sample (\d+)\)"
    for axis, k, at_sample in re.findall(pattern, output):
        found[axis].append((int(k), int(at_sample)))
    return found


def _finish(executor: rclpy.executors.Executor, process: subprocess.Popen[str], *,
            check: bool = True) -> str:
    """Spin until the job ends and its last commands are in; return its output.

    With ``check`` the job must have succeeded.
    """
    while process.poll() is None:
        executor.spin_once(timeout_sec=0.02)
    drained = time.monotonic() + 1.0  # commands still on their way when the job exited
    while time.monotonic() < drained:
        executor.spin_once(timeout_sec=0.05)
    output = finish(process, 30.0)
    assert process.returncode == 0 or not check, output
    return output


def _between_limits() -> tuple[str, str, float]:
    """(axis that refuses, axis that accepts, a Kp stable on the second axis only)."""
    limits = {a: kp_stability_limit(AxisModel.from_lists(v["b"], v["a"], 3, 1e-3))
              for a, v in TABLE_A2.items()}
    low, high = sorted(AXES, key=limits.__getitem__)
    return low, high, float(0.5 * (limits[low] + limits[high]))


def test_one_request_switches_both_axes_at_the_same_sample(tmp_path: Path,
                                                           ros_context: Context) -> None:
    node = Node("test_atomic_switch", context=ros_context)
    executor = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    commands, process = _start(tmp_path, node, "lockstep")
    _wait_for_commands(executor, commands["x"], 400)
    outcome = switch_axes(node, "tseec", timeout=TIMEOUT_S)
    assert outcome.switched, outcome
    refuses, accepts, kp = _between_limits()
    # A margin of 1 s: the cancellation of the axis that took it must arrive before k_s, also
    # on a loaded machine.
    refused = switch_axes(node, "p", sets=[("kp", repr(kp))], timeout=TIMEOUT_S,
                          validate=False, margin=1.0)
    output = _finish(executor, process)
    node.destroy_node()

    k_s = outcome.at_sample
    assert k_s is not None
    assert _switch_samples(output, "tseec") == {"x": [(k_s, k_s)], "y": [(k_s, k_s)]}, output
    # The refused switch: one axis refused, the other's was cancelled; nobody left TSEEC.
    assert set(refused.refused) == {refuses}, refused
    assert "outside the stable range" in refused.refused[refuses]
    assert refused.cancelled == [accepts]
    assert f"axis {accepts}: switch at sample {refused.at_sample} cancelled" in output
    assert _switch_samples(output, "p") == {"x": [], "y": []}, output
    # Bumpless as a per-axis switch (the bound of test_graph_switching, on axis x).
    # The run's own program (six circles: _start), not one circle: on a fast machine the
    # switch lands after the first circle.
    traj = sample_program(program_from_dict(_program(LOCKSTEP_CIRCLES)), dt=1e-3)
    n = min(len(commands[axis]) for axis in AXES)
    for axis in AXES:
        assert sorted(commands[axis])[:n] == list(range(n)), f"axis {axis}: a sample is missing"
        u = np.array([commands[axis][k] for k in range(n)])
        assert u[k_s] == u[k_s - 1], axis
    u = np.array([commands["x"][k] for k in range(n)])
    # 2,000 samples of handover (its plan and its path shift last at most 2 x blend_time),
    # on the steady parts of the circles (a junction between two circles is no steady change).
    end = k_s + 2000
    steady = steady_state_mask(traj, settle_time=0.2)
    assert end < min(n, len(steady)), f"switched too late ({k_s}) to check the handover"
    steps = np.abs(np.diff(u[k_s - 1 : end]))[steady[k_s - 1 : end - 1] & steady[k_s:end]]
    bound = _steady_step("tseec") * (1 + TOLERANCE + shift_rate("p", "tseec"))
    assert steps.max() <= bound, (k_s, steps.argmax())


def test_one_request_switches_both_axes_at_the_same_sample_in_real_time(
        tmp_path: Path, ros_context: Context) -> None:
    node = Node("test_atomic_switch_rt", context=ros_context)
    executor = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    commands, process = _start(tmp_path, node, "realtime")
    _wait_for_commands(executor, commands["x"], 400)
    outcome = switch_axes(node, "tseec", timeout=TIMEOUT_S)
    output = _finish(executor, process, check=False)
    node.destroy_node()
    assert outcome.switched, outcome
    assert outcome.at_sample is not None
    # In real time an axis answers only the newest sample: where k_s itself came late, the
    # switch is at the first sample after it, which both axes log.
    found = _switch_samples(output, "tseec")
    for axis in AXES:
        [(first, at_sample)] = found[axis]
        assert at_sample == outcome.at_sample, output
        assert outcome.at_sample <= first <= outcome.at_sample + 5, output
    assert process.returncode == 0, output


def test_a_sequence_of_laws_switches_both_axes_together_every_interval(
        tmp_path: Path, ros_context: Context, capsys: pytest.CaptureFixture[str]) -> None:
    # `cnc switch feedforward tseec p --every 0.5`: one node, one discovery; each switch at one
    # sample for both axes, each requested once the plant's samples are (every - margin) past
    # the one before, so that it lands about every s of samples later (exactly in real time;
    # in lockstep the plant's rate, above 1 kHz, stretches the margin's share).
    node = Node("testswitch_sequence", context=ros_context)
    executor = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    commands, process = _start(tmp_path, node, "lockstep")
    _wait_for_commands(executor, commands["x"], 400)
    laws = ["feedforward", "tseec", "p"]
    code = switch_sequence(node, laws, axes=None, sets=(), margin=0.25, timeout=TIMEOUT_S,
                            every=0.5)
    printed = capsys.readouterr().out
    output = _finish(executor, process)
    node.destroy_node()
    assert code == 0, printed
    chosen = [int(k) for k in re.findall(r"switched to \w+ at sample (\d+)", printed)]
    assert len(chosen) == len(laws), printed
    for law, k_s in zip(laws, chosen, strict=True):
        assert _switch_samples(output, law) == {"x": [(k_s, k_s)], "y": [(k_s, k_s)]}, output
    assert all(b - a >= 250 for a, b in itertools.pairwise(chosen)), chosen
