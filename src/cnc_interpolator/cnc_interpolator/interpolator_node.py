"""The interpolator node: samples the program at Ts and streams it as reference chunks.

Publishes the run description on /cnc/program (latched) and the reference on /cnc/reference in
chunks of ``chunk`` samples, keeping ``lookahead`` samples ahead of the newest joint_states
sample; past the program's end the reference holds the end point, so preview windows are always
full. A YAML/JSON program runs exact stop (:mod:`cnc_interpolator.trajectory`); a G-code file
(.ngc, .nc, .gcode, .tap) is blended and planned by the look-ahead, jerk-limited planner
(:mod:`cnc_interpolator.part_program`) within the machine limits declared here. A malformed
G-code file stops the node before anything is published (exit status 2, the message names the
line, the word and the reason).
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
from cnc_common.ros_codecs import ReferenceChunk, encode_reference_cdr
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
from cnc_interpolator.limits import MachineLimits, check_axis_speeds
from cnc_interpolator.program_io import (
    describe_run,
    is_gcode_file,
    load_part,
    load_program,
    load_reference,
    part_info,
)
from cnc_interpolator.standard_parts import standard_test_part
from cnc_interpolator.trajectory import sample_program

__all__ = ["SPECS", "InterpolatorNode", "main"]

SPECS = [
    ParamSpec("axes", ["x", "y"], "Axis names of the program's X and Y coordinates.",
              read_only=True),
    ParamSpec("ts", TABLE_A2_TS, "Sample time of the reference.", "s", 1e-5, 1.0,
              read_only=True),
    ParamSpec("program_file", "", "Program to run: G-code (.ngc, .nc, .gcode, .tap) or "
              "YAML/JSON; empty runs the standard test part (45 deg line and 10 mm circle at "
              "2000 mm/min).", read_only=True),
    ParamSpec("ignore_axes", "", "G-code axis letters whose words are dropped, comma "
              "separated (e.g. 'z' for 2-D programs with tool lifts); any other axis word is "
              "an error.", read_only=True),
    ParamSpec("max_velocity", [250.0, 250.0], "Axis speed limits (X, Y): G-code programs "
              "are planned within them; a YAML program whose feedrate exceeds them is "
              "refused.", "mm/s", 1e-3, 1e5, read_only=True),
    ParamSpec("max_acceleration", [1000.0, 1000.0], "Axis acceleration limits (X, Y) of "
              "G-code programs.", "mm/s^2", 1e-3, 1e7, read_only=True),
    ParamSpec("max_jerk", [50000.0, 50000.0], "Axis jerk limits (X, Y) of G-code programs.",
              "mm/s^3", 1e-3, 1e10, read_only=True),
    ParamSpec("rapid_feed", 6000.0, "Path feed of G0 moves (also capped by max_velocity).",
              "mm/min", 1e-3, 1e7, read_only=True),
    ParamSpec("lookahead_window", 256, "Spans the feed planner looks ahead over.", "spans",
              2, 100000, read_only=True),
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
        self.part: dict[str, Any] | None = None
        try:
            if path and is_gcode_file(path):
                self._load_gcode(path)
            else:
                # A raw reference streams as recorded; a program file, if any, is its geometry.
                self.program = load_program(path) if path else (
                    None if reference else standard_test_part())
                if self.program is not None and not reference:
                    check_axis_speeds(self.program,
                                      tuple(self.get_parameter("max_velocity").value))
            if reference:
                self._pos, self._vel, self._acc = load_reference(reference, axes=2)
            elif self.part is None:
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
            self.program, ts=self.ts, axes=self.axes, n_samples=self.n_samples,
            part=self.part)))
        self._publish_until(self.lookahead)
        what = (f"reference {reference}" if self.program is None or reference
                else f"{len(self.program.segments)} segments")
        self.get_logger().info(f"interpolator: {what}, {self.n_samples} samples "
                               f"({self.n_samples * self.ts:.3f} s)")

    def _load_gcode(self, path: str) -> None:
        """Plan a G-code file within the declared machine limits."""
        limits = MachineLimits(
            velocity=tuple(self.get_parameter("max_velocity").value),
            acceleration=tuple(self.get_parameter("max_acceleration").value),
            jerk=tuple(self.get_parameter("max_jerk").value),
            rapid_feed=float(self.get_parameter("rapid_feed").value))
        ignore = tuple(a.strip() for a in str(self.get_parameter("ignore_axes").value).split(",")
                       if a.strip())
        part = load_part(path, ts=self.ts, limits=limits, ignore_axes=ignore,
                         window=int(self.get_parameter("lookahead_window").value))
        self.program = part.commanded
        self._pos, self._vel, self._acc = part.position, part.velocity, part.acceleration
        self.part = part_info(part, source=path)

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
            self._pub_ref.publish(encode_reference_cdr(self._chunk(self.published, stop), self.ts))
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
