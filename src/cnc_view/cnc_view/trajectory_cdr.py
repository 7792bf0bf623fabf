"""Read the positions of a serialized trajectory_msgs/JointTrajectory (CDR, no ROS imports).

Building rclpy's message objects for a reference chunk (one JointTrajectoryPoint object per
sample, four arrays each) cost the view more than everything else it does per sample; the view
needs only the joint names, the first sample's stamp and the positions.

Layout (CDR little endian after the 4-byte encapsulation header; alignment counts from there):
header (int32 sec, uint32 nanosec, string frame_id), joint_names (sequence<string>), points
(sequence of: positions, velocities, accelerations, effort as sequence<double>, then
time_from_start as int32 sec, uint32 nanosec).
"""

from __future__ import annotations

import struct
from typing import NamedTuple

import numpy as np

__all__ = ["TrajectoryPositions", "decode_trajectory_positions"]

_UINT32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_ORIGIN = 4  # CDR alignment counts from the end of the encapsulation header


class TrajectoryPositions(NamedTuple):
    """What the view reads of a reference chunk.

    Attributes:
        sec: Header stamp, whole seconds (the first point's sample time).
        nanosec: Header stamp, nanoseconds.
        names: Joint names.
        positions: Positions, shape (points, joints), mm.
        offsets_ns: Each point's time_from_start, ns.
    """

    sec: int
    nanosec: int
    names: tuple[str, ...]
    positions: np.ndarray
    offsets_ns: tuple[int, ...]


def _align(offset: int, size: int) -> int:
    return offset + (-(offset - _ORIGIN)) % size


def _count(data: bytes, offset: int) -> tuple[int, int]:
    offset = _align(offset, 4)
    (count,) = _UINT32.unpack_from(data, offset)
    return count, offset + 4


def _string(data: bytes, offset: int) -> tuple[str, int]:
    size, offset = _count(data, offset)
    if size < 1 or offset + size > len(data):
        raise ValueError(f"string of {size} bytes at offset {offset} overruns the buffer")
    return data[offset : offset + size - 1].decode(), offset + size


def _doubles(data: bytes, offset: int) -> tuple[tuple[float, ...], int]:
    count, offset = _count(data, offset)
    if not count:
        return (), offset
    offset = _align(offset, 8)
    if offset + 8 * count > len(data):
        raise ValueError(f"{count} doubles at offset {offset} overrun the buffer")
    return struct.unpack_from(f"<{count}d", data, offset), offset + 8 * count


def decode_trajectory_positions(data: bytes) -> TrajectoryPositions:
    """Return the stamp, joint names, positions and time offsets of a serialized chunk.

    Raises:
        ValueError: the buffer is truncated, not little endian, or a point's positions do not
            match the joint names.
    """
    if len(data) < 12 or data[1] != 1:
        raise ValueError("not a CDR little-endian message")
    try:
        return _decode(data)
    except struct.error as error:
        raise ValueError(f"truncated JointTrajectory ({len(data)} bytes): {error}") from error


def _decode(data: bytes) -> TrajectoryPositions:
    sec, nanosec = _STAMP.unpack_from(data, _ORIGIN)
    _, offset = _string(data, _ORIGIN + 8)  # frame_id
    n_names, offset = _count(data, offset)
    names = []
    for _ in range(n_names):
        name, offset = _string(data, offset)
        names.append(name)
    n_points, offset = _count(data, offset)
    positions = np.empty((n_points, n_names))
    offsets = []
    for i in range(n_points):
        row, offset = _doubles(data, offset)
        if len(row) != n_names:
            raise ValueError(f"reference point {i} has {len(row)} positions for {n_names} axes")
        positions[i] = row
        for _ in range(3):  # velocities, accelerations, effort
            _, offset = _doubles(data, offset)
        offset = _align(offset, 4)
        t_sec, t_nanosec = _STAMP.unpack_from(data, offset)
        offset += 8
        offsets.append(t_sec * 1_000_000_000 + t_nanosec)
    return TrajectoryPositions(int(sec), int(nanosec), tuple(names), positions, tuple(offsets))
