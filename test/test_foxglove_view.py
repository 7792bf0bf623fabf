"""The live view: a WebSocket client speaking Foxglove's protocol checks it against the topics.

During a lockstep run of the test part, a client subscribes to every channel the view
advertises, while a test-side node records what the ROS topics carried; the law of axis x is
switched mid-run. Each decoded message must equal the topics' values at its sample.
"""

from __future__ import annotations

import asyncio
import functools
import json
import math
import struct
import subprocess
import threading
import time
from collections import defaultdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest
import rclpy
from graph_helpers import finish, read_until, start_job
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from cnc_common.cdr import decode_joint_state
from cnc_common.interface import JOINT_STATES_TOPIC, REFERENCE_TOPIC, command_topic, sample_of
from cnc_common.ros_codecs import decode_reference
from cnc_common.ros_interface import REFERENCE_QOS, STREAM_QOS, make_executor

pytestmark = pytest.mark.timing

if TYPE_CHECKING:
    from rclpy.context import Context

websockets = pytest.importorskip("websockets", reason="the test client needs websockets")
pytest.importorskip("foxglove", reason="the view needs foxglove-sdk (requirements.txt)")

ROOT = Path(__file__).resolve().parents[1]
VIEW = ROOT / "install" / "cnc_view" / "lib" / "cnc_view" / "view"
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
TS = 0.001
AXES = ("x", "y")
EVERY = 20  # 1 kHz shown at 50 Hz
MAGNIFICATION = 100.0
CHANNELS = {f"/cnc/view/axis/{a}" for a in AXES} | {
    "/cnc/view/contour", "/cnc/view/xy", "/cnc/view/law", "/cnc/view/diagnostics"}
MESSAGE_DATA = 0x01  # binary opcode of a message on a subscribed channel


class TopicRecord:
    """What the ROS topics carried, by sample (a test-side node, spun in a thread)."""

    def __init__(self, context: Context) -> None:
        self.node = rclpy.create_node("view_check", context=context)
        self.states: dict[int, tuple[float, ...]] = {}
        self.commands: dict[tuple[str, int], float] = {}
        self.reference: dict[int, tuple[float, ...]] = {}
        # /cnc/joint_states only once the plant runs: before that this node would count among
        # the plant's min_subscribers in place of the monitor.
        self._states_subscribed = False
        for axis in AXES:
            self.node.create_subscription(JointState, command_topic(axis),
                                          functools.partial(self._on_command, axis), STREAM_QOS,
                                          raw=True)
        self.node.create_subscription(JointTrajectory, REFERENCE_TOPIC, self._on_reference,
                                      REFERENCE_QOS)
        self.executor = make_executor("single", context=context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.running = True
        self.thread.start()

    def _spin(self) -> None:
        while self.running:
            self.executor.spin_once(timeout_sec=0.05)

    def _on_state(self, data: bytes) -> None:
        msg = decode_joint_state(data)
        self.states[sample_of(msg.sec, msg.nanosec, TS)] = tuple(
            msg.position[msg.name.index(a)] for a in AXES)

    def _on_command(self, axis: str, data: bytes) -> None:
        if not self._states_subscribed:
            self._states_subscribed = True
            self.node.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_state,
                                          STREAM_QOS, raw=True)
        msg = decode_joint_state(data)
        self.commands[(axis, sample_of(msg.sec, msg.nanosec, TS))] = msg.effort[0]

    def _on_reference(self, msg: JointTrajectory) -> None:
        chunk = decode_reference(msg, TS)
        columns = [chunk.names.index(a) for a in AXES]
        for i, row in enumerate(chunk.position[:, columns]):
            self.reference[chunk.start + i] = tuple(float(v) for v in row)

    def switch(self, node: str, law: str) -> None:
        client = AsyncParameterClient(self.node, node)
        client.set_parameters([Parameter("controller", value=law)])

    def stop(self) -> None:
        self.running = False
        self.thread.join(timeout=5.0)
        self.node.destroy_node()


async def _client(port: int, on_laws_known: Any, timeout: float) -> dict[str, list[Any]]:
    """Subscribe to every advertised channel; return the decoded messages by topic.

    ``on_laws_known`` is called once the view has shown the law of every axis (it asks the axis
    nodes at start-up; a switch before its answer would show as the initial law).
    """
    received: dict[str, list[Any]] = defaultdict(list)
    laws_known = False
    topics: dict[int, str] = {}
    deadline = time.monotonic() + timeout
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS,
                                  max_size=None) as socket:
        try:
            while time.monotonic() < deadline:
                raw = await asyncio.wait_for(socket.recv(), deadline - time.monotonic())
                if isinstance(raw, str):
                    message = json.loads(raw)
                    if message.get("op") == "advertise":
                        fresh = [c for c in message["channels"] if c["id"] not in topics]
                        for channel in fresh:
                            topics[channel["id"]] = channel["topic"]
                        await socket.send(json.dumps({"op": "subscribe", "subscriptions": [
                            {"id": c["id"], "channelId": c["id"]} for c in fresh]}))
                    continue
                assert raw[0] == MESSAGE_DATA, f"unexpected binary opcode {raw[0]}"
                subscription, _log_time = struct.unpack_from("<IQ", raw, 1)
                topic = topics[subscription]
                payload = json.loads(raw[13:])
                if not laws_known and topic == "/cnc/view/law" and set(payload["laws"]) == set(
                        AXES):
                    laws_known = True
                    on_laws_known()
                received[topic].append(payload)
        except websockets.ConnectionClosed:
            pass  # the view exits at the end of the run
    return dict(received)


def test_view_channels_match_the_topics_at_the_same_sample(tmp_path: Path,
                                                           ros_context: Context) -> None:
    assert VIEW.exists(), "cnc_view is not built; run scripts/setup.sh"
    record = TopicRecord(ros_context)
    view = subprocess.Popen([str(VIEW), "--ros-args", "-p", "port:=0", "-p",
                             f"magnification:={MAGNIFICATION}"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    job = None
    try:
        line = read_until(view, "Foxglove WebSocket server on ws://127.0.0.1:", timeout=60.0)
        port = int(line.rsplit(":", 1)[1])
        # A long program (two circles) so the client is surely connected mid-run.
        job = start_job({"name": "view", "program": "contours/test_part.yaml",
                         "execution": "isolated"}, tmp_path / "run")
        messages = asyncio.run(_client(port, lambda: record.switch("axis_x", "feedforward"),
                                       timeout=120.0))
        output = finish(job, timeout=120.0)
        assert job.returncode == 0, output
        view.wait(timeout=30.0)
    finally:
        record.stop()
        for process in (view, job):
            if process is not None and process.poll() is None:
                process.kill()
                process.wait()
    assert set(messages) == CHANNELS, f"channels received: {sorted(messages)}"
    trace = np.load(tmp_path / "run" / "trace.npz")
    _check_axes(messages, record, len(trace["k"]))
    _check_contour(messages, record, trace["contour_error_um"])
    _check_law(messages["/cnc/view/law"])
    statuses = [s for m in messages["/cnc/view/diagnostics"] for s in m["status"]]
    assert {"cnc/contour", "cnc/plant"} <= {s["name"] for s in statuses}
    contour = [s for s in statuses if s["name"] == "cnc/contour" and s["message"] == "running"]
    assert contour, "the monitor's running statuses were not forwarded"


def _check_axes(messages: dict[str, list[Any]], record: TopicRecord, n_samples: int) -> None:
    for i, axis in enumerate(AXES):
        frames = messages[f"/cnc/view/axis/{axis}"]
        ks = [f["k"] for f in frames]
        assert ks == sorted(set(ks))
        assert all(k % EVERY == 0 for k in ks), "frames must be the decimated samples"
        # The view shows (nearly) every decimated sample of the run from the client's start.
        shown = len(range(ks[0], n_samples, EVERY))
        assert len(frames) >= 0.8 * shown, (len(frames), shown)
        # Compared where the test-side node saw the same sample: it subscribes to
        # /cnc/joint_states only once the plant runs (see TopicRecord), may match the writers
        # after the view did, and its Python callbacks can fall behind on a loaded machine.
        seen = [f for f in frames if f["k"] in record.states and f["k"] in record.reference
                and (axis, f["k"]) in record.commands]
        assert len(seen) > 20
        for frame in seen:
            k = frame["k"]
            assert frame["time_s"] == pytest.approx(k * TS, abs=1e-12)
            assert frame["position_mm"] == record.states[k][i]
            assert frame["reference_mm"] == record.reference[k][i]
            assert frame["command_v"] == record.commands[(axis, k)]
            expected = (record.reference[k][i] - record.states[k][i]) * 1000.0
            assert frame["following_error_um"] == pytest.approx(expected, abs=1e-9)


def _check_contour(messages: dict[str, list[Any]], record: TopicRecord,
                   contour_um: np.ndarray) -> None:
    for frame in messages["/cnc/view/contour"]:
        # The monitor's trace is the reference for the contour error at the same sample.
        assert frame["contour_error_um"] == pytest.approx(contour_um[frame["k"]], abs=1e-6)
        assert frame["max_contour_error_um"] >= frame["contour_error_um"]
    for frame in [f for f in messages["/cnc/view/xy"] if f["k"] in record.states]:
        k = frame["k"]
        measured = np.array([frame["measured_mm"]["x"], frame["measured_mm"]["y"]])
        np.testing.assert_array_equal(measured, record.states[k])
        magnified = np.array([frame["magnified_mm"]["x"], frame["magnified_mm"]["y"]])
        # magnified = q + M (p - q): it lies (M - 1) contour errors beyond the measured point.
        shift_um = float(np.hypot(*(magnified - measured))) * 1000.0
        expected = (MAGNIFICATION - 1.0) * contour_um[k]
        assert shift_um == pytest.approx(expected, abs=1e-3 * MAGNIFICATION)


def _check_law(laws: list[Any]) -> None:
    last = laws[-1]
    assert last["laws"] == {"x": "feedforward", "y": "p"}
    assert [(s["axis"], s["from"], s["to"]) for s in last["switches"]] == [
        ("x", "p", "feedforward")]
    assert all(math.isfinite(m["k"]) for m in laws)
