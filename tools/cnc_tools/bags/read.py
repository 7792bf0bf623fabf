"""The thin layer that reads a contour run out of a rosbag2 (CDR decoding with rosbags).

Everything the report computes starts from :class:`RecordedRun`, plain arrays and the program
text; only this module touches the bag format. Any problem with the bag (missing, corrupt,
truncated, foreign, without the topics, wrong types) raises :class:`BagError` with one line.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

if TYPE_CHECKING:
    from pathlib import Path

__all__ = [
    "JOINT_STATES",
    "PROGRAM",
    "REFERENCE",
    "BagError",
    "RecordedReference",
    "RecordedRun",
    "one_line",
    "read_reference",
    "read_run",
]

PROGRAM = ("/cnc/program", "std_msgs/msg/String")
JOINT_STATES = ("/cnc/joint_states", "sensor_msgs/msg/JointState")
REFERENCE = ("/cnc/reference", "trajectory_msgs/msg/JointTrajectory")
Progress = Callable[[int, int], None]


class BagError(ValueError):
    """The bag cannot be read as a contour run; the message says why, in one line."""


@dataclass(frozen=True)
class RecordedRun:
    """The raw content of a recorded run.

    Attributes:
        program_text: Data of the first /cnc/program message (the run description JSON).
        stamp_ns: (M,) header stamps of the joint_states messages, ns.
        names: Joint names of each joint_states message.
        position: Joint positions of each message, mm (a list: lengths may differ).
        receive_ns: (M,) bag (receive) timestamps, ns.
    """

    program_text: str
    stamp_ns: np.ndarray
    names: list[list[str]]
    position: list[np.ndarray]
    receive_ns: np.ndarray


def one_line(error: BaseException) -> str:
    """Return ``error`` as one line: its type and its whitespace-collapsed message."""
    text = " ".join(str(error).split()) or type(error).__name__
    return f"{type(error).__name__}: {text}"


def _connection(reader: Any, topic: str, msgtype: str, path: Path) -> Any:
    found = [c for c in reader.connections if c.topic == topic]
    if not found:
        have = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
        raise BagError(f"bag {path}: topic {topic} not found (topics: {have})")
    if found[0].msgtype != msgtype:
        raise BagError(f"bag {path}: topic {topic} has type {found[0].msgtype}, "
                       f"expected {msgtype}")
    return found[0]


def _string_data(msg: Any) -> str:
    return str(msg.data)


def _read(reader: Any, path: Path, progress: Progress | None) -> RecordedRun:
    typestore = get_typestore(Stores.ROS2_JAZZY)
    program = _connection(reader, *PROGRAM, path)
    states = _connection(reader, *JOINT_STATES, path)
    texts = [_string_data(typestore.deserialize_cdr(raw, PROGRAM[1]))
             for _, _, raw in reader.messages(connections=[program])]
    if not texts:
        raise BagError(f"bag {path}: topic {PROGRAM[0]} holds no message")
    total = states.msgcount
    stamps, names, positions, receive = [], [], [], []
    for count, (_, t_ns, raw) in enumerate(reader.messages(connections=[states]), start=1):
        msg: Any = typestore.deserialize_cdr(raw, JOINT_STATES[1])
        stamps.append(int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec))
        names.append(list(msg.name))
        positions.append(np.asarray(msg.position, dtype=np.float64))
        receive.append(t_ns)
        if progress is not None:
            progress(count, total)
    return RecordedRun(texts[0], np.asarray(stamps, dtype=np.int64), names, positions,
                       np.asarray(receive, dtype=np.int64))


def read_run(path: Path, progress: Progress | None = None) -> RecordedRun:
    """Read the program and the joint states recorded in the bag at ``path``.

    Args:
        path: Bag directory (with metadata.yaml) of any rosbag2 version rosbags reads.
        progress: Called with (messages read, messages in the bag) per joint_states message.

    Raises:
        BagError: the bag is missing, corrupt, truncated or foreign, a topic is missing or has
            the wrong type.
    """
    if not path.is_dir():
        raise BagError(f"bag {path}: not a directory (a rosbag2 is a folder with metadata.yaml)")
    try:
        with Reader(path) as reader:
            return _read(reader, path, progress)
    except BagError:
        raise
    except Exception as error:  # a foreign/corrupt file fails in many ways
        raise BagError(f"bag {path}: unreadable ({one_line(error)})") from error


@dataclass(frozen=True)
class RecordedReference:
    """The reference stream of a recorded run, reassembled sample by sample.

    Attributes:
        program_text: The run description JSON (/cnc/program).
        names: Axis names, the column order.
        position: (N, axes) reference positions of samples 0..N-1, mm.
        velocity: (N, axes) reference velocities, mm/s.
        acceleration: (N, axes) reference accelerations, mm/s^2.
    """

    program_text: str
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


def _chunk_samples(msg: Any, period_ns: int) -> tuple[int, list[Any]]:
    start_ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
    first, rest = divmod(start_ns, period_ns)
    if rest:
        raise BagError(f"reference chunk stamped {start_ns} ns is off the {period_ns} ns grid")
    return first, list(msg.points)


def _assemble(reader: Any, path: Path, n: int, period_ns: int) -> RecordedReference:
    typestore = get_typestore(Stores.ROS2_JAZZY)
    connection = _connection(reader, *REFERENCE, path)
    names: tuple[str, ...] = ()
    data = np.full((3, n, 2), np.nan)
    for _, _, raw in reader.messages(connections=[connection]):
        msg: Any = typestore.deserialize_cdr(raw, REFERENCE[1])
        names = tuple(msg.joint_names)
        first, points = _chunk_samples(msg, period_ns)
        for i, point in enumerate(points):
            k = first + i
            if 0 <= k < n:
                data[:, k] = (point.positions, point.velocities, point.accelerations)
    missing = int(np.isnan(data[0, :, 0]).sum())
    if missing:
        raise BagError(f"bag {path}: {missing} of {n} reference samples were not recorded")
    return RecordedReference("", names, data[0], data[1], data[2])


def read_reference(path: Path) -> RecordedReference:
    """Read the run description and reassemble the reference samples 0..N-1 of a recorded run.

    Raises:
        BagError: the bag is unreadable, lacks /cnc/program or /cnc/reference, or misses
            reference samples.
    """
    program_text = read_run(path).program_text
    try:
        run = json.loads(program_text)
        n, ts = int(run["n_samples"]), float(run["ts"])
    except (ValueError, KeyError, TypeError) as error:
        raise BagError(f"bag {path}: malformed run description ({one_line(error)})") from error
    try:
        with Reader(path) as reader:
            reference = _assemble(reader, path, n, round(ts * 1e9))
    except BagError:
        raise
    except Exception as error:
        raise BagError(f"bag {path}: unreadable ({one_line(error)})") from error
    return RecordedReference(program_text, reference.names, reference.position,
                             reference.velocity, reference.acceleration)
