"""The view's JointTrajectory reader against rclpy's own serializer (the outside reference)."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from numpy.testing import assert_array_equal
from rclpy.serialization import serialize_message
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cnc_common.ros_codecs import ReferenceChunk, encode_reference
from cnc_view.trajectory_cdr import decode_trajectory_positions

RNG = np.random.default_rng(7)


def _chunk(frame_id: str, names: list[str], positions: np.ndarray, *,
           with_rates: bool) -> JointTrajectory:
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
    chunk = decode_trajectory_positions(data)
    assert (chunk.sec, chunk.nanosec) == (12, 345_000_000)
    assert chunk.names == tuple(names)
    assert_array_equal(chunk.positions, positions)
    assert chunk.offsets_ns == tuple(i * 1_000_000 for i in range(1500))


def test_a_truncated_chunk_is_refused() -> None:
    data = serialize_message(_chunk("", ["x", "y"], np.ones((10, 2)), with_rates=False))
    with pytest.raises(ValueError, match=r"overrun|truncated"):
        decode_trajectory_positions(data[: len(data) // 2])


def test_points_of_different_layouts_are_read_one_by_one() -> None:
    # Every third point carries velocities: the strided fast path does not apply, the walk does.
    names = ["x", "y"]
    positions = RNG.normal(size=(300, 2))
    msg = _chunk("m", names, positions, with_rates=False)
    for point in msg.points[::3]:
        point.velocities = list(RNG.normal(size=2))
    chunk = decode_trajectory_positions(serialize_message(msg))
    assert_array_equal(chunk.positions, positions)
    assert chunk.offsets_ns == tuple(i * 1_000_000 for i in range(300))


def test_a_point_with_the_wrong_number_of_positions_is_refused() -> None:
    msg = _chunk("", ["x", "y"], RNG.normal(size=(50, 2)), with_rates=True)
    msg.points[37].positions = [1.0]
    with pytest.raises(ValueError, match="reference point 37 has 1 positions for 2 axes"):
        decode_trajectory_positions(serialize_message(msg))


def test_the_interpolators_chunks_decode_like_rclpy() -> None:
    chunk = ReferenceChunk(4321, ("x", "y"), RNG.normal(size=(200, 2)),
                           RNG.normal(size=(200, 2)), RNG.normal(size=(200, 2)))
    decoded = decode_trajectory_positions(serialize_message(encode_reference(chunk, 0.001)))
    assert_array_equal(decoded.positions, chunk.position)
    assert (decoded.sec, decoded.nanosec) == (4, 321_000_000)
