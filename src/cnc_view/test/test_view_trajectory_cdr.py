"""The view's JointTrajectory reader against rclpy's own serializer (the outside reference)."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from numpy.testing import assert_array_equal
from rclpy.serialization import serialize_message
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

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
