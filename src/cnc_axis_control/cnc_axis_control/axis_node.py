"""The axis node: one per axis, runs the selected law each sample (thin wrapper, no math).

Subscribes /cnc/reference (chunks) and /cnc/joint_states; for every y(k) it publishes
u(k) on /cnc/<axis>/command as soon as the reference window r(k..k+preview) is buffered, and
the same message on /cnc/<axis>/display for the displayed samples (``display_rate``). A
re-sent y(k) gets the same u(k) again. Parameters are validated as a whole: a rejected change
leaves the running law untouched, an accepted one rebuilds the law and hands the running state
over (bumpless), effective from the next sample, or from the sample ``switch.at_sample`` set
in the same call (the same on every axis: :mod:`cnc_axis_control.switching`, ``cnc switch``).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from cnc_axis_control.errors import ControllerError
from cnc_axis_control.laws.base import AxisController, AxisSample, Handover
from cnc_axis_control.reference_buffer import ReferenceBuffer
from cnc_axis_control.registry import build_law
from cnc_axis_control.settings import AxisSettings, axis_settings, context_of, node_specs
from cnc_axis_control.switching import AT_SAMPLE, NOW, ScheduledSwitch, due, request_problem
from cnc_common.cdr import decode_joint_state, encode_joint_state
from cnc_common.errors import ConfigError
from cnc_common.interface import (
    JOINT_STATES_TOPIC,
    PROGRAM_TOPIC,
    REFERENCE_TOPIC,
    SampleGrid,
    check_in_range,
    command_topic,
    display_every,
    display_topic,
)
from cnc_common.ros_codecs import decode_reference_cdr
from cnc_common.ros_interface import (
    ACK_TIMEOUT,
    DISPLAY_QOS,
    LATCHED_QOS,
    NEWEST_QOS,
    REFERENCE_QOS,
    STREAM_QOS,
    GraphNode,
    declare_specs,
    parameter_values,
    run_nodes,
)

if TYPE_CHECKING:
    from rclpy.parameter import Parameter

__all__ = ["AxisNode", "main"]


class AxisNode(GraphNode):
    """Position control of one axis; the law comes from the registry."""

    def __init__(self, *, node_name: str | None = None, **kwargs: Any) -> None:
        """Declare the parameters, build the initial law and connect the topics."""
        super().__init__(node_name or "axis", **kwargs)
        self._specs = node_specs()
        declare_specs(self, self._specs.values())
        self._values: dict[str, object] = parameter_values(self, self._specs.values())
        self.settings = axis_settings(self._values)
        self.axis = self.settings.axis
        self._name = [self.axis]
        self.ts = self.settings.ts
        self.preview = self.settings.preview
        self.law: AxisController = build_law(self.settings.controller, context_of(self.settings))
        self.state = Handover()
        self.references = ReferenceBuffer()
        self.end_sample: int | None = None
        self._pending: tuple[int, float] | None = None
        self._last_sample_time: float | None = None
        self._scheduled: ScheduledSwitch[tuple[AxisSettings, AxisController]] | None = None
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._pub = self.create_publisher(JointState, command_topic(self.axis), STREAM_QOS)
        rate = self.settings.display_rate
        self._display_every = display_every(self.ts, rate) if rate > 0.0 else 0
        self._pub_display = self.create_publisher(
            JointState, display_topic(self.axis), DISPLAY_QOS) if rate > 0.0 else None
        self.create_subscription(JointTrajectory, REFERENCE_TOPIC, self._on_reference,
                                 REFERENCE_QOS, raw=True)
        self.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_joint_states,
                                 NEWEST_QOS, raw=True)
        self.grid = SampleGrid(self.ts)
        self.create_subscription(String, PROGRAM_TOPIC, self._on_program, LATCHED_QOS)
        self.create_timer(0.1, self._on_watchdog)
        self.get_logger().info(f"axis {self.axis}: controller {self.settings.controller}")

    # ----------------------------------------------------------------- parameters
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        proposed = dict(self._values)
        for param in params:
            if param.name in self._specs:
                reason = check_in_range(self._specs[param.name], param.value)
                if reason is not None:
                    return SetParametersResult(successful=False, reason=reason)
                proposed[param.name] = param.value
        requested = next((int(p.value) for p in params if p.name == AT_SAMPLE), None)
        pending = self._scheduled.at_sample if self._scheduled is not None else None
        problem = request_problem(self.axis, requested=requested, pending=pending,
                                  newest=self.state.k)
        if problem is not None:
            return SetParametersResult(successful=False, reason=problem)
        try:
            settings = axis_settings(proposed)
            law = build_law(settings.controller, context_of(settings))
        except ControllerError as error:
            return SetParametersResult(successful=False, reason=str(error))
        self._values, self._scheduled = proposed, None
        if requested is not None and requested != NOW:
            self._scheduled = ScheduledSwitch(requested, (settings, law))
            self.get_logger().info(
                f"axis {self.axis}: {settings.controller} scheduled for sample {requested}")
        elif replace(settings, switch=self.settings.switch) == self.settings:
            # Nothing changes (a cancel restores the running settings): no handover.
            if pending is not None:
                self.get_logger().info(f"axis {self.axis}: switch at sample {pending} cancelled")
        else:
            self._switch(settings, law, self.state.k + 1)
        return SetParametersResult(successful=True)

    def _switch(self, settings: AxisSettings, law: AxisController, k: int,
                at_sample: int | None = None) -> None:
        """Hand the running state over to ``law``, which computes u from sample ``k`` on.

        ``at_sample`` is the sample of a scheduled switch (``k`` is later where the axis did
        not answer that sample: in real time it answers only the newest one).
        """
        retune = settings.controller == self.settings.controller
        law.handover(self.state._replace(retune=retune, lag=self.law.steady_lag))
        self.law, self.settings = law, settings
        note = "" if at_sample is None else f" (switch at sample {at_sample})"
        self.get_logger().info(
            f"axis {self.axis}: now {settings.controller} from sample {k}{note}")

    # ----------------------------------------------------------------- inputs
    def _on_program(self, msg: String) -> None:
        try:
            self.end_sample = int(json.loads(msg.data)["n_samples"])
        except (ValueError, KeyError, TypeError) as error:
            self.get_logger().error(f"axis {self.axis}: ignoring malformed program: {error!r}")

    def _on_reference(self, data: bytes) -> None:
        try:
            chunk = decode_reference_cdr(data, self.ts)
            column = chunk.names.index(self.axis)
            columns = np.vstack([chunk.position[:, column], chunk.velocity[:, column],
                                 chunk.acceleration[:, column]])
            self.references.extend(chunk.start, columns)
        except (ValueError, ConfigError, ControllerError) as error:
            self.get_logger().error(f"axis {self.axis}: ignoring reference chunk: {error}")
            return
        self._compute_pending()

    def _on_joint_states(self, data: bytes) -> None:
        try:
            msg = decode_joint_state(data)
            k = self.grid.sample(msg.sec, msg.nanosec)
            measured = msg.position[msg.name.index(self.axis)]
        except (ValueError, IndexError) as error:
            self.get_logger().error(f"axis {self.axis}: ignoring joint_states: {error}")
            return
        self._last_sample_time = time.monotonic()
        if k == self.state.k:  # the plant re-sent a sample: repeat our answer
            self._publish_command(k, self.state.last_command, self.state.last_measured)
            return
        if k > self.state.k:
            self._pending = (k, measured)
            self._compute_pending()

    # ----------------------------------------------------------------- the sample
    def _compute_pending(self) -> None:
        if self._pending is None:
            return
        k, measured = self._pending
        window = self.references.window(k, self.preview + 1)
        if window is None:
            return
        self._pending = None
        if self._scheduled is not None and due(self._scheduled, k):
            (settings, law), at_sample = self._scheduled.change, self._scheduled.at_sample
            self._scheduled = None
            self._switch(settings, law, k, at_sample)
        sample = AxisSample(k, measured, window[0], window[1], window[2])
        command = self.law.update(sample)
        self.state = self.state.advanced(k, command, sample.error, measured)
        data = self._publish_command(k, command, measured)
        if self._pub_display is not None and k % self._display_every == 0:
            self._pub_display.publish(data)
        self.references.trim(k)
        if self.end_sample is not None and k >= self.end_sample - 1 and \
                self.settings.exit_at_end:
            self._pub.wait_for_all_acked(ACK_TIMEOUT)
            self.finish()

    def _publish_command(self, k: int, command: float, measured: float) -> bytes:
        """Publish u(k) with the measurement it was computed from; return the message bytes."""
        sec, nanosec = self.grid.stamp(k)
        data = encode_joint_state(sec, nanosec, self._name, [measured], (), [command])
        self._pub.publish(data)
        return data

    def _on_watchdog(self) -> None:
        last = self._last_sample_time
        timeout = self.settings.peer_timeout
        running = self.end_sample is None or self.state.k < self.end_sample - 1
        if last is None or self.finished.done() or not running:
            return
        self.fault_if_plant_silent(f"axis {self.axis}", last, timeout, self.state.k)


def main(args: list[str] | None = None) -> None:
    """Run one axis node, as ``ros2 run cnc_axis_control axis_controller`` would."""
    sys.exit(run_nodes([AxisNode], args=args))


if __name__ == "__main__":
    main()
