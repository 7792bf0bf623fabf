"""Machine safety on the graph: a law driven unstable trips the following-error limit.

The drive gain of axis x is tripled through the plant's ``x.gain_scale`` (an amplifier set
wrong): P control at Kp = 8 V/mm, stable on the modelled axis (the stability limit of Table A.2's
x axis is about 18 V/mm), is then unstable. The plant checks each sample against its limits
(cnc_sim_plant.safety) and stops the machine at the first sample beyond one.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from graph_helpers import start_job, stop_job
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from cnc_common.interface import JOINT_STATES_TOPIC, REFERENCE_TOPIC
from cnc_common.ros_codecs import decode_reference
from cnc_common.ros_interface import REFERENCE_QOS
from cnc_sim_plant.safety import AxisLimits, ferror_limit

pytestmark = pytest.mark.timing

if TYPE_CHECKING:
    from pathlib import Path

    from rclpy.context import Context

TS = 0.001
FEEDRATE = 1000.0  # mm/min
LINE = {"feedrate": FEEDRATE, "acceleration": 1000.0, "settle_time": 0.3,
        "segments": [{"type": "line", "start": [0.0, 0.0], "end": [60.0, 0.0]}]}


class Recorder:
    """Records y(k), the reference and the plant's diagnostics, with arrival times."""

    def __init__(self, node: Node) -> None:
        self.measured: dict[int, float] = {}
        self.published_ns: dict[int, int] = {}  # the plant's publish time of y(k)
        self.reference: dict[int, tuple[float, float]] = {}
        self.errors: list[tuple[int, DiagnosticStatus]] = []
        # rclpy passes the message info to two-argument callbacks; its annotation says one.
        node.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_state,  # type: ignore[arg-type]
                                 1000)
        node.create_subscription(JointTrajectory, REFERENCE_TOPIC, self._on_reference,
                                 REFERENCE_QOS)
        node.create_subscription(DiagnosticArray, "/diagnostics",
                                 self._on_diagnostics, 100)  # type: ignore[arg-type]

    def _on_state(self, msg: JointState, info: dict[str, int]) -> None:
        k = round((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9) / TS)
        self.measured[k] = msg.position[list(msg.name).index("x")]
        self.published_ns[k] = info["source_timestamp"]

    def _on_reference(self, msg: JointTrajectory) -> None:
        chunk = decode_reference(msg, TS)
        column = chunk.names.index("x")
        for i in range(chunk.position.shape[0]):
            self.reference[chunk.start + i] = (float(chunk.position[i, column]),
                                               float(chunk.velocity[i, column]))

    def _on_diagnostics(self, msg: DiagnosticArray, info: dict[str, int]) -> None:
        for status in msg.status:
            if status.name == "cnc/plant" and status.level == DiagnosticStatus.ERROR:
                self.errors.append((info["source_timestamp"], status))


def test_an_unstable_law_trips_the_following_error_limit_and_stops_safely(
        tmp_path: Path, ros_context: Context) -> None:
    run_dir = tmp_path / "run"
    process = start_job({"name": "unstable", "program": LINE, "mode": "realtime",
                         # Within the real-time check's damping limit on the model (7.5 and
                         # 8.7 V/mm), unstable on an X drive three times stronger.
                         "gains": {"x": 7.0, "y": 7.0},
                         "machine": {"x.gain_scale": 3.0, "quantization": 0.0}}, run_dir)
    node = Node("safety_listener", context=ros_context)
    recorder = Recorder(node)
    executor = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    deadline = time.monotonic() + 90.0
    while process.poll() is None and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    end = time.monotonic() + 1.0
    while not recorder.errors and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
    output = stop_job(process)
    node.destroy_node()

    assert process.returncode not in {0, None}, output
    assert "plant: trip: axis x following error" in output, output
    assert recorder.errors, f"no ERROR diagnostic from the plant; the run:\n{output}"
    reported_ns, status = recorder.errors[0]
    values = {kv.key: kv.value for kv in status.values}
    assert (values["axis"], values["quantity"], values["unit"]) == ("x", "following error", "mm")
    assert float(values["output.x"]) == 0.0  # 0 V commanded
    assert float(values["output.y"]) == 0.0
    k_trip = int(values["k"])
    value, limit = float(values["value"]), float(values["limit"])

    # The limit is LinuxCNC's: max(min_ferror, ferror |v_r| / max_velocity), defaults.
    r_trip, v_trip = recorder.reference[k_trip]
    assert limit == ferror_limit(AxisLimits(), v_trip)
    assert abs(value) > limit
    # Detection at sample k_trip and the safe stop in the same update: the plant published the
    # diagnostic (after the stop) about one period after it published y(k_trip - 1), both times
    # by the plant's own clock (the DDS source timestamps).
    assert max(recorder.measured) == k_trip - 1  # nothing published beyond the trip
    stop_after = (reported_ns - recorder.published_ns[k_trip - 1]) * 1e-9
    print(f"trip at sample {k_trip}: |e| {abs(value):.4f} mm over limit {limit:.4f} mm; "
          f"safe stop reported {1e3 * stop_after:.2f} ms after y({k_trip - 1}) was published")
    assert 0.0 < stop_after < TS + 0.05

    # Every published sample was within its limit; the trip sample exceeds it by at most the
    # travel of one sample (axis and reference).
    ks = np.array(sorted(k for k in recorder.measured if k in recorder.reference))
    y = np.array([recorder.measured[k] for k in ks])
    r = np.array([recorder.reference[k][0] for k in ks])
    limits = np.array([ferror_limit(AxisLimits(), recorder.reference[k][1]) for k in ks])
    assert (np.abs(r - y) <= limits).all()
    travel = abs(r_trip - value - y[-1]) + abs(r_trip - r[-1])  # |y(k)-y(k-1)| + |r(k)-r(k-1)|
    assert abs(value) <= limit + travel
    assert abs(r[-1] - y[-1]) > 0.5 * limit  # the error had been growing towards the limit
