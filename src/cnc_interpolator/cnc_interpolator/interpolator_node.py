"""The interpolator node: samples the program at Ts and streams it as reference chunks.

Publishes the run description on /cnc/program (latched) and the reference on /cnc/reference in
chunks of ``chunk`` samples, keeping ``lookahead`` samples ahead of the newest joint_states
sample; past the program's end the reference holds the end point, so preview windows are always
full. All math is in :mod:`cnc_interpolator.trajectory`.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from cnc_common.cdr import decode_stamp
from cnc_common.errors import ConfigError
from cnc_common.interface import (
    JOINT_STATES_TOPIC,
    PROGRAM_TOPIC,
    REFERENCE_TOPIC,
    ParamSpec,
    SampleGrid,
)
from cnc_common.ros_codecs import ReferenceChunk, encode_reference
from cnc_common.ros_interface import (
    ACK_TIMEOUT,
    LATCHED_QOS,
    REFERENCE_QOS,
    STREAM_QOS,
    GraphNode,
    run_nodes,
)
from cnc_common.table_a2 import TABLE_A2_TS
from cnc_interpolator.errors import PathError
from cnc_interpolator.program_io import describe_run, load_program, load_reference
from cnc_interpolator.standard_parts import standard_test_part
from cnc_interpolator.trajectory import sample_program

__all__ = ["SPECS", "InterpolatorNode", "main"]

SPECS = [
    ParamSpec("axes", ["x", "y"], "Axis names of the program's X and Y coordinates.",
              read_only=True),
    ParamSpec("ts", TABLE_A2_TS, "Sample time of the reference.", "s", 1e-5, 1.0,
              read_only=True),
    ParamSpec("program_file", "", "YAML/JSON program to run; empty runs the standard test "
              "part (45 deg line and 10 mm circle at 2000 mm/min).", read_only=True),
    ParamSpec("reference_file", "", "Raw reference to stream instead of sampling the program "
              "(.npz with position, velocity, acceleration of shape (N, 2)), for experiments "
              "and re-runs; program_file, if set, then only gives the path geometry.",
              read_only=True),
    ParamSpec("chunk", 200, "Reference samples per message.", "samples", 1, 100000,
              read_only=True),
    ParamSpec("lookahead", 600, "Samples published ahead of the plant; must exceed every "
              "axis node's preview.", "samples", 1, 1000000, read_only=True),
    ParamSpec("exit_at_end", True, "Exit cleanly once the plant reached the last sample."),
]


class InterpolatorNode(GraphNode):
    """Streams the sampled program to the axis nodes."""

    def __init__(self, **kwargs: Any) -> None:
        """Load and sample the program, publish the run description and the first chunks."""
        super().__init__("interpolator", **kwargs)
        self._specs = self.declare_table(SPECS)
        self.ts = float(self.get_parameter("ts").value)
        self.axes = [str(a) for a in self.get_parameter("axes").value]
        if len(self.axes) != 2:
            raise ConfigError(f"interpolator: axes={self.axes} must name exactly 2 axes (X, Y)")
        path = str(self.get_parameter("program_file").value)
        reference = str(self.get_parameter("reference_file").value)
        try:
            # A raw reference streams as recorded; a program file, if any, gives its geometry.
            self.program = load_program(path) if path else (
                None if reference else standard_test_part())
            if reference:
                self._pos, self._vel, self._acc = load_reference(reference, axes=2)
            else:
                assert self.program is not None
                traj = sample_program(self.program, dt=self.ts)
                self._pos, self._vel, self._acc = traj.position, traj.velocity, traj.acceleration
        except PathError as error:
            raise ConfigError(f"interpolator: {error}") from error
        self.n_samples = self._pos.shape[0]
        self.published = 0
        self.chunk = int(self.get_parameter("chunk").value)
        self.lookahead = int(self.get_parameter("lookahead").value)
        self.exit_at_end = bool(self.get_parameter("exit_at_end").value)
        self._pub_ref = self.create_publisher(JointTrajectory, REFERENCE_TOPIC, REFERENCE_QOS)
        self._pub_program = self.create_publisher(String, PROGRAM_TOPIC, LATCHED_QOS)
        self.grid = SampleGrid(self.ts)
        self.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_joint_states,
                                 STREAM_QOS, raw=True)
        self._pub_program.publish(String(data=describe_run(
            self.program, ts=self.ts, axes=self.axes, n_samples=self.n_samples)))
        self._publish_until(self.lookahead)
        what = (f"reference {reference}" if self.program is None or reference
                else f"{len(self.program.segments)} segments")
        self.get_logger().info(f"interpolator: {what}, {self.n_samples} samples "
                               f"({self.n_samples * self.ts:.3f} s)")

    def _chunk(self, start: int, stop: int) -> ReferenceChunk:
        """Samples [start, stop); beyond the program the end point is held."""
        index = np.minimum(np.arange(start, stop), self.n_samples - 1)
        held = np.arange(start, stop) >= self.n_samples
        velocity = np.where(held[:, None], 0.0, self._vel[index])
        acceleration = np.where(held[:, None], 0.0, self._acc[index])
        return ReferenceChunk(start, tuple(self.axes), self._pos[index], velocity, acceleration)

    def _publish_until(self, horizon: int) -> None:
        limit = self.n_samples + self.lookahead
        while self.published < min(horizon, limit):
            stop = min(self.published + self.chunk, limit)
            self._pub_ref.publish(encode_reference(self._chunk(self.published, stop), self.ts))
            self.published = stop

    def _on_joint_states(self, data: bytes) -> None:
        try:
            k = self.grid.sample(*decode_stamp(data))  # the stamp is all we need
        except (ConfigError, ValueError) as error:
            self.get_logger().error(f"interpolator: ignoring joint_states: {error}")
            return
        if k + self.lookahead > self.published:
            self._publish_until(k + self.lookahead)
        if k >= self.n_samples - 1 and self.exit_at_end:
            self._pub_ref.wait_for_all_acked(ACK_TIMEOUT)
            self.finish()


def main(args: list[str] | None = None) -> None:
    """Run the interpolator, as ``ros2 run cnc_interpolator interpolator`` would."""
    sys.exit(run_nodes([InterpolatorNode], args=args))


if __name__ == "__main__":
    main()
