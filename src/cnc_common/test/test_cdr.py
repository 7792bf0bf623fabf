"""The direct CDR codec against rclpy's own serialization (the outside reference)."""

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from cnc_common.cdr import (
    decode_joint_state,
    decode_stamp,
    encode_clock,
    encode_joint_state,
)

CASES = [
    ([], [], [], [], ""),
    (["x"], [1.5], [], [-2.25], ""),
    (["x", "y"], [0.1, -0.2], [3.0, 4.0], [], "base"),
    (["axis_long_name", "y"], [1e-300, 1e300], [np.pi, -np.e], [0.0, -0.0], "abc"),
]


@pytest.mark.parametrize(("name", "pos", "vel", "eff", "frame"), CASES)
def test_encoded_bytes_deserialize_to_the_same_message(name, pos, vel, eff, frame) -> None:
    data = encode_joint_state(7, 123_456_789, name, pos, vel, eff, frame_id=frame)
    msg = deserialize_message(data, JointState)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (7, 123_456_789)
    assert msg.header.frame_id == frame
    assert list(msg.name) == name
    assert list(msg.position) == pos
    assert list(msg.velocity) == vel
    assert list(msg.effort) == eff


@pytest.mark.parametrize(("name", "pos", "vel", "eff", "frame"), CASES)
def test_rclpy_bytes_decode_to_the_same_fields(name, pos, vel, eff, frame) -> None:
    msg = JointState(name=name, position=pos, velocity=vel, effort=eff)
    msg.header.stamp = Time(sec=3, nanosec=999)
    msg.header.frame_id = frame
    data = decode_joint_state(serialize_message(msg))
    assert (data.sec, data.nanosec, data.frame_id) == (3, 999, frame)
    assert data.name == name
    assert list(data.position) == pos
    assert list(data.velocity) == vel
    assert list(data.effort) == eff
    assert decode_stamp(serialize_message(msg)) == (3, 999)


def test_clock_round_trip() -> None:
    msg = deserialize_message(encode_clock(12, 34), Clock)
    assert (msg.clock.sec, msg.clock.nanosec) == (12, 34)


def test_truncated_buffer_is_a_clear_error() -> None:
    data = encode_joint_state(1, 2, ["x"], [1.0])
    with pytest.raises(ValueError, match="malformed JointState"):
        decode_joint_state(data[:-5])
    with pytest.raises(ValueError, match="not a little-endian CDR"):
        decode_joint_state(b"\x00\x00\x00\x00")

