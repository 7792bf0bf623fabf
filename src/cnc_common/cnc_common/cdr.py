"""Direct CDR (XCDR1, little endian) encoding of the per-sample messages, free of ROS.

Building and parsing Python message objects costs far more than the loop's arithmetic (a
sensor_msgs/JointState with its Header and Time is three generated classes), so the per-sample
streams are published and received as serialized bytes: ``publisher.publish(bytes)`` and
``create_subscription(..., raw=True)``. The wire format is the standard one, so every other
ROS 2 tool sees ordinary sensor_msgs/JointState and rosgraph_msgs/Clock messages; the tests
check both directions against rclpy's own serialize_message/deserialize_message.

Layout (offsets after the 4-byte encapsulation header; 8-byte values are 8-aligned):
JointState = Header(stamp.sec int32, stamp.nanosec uint32, frame_id string), name string[],
position float64[], velocity float64[], effort float64[].
"""

from __future__ import annotations

import struct
from typing import TYPE_CHECKING, NamedTuple

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = [
    "JointStateData",
    "decode_joint_state",
    "decode_stamp",
    "encode_clock",
    "encode_joint_state",
]

_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian
_STAMP = struct.Struct("<iI")
_UINT32 = struct.Struct("<I")


class JointStateData(NamedTuple):
    """The fields of a sensor_msgs/JointState (stamp as sec/nanosec)."""

    sec: int
    nanosec: int
    frame_id: str
    name: list[str]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


def _pad(buffer: bytearray, alignment: int) -> None:
    # Alignment is relative to the byte after the encapsulation header.
    buffer.extend(b"\x00" * (-(len(buffer) - 4) % alignment))


def _put_string(buffer: bytearray, text: str) -> None:
    raw = text.encode()
    _pad(buffer, 4)
    buffer += _UINT32.pack(len(raw) + 1)
    buffer += raw
    buffer += b"\x00"


def _put_doubles(buffer: bytearray, values: Sequence[float]) -> None:
    _pad(buffer, 4)
    buffer += _UINT32.pack(len(values))
    if values:
        _pad(buffer, 8)
        buffer += struct.pack(f"<{len(values)}d", *values)


def encode_joint_state(  # noqa: PLR0917 (the message's own field order)
    sec: int,
    nanosec: int,
    name: Sequence[str],
    position: Sequence[float] = (),
    velocity: Sequence[float] = (),
    effort: Sequence[float] = (),
    *,
    frame_id: str = "",
) -> bytes:
    """Return the serialized sensor_msgs/JointState."""
    buffer = bytearray(_ENCAPSULATION)
    buffer += _STAMP.pack(sec, nanosec)
    _put_string(buffer, frame_id)
    _pad(buffer, 4)
    buffer += _UINT32.pack(len(name))
    for item in name:
        _put_string(buffer, item)
    for values in (position, velocity, effort):
        _put_doubles(buffer, values)
    return bytes(buffer)


def _read_string(data: bytes, offset: int) -> tuple[str, int]:
    offset += -offset % 4  # offsets here count from the encapsulation header (4-aligned)
    (size,) = _UINT32.unpack_from(data, offset)
    offset += 4
    if size < 1 or offset + size > len(data):
        raise ValueError(f"string of {size} bytes at offset {offset} overruns the buffer")
    return data[offset : offset + size - 1].decode(), offset + size


def _read_doubles(data: bytes, offset: int) -> tuple[tuple[float, ...], int]:
    offset += -offset % 4
    (count,) = _UINT32.unpack_from(data, offset)
    offset += 4
    if not count:
        return (), offset
    offset += -(offset - 4) % 8
    return struct.unpack_from(f"<{count}d", data, offset), offset + 8 * count


def decode_stamp(data: bytes) -> tuple[int, int]:
    """Return (sec, nanosec) of a serialized message that starts with a std_msgs/Header."""
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return int(sec), int(nanosec)


def decode_joint_state(data: bytes) -> JointStateData:
    """Return the fields of a serialized sensor_msgs/JointState.

    Raises:
        ValueError: the buffer is truncated or not CDR little endian.
    """
    if data[:2] != _ENCAPSULATION[:2]:
        raise ValueError(f"not a little-endian CDR buffer (header {data[:4]!r})")
    try:
        sec, nanosec = _STAMP.unpack_from(data, 4)
        frame_id, offset = _read_string(data, 12)
        offset += -offset % 4
        (count,) = _UINT32.unpack_from(data, offset)
        offset += 4
        name = []
        for _ in range(count):
            item, offset = _read_string(data, offset)
            name.append(item)
        position, offset = _read_doubles(data, offset)
        velocity, offset = _read_doubles(data, offset)
        effort, offset = _read_doubles(data, offset)
    except (struct.error, UnicodeDecodeError, ValueError) as error:
        raise ValueError(f"malformed JointState buffer ({len(data)} bytes): {error}") from error
    return JointStateData(sec, nanosec, frame_id, name, position, velocity, effort)


def encode_clock(sec: int, nanosec: int) -> bytes:
    """Return the serialized rosgraph_msgs/Clock."""
    return _ENCAPSULATION + _STAMP.pack(sec, nanosec)
