"""The contour monitor: geometric contour error per sample, /diagnostics, and the results file.

Subscribes /cnc/program, and /cnc/joint_states once the program is in. A G-code run (the
description has a ``part`` entry) is judged against the commanded path, blends included, with
the blend's deviation from the programmed path and the G-code lines of the largest errors in
the results. Every ``diagnostics_every`` samples it publishes the current and maximum contour
error on /diagnostics; after the last sample it writes the results JSON (``results_file``) and
the per-sample trace (``trace_file``, .npz). A run cut short (a fault, a signal) still writes
both, up to its last sample, marked ``faulted`` with the fault text (the run's fault log,
:mod:`cnc_common.faults`). All math is in :mod:`cnc_interpolator.results`.
"""

from __future__ import annotations

import functools
import json
import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from cnc_common.cdr import decode_joint_state
from cnc_common.faults import fault_file, read_faults
from cnc_common.interface import (
    JOINT_STATES_TOPIC,
    PROGRAM_TOPIC,
    ParamSpec,
    SampleGrid,
    command_topic,
)
from cnc_common.ros_codecs import time_msg
from cnc_common.ros_interface import (
    LATCHED_QOS,
    STREAM_QOS,
    GraphNode,
    run_nodes,
)
from cnc_interpolator.contour import contour_error
from cnc_interpolator.errors import PathError
from cnc_interpolator.program_io import parse_part, parse_run
from cnc_interpolator.results import (
    MM_TO_UM,
    evaluate_part_run,
    evaluate_run,
    evaluate_run_prefix,
    save_part_trace,
    save_trace,
)

if TYPE_CHECKING:
    from cnc_interpolator.geometry import Program

__all__ = ["SPECS", "MonitorNode", "main"]

SPECS = [
    ParamSpec("results_file", "", "Where to write the results JSON at the end; empty: nowhere.",
              read_only=True),
    ParamSpec("trace_file", "", "Where to write the per-sample trace (.npz); empty: nowhere.",
              read_only=True),
    ParamSpec("scenario", "", "Scenario name recorded in the results file.", read_only=True),
    ParamSpec("settle_time", 0.2, "Time into a cruise phase before samples count as steady "
              "state.", "s", 0.0, 100.0),
    ParamSpec("diagnostics_every", 100, "Samples between /diagnostics messages.", "samples",
              1, 1000000, read_only=True),
    ParamSpec("record_commands", False, "Also record every axis command in the trace (for "
              "experiments; costs one more callback per axis and sample).", read_only=True),
    ParamSpec("exit_at_end", True, "Exit cleanly after writing the results."),
]


class MonitorNode(GraphNode):
    """Measures the contour error of the running program."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare parameters and subscribe; the run starts when the program arrives."""
        super().__init__("contour_monitor", **kwargs)
        self._specs = self.declare_table(SPECS)
        self.program: Program | None = None
        self.part: dict[str, Any] | None = None  # the G-code entry of the run description
        self.grid: SampleGrid | None = None
        self.ts = 0.0
        self.axes: tuple[str, ...] = ()
        self._measured = np.empty((0, 2))
        self._velocity = np.empty((0, 2))
        self._command = np.empty((0, 2))
        self._seen = np.empty(0, dtype=bool)
        self._max_um = 0.0
        self.every = int(self.get_parameter("diagnostics_every").value)
        self._wall_start: float | None = None
        self._written = False  # the results file is written (complete, or up to a fault)
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # joint_states is subscribed once the program is in: the plant starts only when all its
        # subscribers are matched, so no sample can reach the monitor before the program (a
        # fault right after the start used to find samples but no program, and nothing to keep).
        self.create_subscription(String, PROGRAM_TOPIC, self._on_program, LATCHED_QOS)

    def _on_program(self, msg: String) -> None:
        try:
            program, ts, axes, n = parse_run(msg.data)
            self.part = parse_part(msg.data)
        except PathError as error:
            self.get_logger().error(f"monitor: ignoring program: {error}")
            return
        if self.grid is not None:
            self.get_logger().warning("monitor: ignoring a second program for the same run")
            return
        self.program, self.ts, self.axes = program, ts, tuple(axes)
        self.grid = SampleGrid(ts)
        self._measured = np.full((n, 2), np.nan)
        self._velocity = np.full((n, 2), np.nan)
        self._command = np.full((n, 2), np.nan)
        self._seen = np.zeros(n, dtype=bool)
        if self.get_parameter("record_commands").value:
            for column, axis in enumerate(self.axes):
                self.create_subscription(
                    JointState, command_topic(axis),
                    functools.partial(self._on_command, column), STREAM_QOS, raw=True)
        self.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_joint_states,
                                 STREAM_QOS, raw=True)

    def _on_command(self, column: int, data: bytes) -> None:
        assert self.grid is not None
        try:
            msg = decode_joint_state(data)
            k = self.grid.sample(msg.sec, msg.nanosec)
            if 0 <= k < self._command.shape[0]:
                self._command[k, column] = msg.effort[0]
        except (ValueError, IndexError) as error:
            self.get_logger().error(f"monitor: ignoring command: {error}")

    def _on_joint_states(self, data: bytes) -> None:
        if self.grid is None:  # never: subscribed once the program is in
            return
        try:
            msg = decode_joint_state(data)
            k = self.grid.sample(msg.sec, msg.nanosec)
            columns = [msg.name.index(a) for a in self.axes]
            position = [msg.position[c] for c in columns]
            velocity = [msg.velocity[c] if len(msg.velocity) > c else np.nan for c in columns]
        except (ValueError, IndexError) as error:
            self.get_logger().error(f"monitor: ignoring joint_states: {error}")
            return
        if k >= self._seen.size or self._seen[k]:
            return
        self._measured[k], self._velocity[k], self._seen[k] = position, velocity, True
        if k == 0:
            self._wall_start = time.monotonic()
        if (k + 1) % self.every == 0:
            self._publish_progress(k, self.every)
        if k == self._seen.size - 1:
            self._finish_run()

    def _publish_progress(self, k: int, every: int) -> None:
        if self.program is None:
            return
        batch = self._measured[k + 1 - every : k + 1]
        batch = batch[np.all(np.isfinite(batch), axis=1)]
        if batch.size == 0:
            return
        errors = contour_error(self.program.segments, batch) * MM_TO_UM
        self._max_um = max(self._max_um, float(errors.max()))
        self._publish_status(k, "running", {"contour_error_um": f"{errors[-1]:.6f}",
                                             "max_contour_error_um": f"{self._max_um:.6f}"})

    def _publish_status(self, k: int, message: str, values: dict[str, str]) -> None:
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name="cnc/contour", message=message,
                                  values=[KeyValue(key=key, value=v) for key, v in values.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = time_msg(k, self.ts)
        self._pub_diag.publish(array)

    def _finish_run(self) -> None:
        if not self._seen.all():
            missing = int((~self._seen).sum())
            fault = f"monitor: fault: {missing} samples of joint_states never arrived"
            self.finish(fault)
            self._keep_partial(fault)
            return
        elapsed = time.monotonic() - (self._wall_start or time.monotonic())
        self._wall_rate = (self._seen.size - 1) / elapsed if elapsed > 0 else math.inf
        if self.program is None:
            self._finish_experiment()
            return
        result: Any
        if self.part is not None:  # G-code: against the commanded path, blends reported apart
            result = evaluate_part_run(self.program, self.ts, self.axes, self._measured,
                                       self.part)
        else:
            result = evaluate_run(self.program, self.ts, self.axes, self._measured,
                                  settle_time=float(self.get_parameter("settle_time").value))
        overall = result.overall()
        self._publish_status(self._seen.size - 1, "complete",
                             {k: f"{v:.6f}" for k, v in overall.items()})
        self._write_files(result)
        self.get_logger().info(f"monitor: run complete, max contour error "
                               f"{overall['max_um']:.3f} um")
        if self.get_parameter("exit_at_end").value:
            self.finish()

    def interrupted(self, reason: str) -> None:
        """The run ended before its last sample: write the results and trace up to it."""
        self._keep_partial(reason)

    def _keep_partial(self, reason: str) -> None:
        """Write the results of the samples before the first missing one, marked faulted.

        The fault named is the run's fault log (every process's faults, in order), else
        ``reason``.
        """
        if self.grid is None or self._seen.size == 0 or self._written:
            return
        n = int(np.argmin(self._seen)) if not self._seen.all() else self._seen.size
        extra = {"faulted": True, "fault": "; ".join(read_faults(fault_file())) or reason,
                 "n_samples_expected": int(self._seen.size)}
        self._measured, self._velocity = self._measured[:n], self._velocity[:n]
        self._command, self._seen = self._command[:n], self._seen[:n]
        elapsed = time.monotonic() - (self._wall_start or time.monotonic())
        self._wall_rate = (n - 1) / elapsed if elapsed > 0 else math.inf
        if self.program is None:
            self._finish_experiment(extra)
        elif n == 0:
            self._write_empty(extra)
        elif self.part is not None:
            self._write_files(evaluate_part_run(self.program, self.ts, self.axes,
                                                self._measured, self.part), extra)
        else:
            self._write_files(evaluate_run_prefix(
                self.program, self.ts, self.axes, self._measured,
                settle_time=float(self.get_parameter("settle_time").value)), extra)
        print(f"monitor: run cut short after {n} of {extra['n_samples_expected']} samples; "
              f"results kept: {extra['fault']}", file=sys.stderr, flush=True)

    def _write_empty(self, extra: dict[str, Any]) -> None:
        path = str(self.get_parameter("results_file").value)
        self._written = True
        if path:
            Path(path).write_text(json.dumps({
                **extra, "scenario": str(self.get_parameter("scenario").value), "ts": self.ts,
                "axes": list(self.axes), "n_samples": 0, "trace_file": None}, indent=2))

    def _finish_experiment(self, extra: dict[str, Any] | None = None) -> None:
        """A raw-reference run has no geometry: keep what was measured and commanded."""
        trace = str(self.get_parameter("trace_file").value)
        if trace:
            np.savez(trace, k=np.arange(self._seen.size), measured=self._measured,
                     velocity=self._velocity, command=self._command)
        path = str(self.get_parameter("results_file").value)
        self._written = True
        if path:
            Path(path).write_text(json.dumps({
                **(extra or {}),
                "kind": "experiment", "scenario": str(self.get_parameter("scenario").value),
                "ts": self.ts, "axes": list(self.axes), "n_samples": int(self._seen.size),
                "trace_file": trace or None, "wall_rate_samples_per_s": self._wall_rate},
                indent=2))
        if extra is not None:
            return
        self.get_logger().info(f"monitor: experiment of {self._seen.size} samples recorded")
        if self.get_parameter("exit_at_end").value:
            self.finish()

    def _write_files(self, result: Any, extra: dict[str, Any] | None = None) -> None:
        trace = str(self.get_parameter("trace_file").value)
        if trace and self.part is not None:
            save_part_trace(Path(trace), result, self._velocity)
        elif trace:
            save_trace(Path(trace), result, self._velocity)
        path = str(self.get_parameter("results_file").value)
        self._written = True
        if path:
            data = result.to_dict(**(extra or {}),
                                  scenario=str(self.get_parameter("scenario").value),
                                  trace_file=trace or None,
                                  wall_rate_samples_per_s=self._wall_rate)
            Path(path).write_text(json.dumps(data, indent=2))


def main(args: list[str] | None = None) -> None:
    """Run the monitor, as ``ros2 run cnc_interpolator contour_monitor`` would."""
    sys.exit(run_nodes([MonitorNode], args=args))


if __name__ == "__main__":
    main()
