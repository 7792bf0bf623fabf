"""Playing a rosbag2 back into the graph (cnc play).

The test writes a small bag itself (rosbags Writer, CDR from rclpy): 200 messages at 1 ms
alternating between a JointState and a String topic, plus a few recorded /clock messages. A
test-side raw subscriber checks what the player publishes: every message, in order per topic,
byte for byte. No timing assertions (the VM stalls at times); order and content only.
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from typing import TYPE_CHECKING, Any

import pytest
import rclpy
from graph_helpers import CNC, finish, read_until
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from cnc_tools.bags.record import to_bag_qos

if TYPE_CHECKING:
    from collections.abc import Iterator
    from pathlib import Path

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
STATES, CHATTER, CLOCK = "/play/joint_states", "/play/chatter", "/clock"
TYPES = {STATES: (JointState, "sensor_msgs/msg/JointState"),
         CHATTER: (String, "std_msgs/msg/String"),
         CLOCK: (Clock, "rosgraph_msgs/msg/Clock")}
BASE_NS = 1_700_000_000_000_000_000
N_MESSAGES, SPACING_NS, N_CLOCK = 200, 1_000_000, 5
Bag = dict[str, list[tuple[int, bytes]]]  # topic -> (receive time ns, CDR bytes), in order


def _message(i: int) -> tuple[str, Any]:
    if i % 2:
        return CHATTER, String(data=f"message {i}")
    msg = JointState(name=["x", "y"], position=[0.1 * i, -0.1 * i])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(BASE_NS + i * SPACING_NS,
                                                            1_000_000_000)
    return STATES, msg


def _content() -> Bag:
    content: Bag = {STATES: [], CHATTER: [], CLOCK: []}
    for i in range(N_MESSAGES):
        topic, msg = _message(i)
        content[topic].append((BASE_NS + i * SPACING_NS, serialize_message(msg)))
    for i in range(N_CLOCK):  # a recorded clock far from the bag time: never its values
        msg = Clock()
        msg.clock.sec = 999 + i
        content[CLOCK].append((BASE_NS + i * SPACING_NS + 500_000, serialize_message(msg)))
    return content


def _write(path: Path, content: Bag) -> None:
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    stream = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    records = sorted((t, topic, raw) for topic, rows in content.items() for t, raw in rows)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {topic: writer.add_connection(
            topic, TYPES[topic][1], typestore=TYPESTORE,
            offered_qos_profiles=[to_bag_qos(latched if topic == CHATTER else stream)])
            for topic in content}
        for t, topic, raw in records:
            writer.write(conns[topic], t, raw)


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Bag]:
    content = _content()
    path = tmp_path_factory.mktemp("play") / "bag"
    _write(path, content)
    return path, content


class Listener:
    """A test-side raw subscriber of some topics (what the player published, per topic)."""

    def __init__(self, topics: list[str]) -> None:
        self.context = Context()
        rclpy.init(context=self.context, args=[])
        self.node = rclpy.create_node("play_test_listener", context=self.context)
        self.received: dict[str, list[bytes]] = {t: [] for t in topics}
        qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        for topic in topics:
            kind = TYPES.get(topic, TYPES[STATES if "states" in topic else CHATTER])[0]
            self.node.create_subscription(kind, topic, self.received[topic].append, qos,
                                          raw=True)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._running:
            self.executor.spin_once(timeout_sec=0.05)

    def wait_for(self, counts: dict[str, int], timeout: float = 5.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(len(self.received[t]) >= n for t, n in counts.items()):
                break
            time.sleep(0.02)
        time.sleep(0.1)  # anything extra would show now

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=5.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def listen() -> Iterator[Any]:
    listeners: list[Listener] = []

    def make(*topics: str) -> Listener:
        listeners.append(Listener(list(topics)))
        return listeners[-1]

    yield make
    for listener in listeners:
        listener.close()


def _play(bag: Path, *extra: str, timeout: float = 30.0) -> str:
    process = subprocess.Popen([str(CNC), "play", str(bag), "--wait-for-subscribers", "1",
                                *extra], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True, start_new_session=True)
    output = finish(process, timeout)
    assert process.returncode == 0, output
    assert "warning" not in output, output
    return output


def _raw(rows: list[tuple[int, bytes]]) -> list[bytes]:
    return [raw for _, raw in rows]


def _decoded(received: dict[str, list[bytes]]) -> dict[str, list[Any]]:
    """The messages per topic (DDS pads the CDR to 4 bytes: the content is compared)."""
    return {t: [deserialize_message(raw, TYPES.get(t, TYPES[CHATTER])[0]) for raw in rows]
            for t, rows in received.items()}


def _same(received: dict[str, list[bytes]], expected: dict[str, list[bytes]]) -> None:
    assert {t: len(v) for t, v in received.items()} == {t: len(v) for t, v in expected.items()}
    assert _decoded(received) == _decoded(expected)


def test_every_message_is_played_in_order(bag: tuple[Path, Bag], listen: Any) -> None:
    path, content = bag
    listener = listen(STATES, CHATTER, CLOCK)
    output = _play(path, "--rate", "2")
    expected = {t: _raw(rows) for t, rows in content.items()}
    listener.wait_for({t: len(v) for t, v in expected.items()})
    _same(listener.received, expected)  # the recorded /clock too: no --clock
    assert f"done, {N_MESSAGES + N_CLOCK} messages published" in output
    assert "String" not in output  # progress lines only


def test_only_the_selected_topic_is_played(bag: tuple[Path, Bag], listen: Any) -> None:
    path, content = bag
    listener = listen(STATES, CHATTER)
    _play(path, "--topics", CHATTER)
    listener.wait_for({CHATTER: len(content[CHATTER])})
    _same(listener.received, {CHATTER: _raw(content[CHATTER]), STATES: []})


def test_a_remapped_topic_arrives_on_its_new_name(bag: tuple[Path, Bag], listen: Any) -> None:
    path, content = bag
    moved = "/moved/chatter"
    listener = listen(STATES, CHATTER, moved)
    output = _play(path, "--topics", STATES, CHATTER, "--remap", f"{CHATTER}:={moved}")
    listener.wait_for({STATES: len(content[STATES]), moved: len(content[CHATTER])})
    _same(listener.received, {STATES: _raw(content[STATES]), CHATTER: [],
                              moved: _raw(content[CHATTER])})
    assert f"{CHATTER}->{moved}" in output


def test_two_loops_from_an_offset_play_the_tail_twice(bag: tuple[Path, Bag],
                                                      listen: Any) -> None:
    path, content = bag
    listener = listen(STATES)
    _play(path, "--topics", STATES, "--loops", "2", "--start-offset", "0.1")
    tail = [raw for t, raw in content[STATES] if t >= BASE_NS + 100 * SPACING_NS]
    assert 0 < len(tail) < len(content[STATES])
    listener.wait_for({STATES: 2 * len(tail)})
    _same(listener.received, {STATES: tail + tail})


def test_clock_publishes_the_bag_time_and_drops_the_recorded_clock(
        bag: tuple[Path, Bag], listen: Any) -> None:
    path, content = bag
    listener = listen(STATES, CHATTER, CLOCK)
    _play(path, "--clock")
    stamps = sorted(t for topic in (STATES, CHATTER) for t, _ in content[topic])
    listener.wait_for({CLOCK: len(stamps), STATES: len(content[STATES])})
    clocks = [deserialize_message(raw, Clock).clock for raw in listener.received[CLOCK]]
    assert [c.sec * 1_000_000_000 + c.nanosec for c in clocks] == stamps
    _same({t: listener.received[t] for t in (STATES, CHATTER)},
          {t: _raw(content[t]) for t in (STATES, CHATTER)})


def test_a_stop_signal_ends_an_endless_loop_cleanly(bag: tuple[Path, Bag], listen: Any) -> None:
    path, _ = bag
    listener = listen(CHATTER)
    process = subprocess.Popen([str(CNC), "play", str(path), "--loop", "--topics", CHATTER,
                                "--wait-for-subscribers", "1"], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        read_until(process, "playing", 30.0)
        listener.wait_for({CHATTER: 150}, timeout=10.0)  # more than one pass (100)
        process.send_signal(signal.SIGTERM)
        output, _ = process.communicate(timeout=20.0)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
    assert process.returncode == 0, output
    assert "play: done" in output
    assert len(listener.received[CHATTER]) >= 150


# ----------------------------------------------------------------- errors (no ROS graph)
def _foreign(tmp_path: Path) -> Path:
    path = tmp_path / "foreign"
    path.mkdir()
    (path / "metadata.yaml").write_text("hello: [unclosed\n")
    return path


@pytest.mark.parametrize(("case", "expected"), [
    ("missing", "not a directory"),
    ("foreign", "unreadable"),
    ("topic", f"topic /nope not found (topics: {CLOCK}, {CHATTER}, {STATES})"),
    ("remap", "topic /nope not found"),
    ("rate", "--rate 0.0 must be > 0"),
])
def test_a_bad_bag_or_topic_is_one_line_error(bag: tuple[Path, Bag], tmp_path: Path,
                                              case: str, expected: str) -> None:
    path = {"missing": tmp_path / "none", "foreign": _foreign(tmp_path)}.get(case, bag[0])
    extra = {"topic": ["--topics", "nope"], "remap": ["--remap", "/nope:=/x"],
             "rate": ["--rate", "0"]}.get(case, [])
    done = subprocess.run([str(CNC), "play", str(path), *extra], capture_output=True,
                          text=True, timeout=60, check=False)
    assert done.returncode == 2, (done.stdout, done.stderr)
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("error: "), done.stderr
    assert "Traceback" not in done.stderr + done.stdout
    assert expected in lines[0], lines[0]
