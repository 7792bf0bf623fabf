"""The JointTrajectory CDR reader and writer against rclpy's own serializer (outside reference)."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from numpy.testing import assert_array_equal
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cnc_common.errors import ConfigError
from cnc_common.ros_codecs import (
    ReferenceChunk,
    decode_reference,
    decode_reference_cdr,
    encode_reference,
    encode_reference_cdr,
)
from cnc_common.trajectory_cdr import decode_trajectory

RNG = np.random.default_rng(7)


def _chunk(frame_id: str, names: list[str], positions: np.ndarray, *,
           with_rates: bool) -> JointTrajectory:
    """A chunk as any publisher may build it (frame_id and rates vary the alignment)."""
    msg = JointTrajectory(joint_names=names)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345_000_000
    msg.header.frame_id = frame_id
    for i, row in enumerate(positions):
        point = JointTrajectoryPoint(positions=list(row),
                                     time_from_start=Duration(sec=i // 1000,
                                                              nanosec=(i % 1000) * 1_000_000))
        if with_rates:
            point.velocities = list(RNG.normal(size=len(names)))
            point.accelerations = list(RNG.normal(size=len(names)))
        msg.points.append(point)
    return msg


@pytest.mark.parametrize("frame_id", ["", "a", "machine"])  # string lengths shift alignment
@pytest.mark.parametrize("with_rates", [False, True])
@pytest.mark.parametrize("names", [["x"], ["x", "y"], ["x", "y", "z"]])
def test_positions_match_what_rclpy_serialized(frame_id: str, with_rates: bool,
                                               names: list[str]) -> None:
    positions = RNG.normal(size=(1500, len(names)))
    data = serialize_message(_chunk(frame_id, names, positions, with_rates=with_rates))
    chunk = decode_trajectory(data)
    assert (chunk.sec, chunk.nanosec) == (12, 345_000_000)
    assert chunk.names == tuple(names)
    assert_array_equal(chunk.positions, positions)
    msg = deserialize_message(data, JointTrajectory)
    for values, field in ((chunk.velocities, "velocities"), (chunk.accelerations,
                                                              "accelerations")):
        expected = [list(getattr(p, field)) or [0.0] * len(names) for p in msg.points]
        assert_array_equal(values, np.asarray(expected))
    assert chunk.offsets_ns == tuple(i * 1_000_000 for i in range(1500))


def test_a_truncated_chunk_is_refused() -> None:
    data = serialize_message(_chunk("", ["x", "y"], np.ones((10, 2)), with_rates=False))
    with pytest.raises(ValueError, match=r"overrun|truncated"):
        decode_trajectory(data[: len(data) // 2])


def test_points_of_different_layouts_are_read_one_by_one() -> None:
    # Every third point carries velocities: the strided fast path does not apply, the walk does.
    names = ["x", "y"]
    positions = RNG.normal(size=(300, 2))
    msg = _chunk("m", names, positions, with_rates=False)
    for point in msg.points[::3]:
        point.velocities = list(RNG.normal(size=2))
    chunk = decode_trajectory(serialize_message(msg))
    assert_array_equal(chunk.positions, positions)
    assert chunk.offsets_ns == tuple(i * 1_000_000 for i in range(300))


def test_a_point_with_the_wrong_number_of_positions_is_refused() -> None:
    msg = _chunk("", ["x", "y"], RNG.normal(size=(50, 2)), with_rates=True)
    msg.points[37].positions = [1.0]
    with pytest.raises(ValueError, match="reference point 37 has 1 positions for 2 axes"):
        decode_trajectory(serialize_message(msg))


def test_the_interpolators_chunks_decode_like_rclpy() -> None:
    chunk = ReferenceChunk(4321, ("x", "y"), RNG.normal(size=(200, 2)),
                           RNG.normal(size=(200, 2)), RNG.normal(size=(200, 2)))
    decoded = decode_trajectory(serialize_message(encode_reference(chunk, 0.001)))
    assert_array_equal(decoded.positions, chunk.position)
    assert_array_equal(decoded.velocities, chunk.velocity)
    assert_array_equal(decoded.accelerations, chunk.acceleration)
    assert (decoded.sec, decoded.nanosec) == (4, 321_000_000)


@pytest.mark.parametrize("n_points", [0, 1, 2, 3, 200])
@pytest.mark.parametrize("names", [("x",), ("x", "y"), ("x", "y", "z")])
def test_the_written_bytes_are_the_message_rclpy_builds(n_points: int,
                                                         names: tuple[str, ...]) -> None:
    # rclpy's deserializer reads our bytes back into exactly the message encode_reference
    # builds (its own serializer leaves padding bytes undefined, so the bytes themselves are
    # compared through it), and decode_reference_cdr reads rclpy's bytes as decode_reference
    # reads the message.
    shape = (n_points, len(names))
    chunk = ReferenceChunk(98765, names, RNG.normal(size=shape), RNG.normal(size=shape),
                           RNG.normal(size=shape))
    msg = encode_reference(chunk, 0.001)
    assert deserialize_message(encode_reference_cdr(chunk, 0.001), JointTrajectory) == msg
    ours = decode_reference_cdr(serialize_message(msg), 0.001)
    theirs = decode_reference(msg, 0.001)
    assert (ours.start, ours.names) == (theirs.start, theirs.names) == (98765, names)
    for field in ("position", "velocity", "acceleration"):
        assert_array_equal(getattr(ours, field), getattr(theirs, field))


def test_a_chunk_whose_points_are_not_consecutive_samples_is_refused() -> None:
    msg = _chunk("", ["x", "y"], RNG.normal(size=(20, 2)), with_rates=True)
    msg.points[5].time_from_start.nanosec = 6_000_000
    with pytest.raises(ConfigError, match="reference point 5 is at 6000000 ns, expected 5000000"):
        decode_reference_cdr(serialize_message(msg), 0.001)
    with pytest.raises(ConfigError, match="reference chunk: not a CDR little-endian message"):
        decode_reference_cdr(b"\x00\x00", 0.001)
