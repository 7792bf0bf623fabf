"""Conversions between the graph's standard messages and plain numbers/arrays.

Only message classes are imported here (no rclpy), so the codecs are testable on their own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Duration, Time
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cnc_common.errors import ConfigError
from cnc_common.interface import sample_of, sample_period_ns, stamp_of
from cnc_common.trajectory_cdr import decode_trajectory, encode_trajectory

__all__ = [
    "ReferenceChunk",
    "decode_reference",
    "decode_reference_cdr",
    "encode_reference",
    "encode_reference_cdr",
    "sample_of_msg",
    "time_msg",
]


def time_msg(k: int, ts: float) -> Time:
    """Return the stamp of sample ``k``."""
    sec, nanosec = stamp_of(k, ts)
    return Time(sec=sec, nanosec=nanosec)


def sample_of_msg(stamp: Time, ts: float) -> int:
    """Return the sample index of a header stamp."""
    return sample_of(stamp.sec, stamp.nanosec, ts)


@dataclass(frozen=True)
class ReferenceChunk:
    """Consecutive reference samples of all axes.

    Attributes:
        start: Sample index of the first point.
        names: Axis names, the column order of the arrays.
        position: (n, axes) positions in mm.
        velocity: (n, axes) velocities in mm/s.
        acceleration: (n, axes) accelerations in mm/s^2.
    """

    start: int
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


def encode_reference(chunk: ReferenceChunk, ts: float) -> JointTrajectory:
    """Return the JointTrajectory of a chunk: stamp = first sample, time_from_start = i * Ts."""
    msg = JointTrajectory(joint_names=list(chunk.names))
    msg.header.stamp = time_msg(chunk.start, ts)
    period = sample_period_ns(ts)
    points = []
    for i in range(chunk.position.shape[0]):
        offset = i * period
        points.append(
            JointTrajectoryPoint(
                positions=chunk.position[i].tolist(),
                velocities=chunk.velocity[i].tolist(),
                accelerations=chunk.acceleration[i].tolist(),
                time_from_start=Duration(
                    sec=offset // 1_000_000_000, nanosec=offset % 1_000_000_000
                ),
            )
        )
    msg.points = points
    return msg


def decode_reference(msg: JointTrajectory, ts: float) -> ReferenceChunk:
    """Return the chunk carried by ``msg``; its points must lie on consecutive samples.

    Raises:
        ConfigError: points are not consecutive samples or their sizes do not match the names.
    """
    start = sample_of_msg(msg.header.stamp, ts)
    names = tuple(msg.joint_names)
    period = sample_period_ns(ts)
    n = len(msg.points)
    pos = np.empty((n, len(names)))
    vel = np.zeros((n, len(names)))
    acc = np.zeros((n, len(names)))
    for i, point in enumerate(msg.points):
        offset = point.time_from_start.sec * 1_000_000_000 + point.time_from_start.nanosec
        if offset != i * period:
            raise ConfigError(f"reference point {i} is at {offset} ns, expected {i * period} ns")
        if len(point.positions) != len(names):
            raise ConfigError(
                f"reference point {i} has {len(point.positions)} positions for {len(names)} axes"
            )
        pos[i] = point.positions
        if len(point.velocities) == len(names):
            vel[i] = point.velocities
        if len(point.accelerations) == len(names):
            acc[i] = point.accelerations
    return ReferenceChunk(start, names, pos, vel, acc)


def encode_reference_cdr(chunk: ReferenceChunk, ts: float) -> bytes:
    """Return the serialized JointTrajectory of a chunk, as :func:`encode_reference` builds it.

    The same message in bytes (what ``serialize_message(encode_reference(...))`` gives), written
    directly: a tenth of a millisecond per 200 samples instead of about ten
    (:mod:`cnc_common.trajectory_cdr`).
    """
    sec, nanosec = stamp_of(chunk.start, ts)
    offsets = np.arange(chunk.position.shape[0], dtype=np.int64) * sample_period_ns(ts)
    rows = np.stack([chunk.position, chunk.velocity, chunk.acceleration])
    return encode_trajectory(sec, nanosec, chunk.names, rows, offsets)


def decode_reference_cdr(data: bytes, ts: float) -> ReferenceChunk:
    """Return the chunk of a serialized JointTrajectory; checks as :func:`decode_reference`.

    Raises:
        ConfigError: the bytes are not a JointTrajectory, or its points are not consecutive
            samples, or their sizes do not match the names.
    """
    try:
        message = decode_trajectory(data)
    except ValueError as error:
        raise ConfigError(f"reference chunk: {error}") from error
    period = sample_period_ns(ts)
    for i, offset in enumerate(message.offsets_ns):
        if offset != i * period:
            raise ConfigError(f"reference point {i} is at {offset} ns, expected {i * period} ns")
    return ReferenceChunk(sample_of(message.sec, message.nanosec, ts), message.names,
                          message.positions, message.velocities, message.accelerations)
