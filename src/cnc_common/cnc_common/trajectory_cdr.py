"""A trajectory_msgs/JointTrajectory reference chunk to and from CDR bytes (no ROS imports).

Building rclpy's message objects for a reference chunk (one JointTrajectoryPoint object per
sample, four arrays each) and serializing them cost the interpolator about 10 ms per 200-sample
chunk, and deserializing it cost each subscriber about 3 ms more: in a composed graph (one
executor thread) the plant's tick stalled 15-23 ms every 200 samples behind it. This module
writes the bytes directly (:func:`encode_trajectory`) and reads them back
(:func:`decode_trajectory`): the interpolator's points all have the same layout (from the
second on, whose alignment the first may not share), so those are read as strided numpy
views, their sequence counts checked in one vectorized pass; a chunk whose points differ is
walked point by point. rclpy publishes and receives the bytes as they are (``raw=True``).

Layout (CDR little endian after the 4-byte encapsulation header; alignment counts from there):
header (int32 sec, uint32 nanosec, string frame_id), joint_names (sequence<string>), points
(sequence of: positions, velocities, accelerations, effort as sequence<double>, then
time_from_start as int32 sec, uint32 nanosec).
"""

from __future__ import annotations

import struct
from typing import NamedTuple

import numpy as np

__all__ = ["TrajectoryData", "decode_trajectory", "encode_trajectory"]

_UINT32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_ORIGIN = 4  # CDR alignment counts from the end of the encapsulation header
_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR little endian
_FIELDS = 3  # positions, velocities, accelerations (effort is always empty here)


class TrajectoryData(NamedTuple):
    """A reference chunk as its message carries it.

    Attributes:
        sec: Header stamp, whole seconds (the first point's sample time).
        nanosec: Header stamp, nanoseconds.
        names: Joint names.
        positions: Positions, shape (points, joints), mm.
        velocities: Velocities, same shape, mm/s (zeros where a point carries none).
        accelerations: Accelerations, same shape, mm/s^2 (zeros where a point carries none).
        offsets_ns: Each point's time_from_start, ns.
    """

    sec: int
    nanosec: int
    names: tuple[str, ...]
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    offsets_ns: tuple[int, ...]


# ----------------------------------------------------------------------------- writing
def _pad(buffer: bytearray, size: int) -> None:
    buffer.extend(b"\x00" * ((-(len(buffer) - _ORIGIN)) % size))


def _put_string(buffer: bytearray, text: str) -> None:
    raw = text.encode() + b"\x00"
    _pad(buffer, 4)
    buffer.extend(_UINT32.pack(len(raw)))
    buffer.extend(raw)


def encode_trajectory(sec: int, nanosec: int, names: tuple[str, ...], rows: np.ndarray,
                      offsets_ns: np.ndarray) -> bytes:
    """Return the CDR bytes of a JointTrajectory (empty frame_id, no efforts).

    Args:
        sec: Header stamp, whole seconds.
        nanosec: Header stamp, nanoseconds.
        names: Joint names.
        rows: Shape (3, points, joints): positions, velocities, accelerations.
        offsets_ns: Each point's time_from_start, ns.
    """
    n_names = len(names)
    buffer = bytearray(_ENCAPSULATION)
    buffer.extend(_STAMP.pack(sec, nanosec))
    _put_string(buffer, "")
    _pad(buffer, 4)
    buffer.extend(_UINT32.pack(n_names))
    for name in names:
        _put_string(buffer, name)
    _pad(buffer, 4)
    n_points = rows.shape[1]
    buffer.extend(_UINT32.pack(n_points))
    if n_points:
        _put_point(buffer, rows[:, 0], int(offsets_ns[0]))
    if n_points > 1:
        start = len(buffer)
        fields = _put_point(buffer, rows[:, 1], int(offsets_ns[1]))
        if (len(buffer) - start) % 8 == 0:  # every later point repeats this layout
            _put_uniform_points(buffer, start, fields, rows[:, 2:], offsets_ns[2:])
        else:
            for i in range(2, n_points):
                _put_point(buffer, rows[:, i], int(offsets_ns[i]))
    return bytes(buffer)


def _put_point(buffer: bytearray, rows: np.ndarray, offset_ns: int) -> tuple[int, ...]:
    """Append one point (rows: (3, joints)); return where its rows and time_from_start lie."""
    fields = []
    count = _UINT32.pack(rows.shape[1])
    for field in range(_FIELDS):
        _pad(buffer, 4)
        buffer.extend(count)
        _pad(buffer, 8)
        fields.append(len(buffer))
        buffer.extend(rows[field].astype("<f8").tobytes())
    _pad(buffer, 4)
    buffer.extend(_UINT32.pack(0))  # effort
    fields.append(len(buffer))
    buffer.extend(_STAMP.pack(offset_ns // 1_000_000_000, offset_ns % 1_000_000_000))
    return tuple(fields)


def _put_uniform_points(buffer: bytearray, start: int, fields: tuple[int, ...],
                        rows: np.ndarray, offsets_ns: np.ndarray) -> None:
    """Append points laid out like the one at ``start`` (its field offsets ``fields``)."""
    template = np.frombuffer(bytes(buffer[start:]), dtype=np.uint8)
    points = np.tile(template, (rows.shape[1], 1))
    size = 8 * rows.shape[2]
    for field in range(_FIELDS):
        at = fields[field] - start
        points[:, at : at + size] = rows[field].astype("<f8").view(np.uint8).reshape(-1, size)
    at = fields[_FIELDS] - start
    offsets = np.asarray(offsets_ns, dtype=np.int64)
    points[:, at : at + 4] = (offsets // 1_000_000_000).astype("<i4").view(np.uint8).reshape(-1, 4)
    points[:, at + 4 : at + 8] = (offsets % 1_000_000_000).astype("<u4").view(
        np.uint8).reshape(-1, 4)
    buffer.extend(points.tobytes())


# ----------------------------------------------------------------------------- reading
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


def decode_trajectory(data: bytes) -> TrajectoryData:
    """Return the stamp, joint names, rows and time offsets of a serialized chunk.

    Raises:
        ValueError: the buffer is truncated, not little endian, or a point's positions (or its
            velocities or accelerations, where it has any) do not match the joint names.
    """
    if len(data) < 12 or data[1] != 1:
        raise ValueError("not a CDR little-endian message")
    try:
        return _decode(data)
    except struct.error as error:
        raise ValueError(f"truncated JointTrajectory ({len(data)} bytes): {error}") from error


class _PointLayout(NamedTuple):
    """Where one point's fields lie: the four sequence counts, the three rows, time_from_start."""

    counts: tuple[int, int, int, int]
    rows: tuple[int, int, int]
    time: int
    end: int


def _point(data: bytes, offset: int
           ) -> tuple[_PointLayout, list[tuple[float, ...]], int]:
    """Read one point at ``offset``: its layout, its three rows and time_from_start (ns)."""
    counts = []
    rows: list[tuple[float, ...]] = []
    starts = []
    for field in range(4):  # positions, velocities, accelerations, effort
        counts.append(_align(offset, 4))
        values, offset = _doubles(data, offset)
        if field < _FIELDS:
            rows.append(values)
            starts.append(offset - 8 * len(values))
    time = _align(offset, 4)
    t_sec, t_nanosec = _STAMP.unpack_from(data, time)
    layout = _PointLayout((counts[0], counts[1], counts[2], counts[3]),
                          (starts[0], starts[1], starts[2]), time, time + 8)
    return layout, rows, t_sec * 1_000_000_000 + t_nanosec


def _strided(data: bytes, dtype: str, offset: int, stride: int, shape: tuple[int, ...]
             ) -> np.ndarray:
    strides = (stride,) if len(shape) == 1 else (stride, np.dtype(dtype).itemsize)
    return np.ndarray(shape, dtype=dtype, buffer=data, offset=offset, strides=strides)


def _uniform_points(data: bytes, first: _PointLayout, second: _PointLayout, n_points: int,
                    n_names: int) -> tuple[np.ndarray, tuple[int, ...]] | None:
    """Rows (3, n, joints) and time offsets of points laid out like the first two, else None."""
    stride = first.end - first.counts[0]
    shifted = [b - a for a, b in zip((*first.counts, *first.rows, first.time),
                                     (*second.counts, *second.rows, second.time),
                                     strict=True)]
    if stride % 8 or any(d != stride for d in shifted) or \
            first.counts[0] + stride * n_points > len(data):
        return None
    counts = [_strided(data, "<u4", c, stride, (n_points,)) for c in first.counts]
    if any(np.any(c != c[0]) for c in counts) or int(counts[0][0]) != n_names or \
            any(int(c[0]) not in (0, n_names) for c in counts[1:_FIELDS]):
        return None
    rows = np.zeros((_FIELDS, n_points, n_names))
    for field in range(_FIELDS):
        if int(counts[field][0]):
            rows[field] = _strided(data, "<f8", first.rows[field], stride, (n_points, n_names))
    sec = _strided(data, "<i4", first.time, stride, (n_points,)).astype(np.int64)
    nanosec = _strided(data, "<u4", first.time + 4, stride, (n_points,)).astype(np.int64)
    return rows, tuple((sec * 1_000_000_000 + nanosec).tolist())


def _decode(data: bytes) -> TrajectoryData:
    sec, nanosec = _STAMP.unpack_from(data, _ORIGIN)
    _, offset = _string(data, _ORIGIN + 8)  # frame_id
    n_names, offset = _count(data, offset)
    names = []
    for _ in range(n_names):
        name, offset = _string(data, offset)
        names.append(name)
    n_points, offset = _count(data, offset)
    rows = np.zeros((_FIELDS, n_points, n_names))
    offsets: list[int] = []
    for i in range(n_points):
        layout, point, time_ns = _point(data, offset)
        for field, (values, what) in enumerate(zip(point, ("positions", "velocities",
                                                           "accelerations"), strict=True)):
            if len(values) == n_names:
                rows[field, i] = values
            elif field == 0 or values:
                raise ValueError(f"reference point {i} has {len(values)} {what} for "
                                 f"{n_names} axes")
        offsets.append(time_ns)
        offset = layout.end
        if i == 0 and n_points >= 3:
            # The first point's alignment may differ from the rest's (its start is wherever the
            # names end); from the second point on a uniform chunk repeats one layout.
            second, _, _ = _point(data, offset)
            third, _, _ = _point(data, second.end)
            uniform = _uniform_points(data, second, third, n_points - 1, n_names)
            if uniform is not None:
                rows[:, 1:] = uniform[0]
                offsets.extend(uniform[1])
                break
    return TrajectoryData(int(sec), int(nanosec), tuple(names), rows[0], rows[1], rows[2],
                          tuple(offsets))
