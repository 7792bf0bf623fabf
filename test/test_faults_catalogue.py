"""The fault catalogue: each fault, its outcome and the time to a safe stop (real time, sim).

* a program beyond the soft limits: refused before motion, naming segment and axis;
* an axis node SIGSTOPped mid-circle: a fault naming the axis after max_consecutive_misses
  (250) samples of deadline misses in a row;
* the reference stream stopped (the interpolator SIGSTOPped): the axes run on their buffered
  lookahead (600 samples), then the same fault names them;
* a NaN command injected (axis_x paused, the test sends NaN as its command): a trip at the tick
  that would apply it ("axis x command nan V exceeds its limit 100 V").

(The plant SIGKILLed: test_graph_faults, the graph stops naming it; on HAL the heartbeat
watchdog drops the drives: test_hal_machine.) Times to the safe stop are measured from the
injection (the test's clock) to the plant's ERROR diagnostic, sent after the stop (its DDS source
timestamp; the same system clock), and printed. Each safe stop leaves 0 V on every output.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time
from typing import TYPE_CHECKING, NamedTuple

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from graph_helpers import node_pid, start_job, stop_job
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from cnc_common.interface import JOINT_STATES_TOPIC, command_topic
from cnc_common.ros_interface import STREAM_QOS

pytestmark = pytest.mark.timing

if TYPE_CHECKING:
    from collections.abc import Callable
    from pathlib import Path

    from rclpy.context import Context

TS = 0.001
CIRCLE = {"feedrate": 1000.0, "acceleration": 1000.0, "settle_time": 0.3,
          "segments": [{"type": "arc", "start": [0.0, 0.0], "end": [0.0, 0.0],
                        "center": [10.0, 0.0], "direction": "ccw"}]}  # R10 from the origin
MAX_MISSES = 250  # the plant's max_consecutive_misses default
LOOKAHEAD = 600  # the interpolator's lookahead default
CHUNK = 200  # the interpolator's chunk default
NEWEST = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
# Real-time samples last longer than Ts on a loaded machine (the plant reports a mean period of
# about 1.05 Ts and stalls of several ms): the bounds allow twice the nominal time.
STALL_FACTOR = 2.0


class Outcome(NamedTuple):
    """What followed an injected fault."""

    output: str  # the run's output
    code: int  # its exit code
    status: DiagnosticStatus  # the plant's first ERROR status
    values: dict[str, str]  # that status's key-values
    stop_ns: int  # injection to the status (system clock)
    reported_ns: int  # the status's source timestamp


class Watcher:
    """A test node: the newest sample seen and the plant's ERROR diagnostics."""

    def __init__(self, context: Context) -> None:
        self.node = Node("fault_watcher", context=context)
        self.k = -1
        self.errors: list[tuple[int, DiagnosticStatus]] = []
        # Depth 1: the newest sample only, so a busy test process never lags behind the plant.
        self.node.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_state, NEWEST)
        # rclpy passes the message info to two-argument callbacks; its annotation says one.
        self.node.create_subscription(DiagnosticArray, "/diagnostics",
                                      self._on_diagnostics, 100)  # type: ignore[arg-type]
        self.executor = rclpy.executors.SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.on_sample: Callable[[int], None] | None = None

    def _on_state(self, msg: JointState) -> None:
        self.k = round((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9) / TS)
        if self.on_sample is not None:
            self.on_sample(self.k)

    def _on_diagnostics(self, msg: DiagnosticArray, info: dict[str, int]) -> None:
        for status in msg.status:
            if status.name == "cnc/plant" and status.level == DiagnosticStatus.ERROR:
                self.errors.append((info["source_timestamp"], status))

    def spin_until(self, done: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.005)
        return done()

    def close(self) -> None:
        self.node.destroy_node()


def _run(tmp_path: Path, context: Context, inject: Callable[[Watcher, Path], None],
         **scenario: object) -> Outcome:
    """Start a real-time circle, inject the fault at sample 1000, return what followed."""
    run_dir = tmp_path / "run"
    process = start_job({"name": "fault", "program": CIRCLE, "mode": "realtime", **scenario},
                        run_dir)
    watcher = Watcher(context)
    try:
        running = watcher.spin_until(lambda: watcher.k >= 1000 or process.poll() is not None,
                                     90.0)
        injected_ns = time.time_ns()
        if running and process.poll() is None:
            inject(watcher, run_dir)
        watcher.spin_until(lambda: bool(watcher.errors) and process.poll() is not None, 30.0)
    finally:
        output = stop_job(process)
        watcher.close()
    assert watcher.errors, f"no ERROR diagnostic from the plant; the run:\n{output}"
    reported_ns, status = watcher.errors[0]
    values = {kv.key: kv.value for kv in status.values}
    assert float(values["output.x"]) == 0.0  # 0 V commanded on every axis
    assert float(values["output.y"]) == 0.0
    return Outcome(output, process.returncode, status, values, reported_ns - injected_ns,
                   reported_ns)


def _stop_process(node: str) -> Callable[[Watcher, Path], None]:
    def inject(_: Watcher, run_dir: Path) -> None:
        os.kill(node_pid(run_dir, node), signal.SIGSTOP)
    return inject


def test_a_program_beyond_travel_is_refused_before_motion(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    process = start_job({"name": "travel", "program": CIRCLE,
                         "machine": {"y.max_position": 8.0}}, run_dir)
    try:
        output, _ = process.communicate(timeout=90.0)
    except subprocess.TimeoutExpired:
        output = stop_job(process)
    assert process.returncode not in {0, None}, output
    assert ("program segment 1 (arc) takes axis y to 10 mm, beyond max_position 8 mm"
            in output), output  # the circle about (10, 0) reaches y = 10
    assert "program refused before motion" in output, output
    assert "every axis answered sample 0" not in output


def test_an_axis_node_stopped_mid_circle_is_a_safe_stop_naming_it(
        tmp_path: Path, ros_context: Context) -> None:
    run = _run(tmp_path, ros_context, _stop_process("axis_y"))
    assert run.code != 0
    assert f"axis_y missed {MAX_MISSES} deadlines in a row" in run.status.message, run.output
    print(f"axis SIGSTOP: safe stop {run.stop_ns * 1e-6:.1f} ms after the stop")
    assert run.stop_ns * 1e-9 < MAX_MISSES * TS * STALL_FACTOR + 0.1


def test_a_stopped_reference_stream_is_a_safe_stop_once_the_axes_run_dry(
        tmp_path: Path, ros_context: Context) -> None:
    run = _run(tmp_path, ros_context, _stop_process("interpolator"))
    assert run.code != 0
    assert "deadlines in a row" in run.status.message, run.output
    print(f"interpolator SIGSTOP: safe stop {run.stop_ns * 1e-6:.1f} ms after the stop")
    # The axes hold up to lookahead + one chunk of reference beyond the newest sample.
    assert run.stop_ns * 1e-9 < (LOOKAHEAD + CHUNK + MAX_MISSES) * TS * STALL_FACTOR + 0.1


def test_a_nan_command_trips_before_it_reaches_the_drive(
        tmp_path: Path, ros_context: Context) -> None:
    sent: list[tuple[int, int]] = []  # (k, system time in ns) of each NaN sent
    answered = [-1]  # the newest sample axis_x answered itself

    def on_x_command(msg: JointState) -> None:
        if math.isfinite(msg.effort[0]):
            k = round((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9) / TS)
            answered[0] = max(answered[0], k)

    def inject(watcher: Watcher, run_dir: Path) -> None:
        publisher = watcher.node.create_publisher(JointState, command_topic("x"), STREAM_QOS)
        # axis_x paused, the test speaks for it: its command of the newest sample (or, if that
        # sample has passed, its newest late command, which the next tick applies) is NaN.
        watcher.node.create_subscription(JointState, command_topic("x"), on_x_command, NEWEST)
        os.kill(node_pid(run_dir, "axis_x"), signal.SIGSTOP)

        def poison(k: int) -> None:
            msg = JointState(name=["x"], position=[0.0], effort=[math.nan])
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 10**9)
            publisher.publish(msg)
            sent.append((k, time.time_ns()))

        watcher.on_sample = poison

    run = _run(tmp_path, ros_context, inject)
    values, reported_ns = run.values, run.reported_ns
    assert run.code != 0
    assert (values.get("axis"), values.get("quantity"), values.get("unit")) == (
        "x", "command", "V"), run.status.message
    assert values["value"] == "nan"
    assert "plant: trip: axis x command nan V exceeds its limit 100 V" in run.status.message
    # The first NaN for a sample axis_x had not answered lands at the next tick, which trips.
    landed_ns = min(t for k, t in sent if k > answered[0])
    print(f"NaN command: safe stop {(reported_ns - landed_ns) * 1e-6:.2f} ms after the first "
          "NaN that could land")
    assert (reported_ns - landed_ns) * 1e-9 < 0.05
