"""Live parameter changes through the parameter tool (there is no ros2 param here)."""

from __future__ import annotations

import signal
import subprocess
import time

import numpy as np
import pytest
import rclpy
from graph_helpers import CNC, ROOT, start_job, stop_job
from rclpy.node import Node
from sensor_msgs.msg import JointState

from cnc_axis_control.registry import law_names
from cnc_tools.params.tool import ParamToolError, get_parameters, set_parameters

pytestmark = pytest.mark.timing

LONG = {"feedrate": 1000.0, "acceleration": 1000.0, "settle_time": 0.3,
        "segments": [{"type": "line", "start": [0.0, 0.0], "end": [0.0, 300.0]}]}
AXIS_NODE = ROOT / "install" / "cnc_axis_control" / "lib" / "cnc_axis_control" / "axis_controller"


def _param(*words: str) -> subprocess.CompletedProcess[str]:
    # A new process discovers the graph anew: seconds, and over 45 s beside the other tests'
    # workers (the default wait of the command line is 15 s).
    return subprocess.run([str(CNC), "param", "--timeout", "90", *words], capture_output=True,
                          text=True, timeout=120, check=False)


def test_the_parameter_tool_lists_ranges_and_converts_or_refuses_values() -> None:
    # As a user runs it, against an axis node started on its own (it waits for a plant; no run
    # ends under the tool's discovery, which beside the other tests took longer than a run).
    # (`axis:=y` would be YAML's true: the axis name is quoted.)
    node = subprocess.Popen([str(AXIS_NODE), "--ros-args", "-r", "__node:=axis_y", "-p",
                             "axis:='y'"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    try:
        listed = _param("list", "/axis_y")
        assert listed.returncode == 0, listed.stderr
        assert "kp" in listed.stdout
        assert "[V/mm]" in listed.stdout
        refused = _param("set", "/axis_y", "kp", "500")  # an integer word for a double
        assert refused.returncode == 1
        assert "kp: rejected:" in refused.stdout
        assert "500" in refused.stdout
        accepted = _param("set", "/axis_y", "kp", "6")  # converted to 6.0, lossless
        assert accepted.returncode == 0, accepted.stdout + accepted.stderr
        got = _param("get", "/axis_y", "kp")
        assert "kp: 6.0" in got.stdout
    finally:
        node.send_signal(signal.SIGINT)
        output, _ = node.communicate(timeout=10)
    assert node.returncode in (0, 130), output


def test_live_gain_change_and_rejections(tmp_path, ros_context) -> None:
    run_dir = tmp_path / "run"
    # Real-time mode paces the run at 1 kHz, so the change lands mid-run.
    process = start_job({"name": "live", "program": LONG, "mode": "realtime",
                         "machine": {"quantization": 0.0}}, run_dir)
    node = Node("test_listener", context=ros_context)
    commands: dict[int, tuple[float, float]] = {}  # k -> (u, y) of axis y

    def on_command(msg: JointState) -> None:
        k = msg.header.stamp.sec * 1000 + msg.header.stamp.nanosec // 1_000_000
        commands[k] = (msg.effort[0], msg.position[0])

    node.create_subscription(JointState, "/cnc/y/command", on_command, 1000)
    executor = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    deadline = time.monotonic() + 60.0
    while len(commands) < 500 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    if len(commands) < 500:
        output = stop_job(process)
        pytest.fail(f"{len(commands)} commands of axis_y seen within 60 s; the run:\n{output}")

    # The parameter tool's functions, called from this node (discovered already; a new process
    # per call is the test above).
    [(_, ok, reason)] = set_parameters(node, "/axis_y", [("controller", "pid")])
    assert not ok
    assert "controller='pid' is not one of" in reason
    for name in law_names():  # the reason lists every valid law
        assert name in reason
    [(_, ok, reason)] = set_parameters(node, "/axis_y", [("kp", 6)])  # int for a double
    assert ok, reason
    with pytest.raises(ParamToolError, match=r"/axis_y has no parameter 'kpp' \(did you mean "):
        set_parameters(node, "/axis_y", [("kpp", 1.0)])
    assert get_parameters(node, "/axis_y", ["kp"]) == {"kp": 6.0}

    while process.poll() is None:
        executor.spin_once(timeout_sec=0.05)
    output = process.stdout.read() if process.stdout else ""
    assert process.returncode == 0, output
    assert "deadline misses" in output  # the real-time plant reports its timing at exit
    node.destroy_node()

    # u = kp (r - y): recover kp per sample from the reference the run recorded.
    with np.load(run_dir / "trace.npz") as trace:
        reference = trace["reference"][:, 1]
    ks = np.array(sorted(k for k in commands if k < reference.size))
    u = np.array([commands[k][0] for k in ks])
    error = reference[ks] - np.array([commands[k][1] for k in ks])
    moving = np.abs(error) > 1e-3  # mm; the gain is only observable while there is an error
    kp = u[moving] / error[moving]
    old = np.isclose(kp, kp[0], rtol=1e-9)
    new = np.isclose(kp, 6.0, rtol=1e-9)
    assert (old | new).all(), "every command used either the old or the new gain"
    switch = int(np.argmax(new))
    assert new[switch:].all()
    assert not new[:switch].any()  # one clean switch, effective from one sample on
