"""Recording a run into a rosbag2 and reporting it (cnc record, cnc report).

A recorder process is started before the graph; the graph is launched like ``cnc run`` does,
except that the plant waits for one more joint_states subscriber (the recorder), so the bag
cannot miss the first samples. The report of the bag must reproduce the contour monitor's
online results.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rclpy
import yaml
from graph_helpers import CNC, finish, read_until, run_job, write_scenario
from PIL import Image
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from cnc_tools.launching.scenario import ScenarioError, scenario_from_dict

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
# A line, then a CCW and a CW circle of 5 mm radius: about 3 s of samples at 1 ms.
PROGRAM = {"feedrate": 2000.0, "acceleration": 1000.0, "settle_time": 0.3, "segments": [
    {"type": "line", "start": [0.0, 0.0], "end": [5.0, 0.0]},
    {"type": "arc", "end": [5.0, 0.0], "center": [10.0, 0.0], "direction": "ccw"},
    {"type": "arc", "end": [5.0, 0.0], "center": [10.0, 0.0], "direction": "cw"}]}
SCENARIO = {"name": "bag", "program": PROGRAM, "execution": "isolated"}
TOPICS = ("/cnc/program", "/cnc/joint_states")

# The graph of ``cnc run`` with argv[3] more joint_states subscribers for the plant to wait for
# (the recorder, and the test's own counter).
DRIVER = """
import sys
from pathlib import Path
from cnc_tools.launching.launcher import launch
from cnc_tools.launching.scenario import (
    build_graph,
    load_scenario,
    node_parameters,
    write_params_file,
)
scenario, run_dir = load_scenario(Path(sys.argv[1])), Path(sys.argv[2])
params = node_parameters(scenario, run_dir)
params["plant"]["min_subscribers"] += int(sys.argv[3])
params_file = write_params_file(params, run_dir / "params.yaml")
sys.exit(launch(build_graph(params, params_file), execution=scenario.execution, workdir=run_dir))
"""


@dataclass
class Recorded:
    """A finished run with its bag."""

    run_dir: Path
    bag: Path
    graph_output: str
    recorder_output: str
    published: list[bytes]  # what the test's own subscriber received from the plant

    @property
    def results(self) -> dict[str, Any]:
        return json.loads((self.run_dir / "results.json").read_text())


def _start(command: list[str]) -> subprocess.Popen[str]:
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)


def _start_pair(run_dir: Path, storage: str, extra_subscribers: int = 1) -> tuple[
        subprocess.Popen[str], subprocess.Popen[str], Path]:
    run_dir.mkdir(parents=True, exist_ok=True)
    bag = run_dir / "bag"
    recorder = _start([str(CNC), "record", "--out", str(bag), "--storage", storage,
                       "--topics", *TOPICS])
    read_until(recorder, "recording to", 30.0)
    driver = run_dir / "driver.py"
    driver.write_text(DRIVER)
    scenario = write_scenario(run_dir / "scenario.yaml", SCENARIO)
    graph = _start([sys.executable, str(driver), str(scenario), str(run_dir),
                    str(extra_subscribers)])
    return recorder, graph, bag


def _stop(process: subprocess.Popen[str]) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()


class Counter:
    """A test-side raw joint_states subscriber: what the plant published, independently."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context, args=[])
        self.node = rclpy.create_node("bag_test_counter", context=self.context)
        self.messages: list[bytes] = []
        qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(JointState, "/cnc/joint_states", self.messages.append,
                                      qos, raw=True)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._running = True
        self._thread.start()

    def _spin(self) -> None:
        while self._running:
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=5.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Recorded:
    """A full run of SCENARIO recorded into an mcap bag (the recorder stopped after the end)."""
    counter = Counter()
    recorder, graph, bag = _start_pair(tmp_path_factory.mktemp("recorded") / "run", "mcap", 2)
    try:
        graph_output = finish(graph, 90.0)
        assert graph.returncode == 0, graph_output
        time.sleep(0.3)  # the last samples are acked before the plant exits; margin anyway
        recorder.send_signal(signal.SIGINT)
        recorder_output = finish(recorder, 20.0)
        assert recorder.returncode == 0, recorder_output
    finally:
        _stop(graph)
        _stop(recorder)
        counter.close()
    return Recorded(bag.parent, bag, graph_output, recorder_output, counter.messages)


def _bag_counts(bag: Path) -> dict[str, int]:
    with Reader(bag) as reader:
        return {c.topic: c.msgcount for c in reader.connections}


def _bag_messages(bag: Path) -> list[bytes]:
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == "/cnc/joint_states"]
        return [bytes(raw) for _, _, raw in reader.messages(connections=conns)]


def _samples(messages: list[bytes]) -> np.ndarray:
    """Sample index (stamp / 1 ms) of each joint_states message."""
    stamps = []
    for raw in messages:
        msg: Any = TYPESTORE.deserialize_cdr(raw, "sensor_msgs/msg/JointState")
        stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
    return np.asarray(stamps, dtype=np.int64) // 1_000_000


def _assert_samples_in_order(messages: list[bytes], n: int) -> int:
    """Every sample 0..n-1 is there, in order; repeats are resends (same bytes, same sample).

    Returns:
        The number of resends.
    """
    k = _samples(messages)
    assert np.all(np.diff(k) >= 0), "samples out of order"
    np.testing.assert_array_equal(np.unique(k), np.arange(n))
    first = {int(s): raw for s, raw in zip(k[::-1], messages[::-1], strict=True)}
    assert all(raw == first[int(s)] for s, raw in zip(k, messages, strict=True))
    return len(messages) - n


def _report(bag: Path, out: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(CNC), "report", str(bag), "--out", str(out)], capture_output=True,
                          text=True, timeout=120, check=False)


def test_the_bag_holds_every_sample_once(recorded: Recorded) -> None:
    n = recorded.results["n_samples"]
    counts = _bag_counts(recorded.bag)
    bag = _bag_messages(recorded.bag)
    # The plant re-publishes a sample it waits on (resend_period): the bag holds exactly what
    # it published, which the test's own subscriber saw too, byte for byte.
    assert bag == recorded.published
    resends = _assert_samples_in_order(bag, n)
    print(f"n_samples {n}, bag {len(bag)} joint_states, resends {resends}")
    assert counts == {"/cnc/program": 1, "/cnc/joint_states": n + resends}
    assert f"/cnc/joint_states: {n + resends}" in recorded.recorder_output
    metadata = yaml.safe_load((recorded.bag / "metadata.yaml").read_text())
    info = metadata["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    with Reader(recorded.bag) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert qos["/cnc/program"][0].durability.name == "TRANSIENT_LOCAL"
    assert qos["/cnc/joint_states"][0].reliability.name == "RELIABLE"


def _close(a: float | None, b: float | None, tol_um: float = 1e-9) -> bool:
    """Equal within ``tol_um`` µm; None (no samples, NaN in the JSON) only equals None."""
    if a is None or b is None:
        return a is b
    return abs(a - b) <= tol_um


def test_the_report_equals_the_online_results(recorded: Recorded, tmp_path: Path) -> None:
    done = _report(recorded.bag, tmp_path / "report")
    assert done.returncode == 0, done.stderr
    assert "report: read" in done.stdout
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    online = recorded.results
    assert report["n_samples"] == online["n_samples"]
    for key in ("max_um", "rms_um", "mean_abs_um"):
        assert abs(report["overall"][key] - online["overall"][key]) <= 1e-9, key
    assert len(report["segments"]) == len(online["segments"]) == 4
    for mine, theirs in zip(report["segments"], online["segments"], strict=True):
        assert mine["samples"] == theirs["samples"]
        assert mine["steady_samples"] == theirs["steady_samples"]
        for key in ("max_um", "rms_um", "mean_abs_um", "steady_max_um"):
            assert _close(mine[key], theirs[key]), (mine["index"], key, mine[key], theirs[key])
        for a, b in zip(mine["steady_following_um"], theirs["steady_following_um"], strict=True):
            assert _close(a, b), (mine["index"], a, b)
    circles = report["circles"]
    assert [c["direction"] for c in circles] == ["ccw", "cw"]
    for circle in circles:
        assert circle["circular_deviation_um"] > 0.0
        assert circle["radial_min_um"] <= circle["radial_median_um"] <= circle["radial_max_um"]
        assert set(circle["reversal_spike_um"]) <= {"0", "90", "180", "270"}
    assert set(report["circles_by_direction"]) == {"ccw", "cw"}


def test_the_report_draws_three_non_blank_plots(recorded: Recorded, tmp_path: Path) -> None:
    done = _report(recorded.bag, tmp_path / "report")
    assert done.returncode == 0, done.stderr
    for name in ("xy_path.png", "contour_error.png", "polar.png"):
        path = tmp_path / "report" / name
        assert path.stat().st_size > 10_000, name
        pixels = np.asarray(Image.open(path).convert("L"), dtype=float)
        assert pixels.var() > 0.0, name


def test_a_recorder_stopped_mid_run_keeps_what_it_received(tmp_path: Path) -> None:
    recorder, graph, bag = _start_pair(tmp_path / "run", "sqlite3")
    try:
        read_until(graph, "every axis answered sample 0, running", 60.0)
        time.sleep(0.5)
        recorder.send_signal(signal.SIGTERM)
        recorder_output = finish(recorder, 20.0)
        graph_output = finish(graph, 90.0)
    finally:
        _stop(graph)
        _stop(recorder)
    assert recorder.returncode == 0, recorder_output
    assert graph.returncode == 0, graph_output
    n = json.loads((tmp_path / "run" / "results.json").read_text())["n_samples"]
    got = _bag_counts(bag)["/cnc/joint_states"]
    assert f"/cnc/joint_states: {got}" in recorder_output  # the bag holds all it received
    messages = _bag_messages(bag)
    assert len(messages) == got
    k = _samples(messages)
    print(f"stopped after {got} messages, samples 0..{k.max()} of {n}")
    assert 0 < k.max() < n - 1, (got, n)
    _assert_samples_in_order(messages, int(k.max()) + 1)  # a gap-free prefix of the run


# ----------------------------------------------------------------- bad bags (no ROS graph)
def _write_bag(path: Path, topics: dict[str, str]) -> Path:
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for topic, msgtype in topics.items():
            conn = writer.add_connection(topic, msgtype, typestore=TYPESTORE)
            message = TYPESTORE.types[msgtype](data="x") if msgtype.endswith("String") else None
            if message is not None:
                writer.write(conn, 1, TYPESTORE.serialize_cdr(message, msgtype))
    return path


def _assert_one_line_error(bag: Path, tmp_path: Path, expected: str) -> None:
    done = _report(bag, tmp_path / "out")
    assert done.returncode == 2, (done.stdout, done.stderr)
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("error: "), done.stderr
    assert "Traceback" not in done.stderr + done.stdout
    assert expected in lines[0], lines[0]


def _mcap(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


@pytest.mark.parametrize("damage", ["truncated", "corrupt", "no_metadata"])
def test_a_damaged_bag_is_one_line_error(recorded: Recorded, tmp_path: Path,
                                         damage: str) -> None:
    bag = tmp_path / "bag"
    shutil.copytree(recorded.bag, bag)
    data = _mcap(bag).read_bytes()
    if damage == "truncated":
        _mcap(bag).write_bytes(data[: len(data) // 2])
    elif damage == "corrupt":
        _mcap(bag).write_bytes(b"\xff" * 64 + data[64:])
    else:
        (bag / "metadata.yaml").unlink()
    _assert_one_line_error(bag, tmp_path, "bag ")


def test_a_foreign_directory_is_one_line_error(tmp_path: Path) -> None:
    bag = tmp_path / "foreign"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("hello: [unclosed\n")
    _assert_one_line_error(bag, tmp_path, "unreadable")


def test_an_unknown_topic_is_one_line_error(tmp_path: Path) -> None:
    bag = _write_bag(tmp_path / "chatter", {"/chatter": "std_msgs/msg/String",
                                            "/cnc/program": "std_msgs/msg/String"})
    _assert_one_line_error(bag, tmp_path, "topic /cnc/joint_states not found")


def test_a_wrong_type_is_one_line_error(tmp_path: Path) -> None:
    bag = _write_bag(tmp_path / "wrong", {"/cnc/program": "std_msgs/msg/String",
                                          "/cnc/joint_states": "std_msgs/msg/String"})
    _assert_one_line_error(bag, tmp_path, "has type std_msgs/msg/String, expected "
                                          "sensor_msgs/msg/JointState")


# ----------------------------------------------------------------- the main job records
def test_the_main_job_records_and_reports_its_run(tmp_path: Path) -> None:
    run = run_job(SCENARIO, tmp_path / "run", "--record")
    assert run.code == 0, run.output
    bag, report_dir = tmp_path / "run" / "bag", tmp_path / "run" / "report"
    assert f"bag: {bag}" in run.output
    assert f"report: {report_dir}" in run.output
    online = run.results
    resends = _assert_samples_in_order(_bag_messages(bag), online["n_samples"])
    report = json.loads((report_dir / "report.json").read_text())
    print(f"job: {online['n_samples']} samples, {resends} resends, {run.elapsed:.1f} s")
    for key in ("max_um", "rms_um", "mean_abs_um"):
        assert _close(report["overall"][key], online["overall"][key]), key
    assert all((report_dir / n).stat().st_size > 10_000
               for n in ("xy_path.png", "contour_error.png", "polar.png"))


def test_the_record_key_must_be_a_boolean() -> None:
    with pytest.raises(ScenarioError, match="record='yes' must be true or false"):
        scenario_from_dict({"record": "yes"})
    assert scenario_from_dict({"record": True}).record
