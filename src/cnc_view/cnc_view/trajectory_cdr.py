"""Read the positions of a serialized trajectory_msgs/JointTrajectory (CDR, no ROS imports).

Building rclpy's message objects for a reference chunk (one JointTrajectoryPoint object per
sample, four arrays each) cost the view more than everything else it does per sample; the view
needs only the joint names, the first sample's stamp and the positions. Walking the points one by
one in Python still cost it about 6 ms a chunk (2 % of a core); the interpolator's points all
have the same layout (from the second on, whose alignment the first may not share), so those
are read as strided numpy views, their sequence counts checked in one vectorized pass; a chunk
whose points differ is walked point by point.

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


class _PointLayout(NamedTuple):
    """Where one point's fields lie: the four sequence counts, the positions, time_from_start."""

    counts: tuple[int, int, int, int]
    positions: int
    time: int
    end: int


def _point(data: bytes, offset: int) -> tuple[_PointLayout, tuple[float, ...], int]:
    """Read one point at ``offset``: its layout, positions and time_from_start (ns)."""
    counts = []
    row: tuple[float, ...] = ()
    positions = 0
    for field in range(4):  # positions, velocities, accelerations, effort
        counts.append(_align(offset, 4))
        values, offset = _doubles(data, offset)
        if field == 0:
            row, positions = values, offset - 8 * len(values)
    time = _align(offset, 4)
    t_sec, t_nanosec = _STAMP.unpack_from(data, time)
    layout = _PointLayout((counts[0], counts[1], counts[2], counts[3]), positions, time, time + 8)
    return layout, row, t_sec * 1_000_000_000 + t_nanosec


def _strided(data: bytes, dtype: str, offset: int, stride: int, shape: tuple[int, ...]
             ) -> np.ndarray:
    strides = (stride,) if len(shape) == 1 else (stride, np.dtype(dtype).itemsize)
    return np.ndarray(shape, dtype=dtype, buffer=data, offset=offset, strides=strides)


def _uniform_points(data: bytes, first: _PointLayout, second: _PointLayout, n_points: int,
                    n_names: int) -> tuple[np.ndarray, tuple[int, ...]] | None:
    """Positions and time offsets of points laid out like the first two; None if they are not."""
    stride = first.end - first.counts[0]
    shifted = [b - a for a, b in zip((*first.counts, first.positions, first.time),
                                     (*second.counts, second.positions, second.time),
                                     strict=True)]
    if stride % 8 or any(d != stride for d in shifted) or \
            first.counts[0] + stride * n_points > len(data):
        return None
    counts = [_strided(data, "<u4", c, stride, (n_points,)) for c in first.counts]
    if any(np.any(c != c[0]) for c in counts) or int(counts[0][0]) != n_names:
        return None
    positions = _strided(data, "<f8", first.positions, stride, (n_points, n_names)).copy()
    sec = _strided(data, "<i4", first.time, stride, (n_points,)).astype(np.int64)
    nanosec = _strided(data, "<u4", first.time + 4, stride, (n_points,)).astype(np.int64)
    return positions, tuple((sec * 1_000_000_000 + nanosec).tolist())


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
    offsets: list[int] = []
    for i in range(n_points):
        layout, row, time_ns = _point(data, offset)
        if len(row) != n_names:
            raise ValueError(f"reference point {i} has {len(row)} positions for {n_names} axes")
        positions[i] = row
        offsets.append(time_ns)
        offset = layout.end
        if i == 0 and n_points >= 3:
            # The first point's alignment may differ from the rest's (its start is wherever the
            # names end); from the second point on a uniform chunk repeats one layout.
            second, _, _ = _point(data, offset)
            third, _, _ = _point(data, second.end)
            uniform = _uniform_points(data, second, third, n_points - 1, n_names)
            if uniform is not None:
                positions[1:] = uniform[0]
                offsets.extend(uniform[1])
                break
    return TrajectoryPositions(int(sec), int(nanosec), tuple(names), positions, tuple(offsets))
