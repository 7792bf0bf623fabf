"""The view node: the running graph served live to Foxglove over its WebSocket protocol.

Channels (JSON, log time = sample time k * Ts):

* ``/cnc/view/axis/<axis>``: position (mm), reference (mm), following error (µm), command (V);
* ``/cnc/view/contour``: geometric contour error and its running maximum (µm);
* ``/cnc/view/xy``: measured, reference and magnified XY point (mm) for the XY path;
* ``/cnc/view/law``: the law of each axis and every switch seen;
* ``/cnc/view/diagnostics``: the graph's /diagnostics statuses.

The view reads no per-sample topic: every axis node publishes its command of the displayed
samples on ``/cnc/<axis>/display`` (``display_rate``, 50 Hz by default, the view's ``rate``), and
the view subscribes to those (best effort) and to the reference chunks. A command carries u(k)
and the measurement y(k) it was computed from (the contract), so the view needs no reader of
``/cnc/joint_states``: it is never counted among the plant's ``min_subscribers`` in place of the
monitor or a recorder, and the graph never waits for it.
The server listens on 127.0.0.1 unless ``host`` says otherwise.
"""

from __future__ import annotations

import functools
import os
import sys
from typing import TYPE_CHECKING, Any

import foxglove
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterEvent
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from cnc_common.cdr import decode_joint_state
from cnc_common.errors import ConfigError
from cnc_common.interface import (
    PROGRAM_TOPIC,
    REFERENCE_TOPIC,
    ParamSpec,
    SampleGrid,
    display_topic,
)
from cnc_common.ros_interface import (
    DISPLAY_QOS,
    LATCHED_QOS,
    REFERENCE_QOS,
    GraphNode,
    run_nodes,
)
from cnc_common.trajectory_cdr import decode_trajectory
from cnc_interpolator.errors import PathError
from cnc_interpolator.program_io import parse_run
from cnc_view.frames import (
    Decimator,
    FrameAssembler,
    LawTracker,
    PathMagnifier,
    diagnostics_payload,
    frame_payloads,
)

if TYPE_CHECKING:
    from rclpy.task import Future

__all__ = ["CHANNEL_PREFIX", "SPECS", "ViewNode", "main"]

CHANNEL_PREFIX = "/cnc/view/"
LAW_EVERY_S = 1.0  # the law channel is repeated this often (a client that joins late sees it)

SPECS = [
    ParamSpec("host", "127.0.0.1", "Address the WebSocket server listens on (127.0.0.1: this "
              "computer only; 0.0.0.0: every interface).", read_only=True),
    ParamSpec("port", 8765, "TCP port of the WebSocket server (0: any free port).", "",
              0, 65535, read_only=True),
    ParamSpec("rate", 50.0, "Display rate: frames per second of sample time; the axis nodes' "
              "display_rate (the samples they publish on /cnc/<axis>/display).", "Hz", 1.0,
              1000.0, read_only=True),
    ParamSpec("magnification", 100.0, "Magnification of the contour deviation in the XY path.",
              "", 1.0, 1.0e6),
    ParamSpec("exit_at_end", True, "Exit cleanly once the program's last sample was shown.",
              read_only=True),
]

_SCHEMA_NUMBER = {"type": "number"}
_SCHEMA_POINT = {"type": "object", "properties": {"x": _SCHEMA_NUMBER, "y": _SCHEMA_NUMBER}}
SCHEMAS: dict[str, dict[str, Any]] = {
    "axis": {"type": "object", "properties": {
        "k": {"type": "integer"}, "time_s": _SCHEMA_NUMBER, "position_mm": _SCHEMA_NUMBER,
        "reference_mm": _SCHEMA_NUMBER, "following_error_um": _SCHEMA_NUMBER,
        "command_v": _SCHEMA_NUMBER}},
    "contour": {"type": "object", "properties": {
        "k": {"type": "integer"}, "time_s": _SCHEMA_NUMBER, "contour_error_um": _SCHEMA_NUMBER,
        "max_contour_error_um": _SCHEMA_NUMBER}},
    "xy": {"type": "object", "properties": {
        "k": {"type": "integer"}, "time_s": _SCHEMA_NUMBER, "measured_mm": _SCHEMA_POINT,
        "reference_mm": _SCHEMA_POINT, "magnified_mm": _SCHEMA_POINT,
        "magnification": _SCHEMA_NUMBER}},
    "law": {"type": "object", "properties": {
        "k": {"type": "integer"}, "laws": {"type": "object"}, "switches": {"type": "array"}}},
    "diagnostics": {"type": "object", "properties": {
        "k": {"type": "integer"}, "status": {"type": "array"}}},
}


def _schema_name(suffix: str) -> str:
    return suffix.split("/", maxsplit=1)[0]


class ViewNode(GraphNode):
    """Serves the graph's signals to Foxglove; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare parameters, start the server and subscribe; frames start with the program."""
        super().__init__("view", **kwargs)
        self.declare_table(SPECS)
        self._fox = foxglove.Context()
        self.server = foxglove.start_server(
            name="cnc view", host=str(self._param("host")), port=int(self._param("port")),
            context=self._fox)
        self._channels: dict[str, foxglove.Channel] = {}
        self._wrong_sample_reported = False
        self.grid: SampleGrid | None = None
        self.assembler: FrameAssembler | None = None
        self.magnifier: PathMagnifier | None = None
        self.axes: tuple[str, ...] = ()
        self.end_sample: int | None = None
        self.laws = LawTracker()
        self._newest = 0
        self._max_error_um = 0.0
        self._law_due = 0.0
        self._ticks_after_end = 0
        # Per axis: the client of its parameter services and the pending request (sent once the
        # services are discovered: a request sent before that is lost).
        self._param_clients: list[tuple[str, AsyncParameterClient, Future | None]] = []
        self.create_subscription(String, PROGRAM_TOPIC, self._on_program, LATCHED_QOS)
        self.create_subscription(JointTrajectory, REFERENCE_TOPIC, self._on_reference,
                                 REFERENCE_QOS, raw=True)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.create_subscription(ParameterEvent, "/parameter_events", self._on_parameters, 10)
        self.create_timer(1.0 / float(self._param("rate")), self._on_tick)
        self.get_logger().info(f"view: Foxglove WebSocket server on ws://{self._param('host')}:"
                               f"{self.server.port}")

    def _param(self, name: str) -> Any:
        return self.get_parameter(name).value

    # ----------------------------------------------------------------- channels
    def _channel(self, suffix: str) -> foxglove.Channel:
        channel = self._channels.get(suffix)
        if channel is None:
            channel = foxglove.Channel(CHANNEL_PREFIX + suffix, message_encoding="json",
                                       schema=SCHEMAS[_schema_name(suffix)],
                                       context=self._fox)
            self._channels[suffix] = channel
        return channel

    def _log(self, suffix: str, payload: dict[str, object], k: int) -> None:
        assert self.grid is not None
        self._channel(suffix).log(payload, log_time=k * self.grid.period_ns)

    # ----------------------------------------------------------------- inputs
    def _on_program(self, msg: String) -> None:
        if self.grid is not None:
            return
        try:
            program, ts, axes, n = parse_run(msg.data)
            decimator = Decimator(ts, float(self._param("rate")))
            magnifier = None if program is None else PathMagnifier(
                program.segments, float(self._param("magnification")))
        except (PathError, ConfigError) as error:
            self.get_logger().error(f"view: ignoring program: {error}")
            return
        self.grid, self.axes, self.end_sample = SampleGrid(ts), tuple(axes), n
        self.assembler, self.magnifier = FrameAssembler(axes, decimator), magnifier
        for axis in axes:
            self.create_subscription(JointState, display_topic(axis),
                                     functools.partial(self._on_display, axis), DISPLAY_QOS,
                                     raw=True)
            self._param_clients.append((axis, AsyncParameterClient(self, f"axis_{axis}"), None))
        # Every channel exists from now on, so a client sees them all advertised at once.
        suffixes = [f"axis/{a}" for a in axes] + ["law", "diagnostics"]
        suffixes += ["contour", "xy"] if magnifier is not None else []
        for suffix in suffixes:
            self._channel(suffix)
        self.get_logger().info(f"view: showing every {decimator.every} samples of {n}")

    def _on_reference(self, data: bytes) -> None:
        if self.grid is None or self.assembler is None:
            return
        try:
            chunk = decode_trajectory(data)
            start = self.grid.sample(chunk.sec, chunk.nanosec)
            columns = [chunk.names.index(a) for a in self.axes]
            period = self.grid.period_ns
            if any(t != i * period for i, t in enumerate(chunk.offsets_ns)):
                raise ValueError("reference points are not on consecutive samples")
        except (ValueError, ConfigError) as error:
            self.get_logger().error(f"view: ignoring reference chunk: {error}")
            return
        self.assembler.add_reference(start, chunk.positions[:, columns])

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        if self.grid is None:
            return
        statuses = [{"name": s.name, "level": _level(s.level), "message": s.message,
                     "hardware_id": s.hardware_id, "values": {v.key: v.value for v in s.values}}
                    for s in msg.status]
        try:
            k = self.grid.sample(msg.header.stamp.sec, msg.header.stamp.nanosec)
        except ConfigError:
            k = self._newest  # a status not stamped on the sample grid
        self._log("diagnostics", diagnostics_payload(k, statuses), k)

    def _on_parameters(self, event: ParameterEvent) -> None:
        axis = next((a for a in self.axes if event.node == f"/axis_{a}"), None)
        if axis is None:
            return
        for param in list(event.new_parameters) + list(event.changed_parameters):
            if param.name == "controller" and self.laws.set(axis, param.value.string_value,
                                                            self._newest):
                self._publish_law()

    def _publish_law(self) -> None:
        if self.grid is not None:
            self._log("law", self.laws.payload(self._newest), self._newest)

    # ----------------------------------------------------------------- the display tick
    def _on_display(self, axis: str, data: bytes) -> None:
        """Take ``axis``'s command of one displayed sample."""
        if self.grid is None or self.assembler is None:
            return
        try:
            message = decode_joint_state(data)
            k = self.grid.sample(message.sec, message.nanosec)
            command, measured = message.effort[0], message.position[0]
        except (ValueError, IndexError, ConfigError) as error:
            self.get_logger().error(f"view: ignoring a malformed display sample: {error}")
            return
        self._newest = max(self._newest, k)
        if not self.assembler.decimator.wants(k) and not self._wrong_sample_reported:
            self._wrong_sample_reported = True
            self.get_logger().error(
                f"view: axis {axis} displays sample {k}, not a multiple of the view's "
                f"{self.assembler.decimator.every} samples: set the view's rate to the axis "
                "nodes' display_rate")
        self.assembler.add_command(axis, k, command, measured)

    def _collect_initial_laws(self) -> None:
        for entry in list(self._param_clients):
            axis, client, future = entry
            if future is None:
                if client.services_are_ready():
                    index = self._param_clients.index(entry)
                    self._param_clients[index] = (axis, client,
                                                  client.get_parameters(["controller"]))
                continue
            if future.done():
                self._param_clients.remove(entry)
                result = future.result()
                values = result.values if result is not None else []
                if values and axis not in self.laws.laws:  # a parameter event may be newer
                    self.laws.set(axis, values[0].string_value, self._newest)
                    self._publish_law()

    def _on_tick(self) -> None:
        if self.assembler is None or self.grid is None or self.finished.done():
            return
        self._collect_initial_laws()
        for frame in self.assembler.take_complete():
            payloads = frame_payloads(frame, self.axes, self.grid.ts, self.magnifier,
                                      self._max_error_um)
            contour = payloads.get("contour")
            if contour is not None:
                self._max_error_um = float(contour["max_contour_error_um"])  # type: ignore[arg-type]
            for suffix, payload in payloads.items():
                self._log(suffix, payload, frame.k)
        now = self.get_clock().now().nanoseconds * 1e-9
        if now >= self._law_due and self.laws.laws:
            self._law_due = now + LAW_EVERY_S
            self._publish_law()
        every = self.assembler.decimator.every
        if self.end_sample is not None and self._newest >= (self.end_sample - 1) // every * every:
            # One more tick after the last shown sample: its commands and chunk are in by then.
            self._ticks_after_end += 1
            if self._ticks_after_end > 1 and self._param("exit_at_end"):
                self.get_logger().info(f"view: run of {self.end_sample} samples shown")
                self.finish()

    def destroy_node(self) -> None:
        """Stop the server and the readers."""
        self.server.stop()
        super().destroy_node()


def _level(level: bytes | int) -> int:
    """A DiagnosticStatus level (rclpy gives a byte) as an integer (0 OK ... 3 STALE)."""
    return level[0] if isinstance(level, bytes) else int(level)


#: The view's niceness: below the graph's nodes, so its wake-ups never preempt the loop's.
VIEW_NICE = 10


def yield_to_the_machine() -> None:
    """Run this process (every thread it starts from now on) below the machine's nodes.

    SCHED_BATCH (no preemption of a running task at wake-up) at niceness ``VIEW_NICE``: on the
    plain scheduler the view's 250 wake-ups a second otherwise preempt the per-sample loop's
    processes (measured with ``scripts/bench_view.py``). Nodes at SCHED_FIFO are above both.
    """
    os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
    os.nice(VIEW_NICE - os.nice(0))


def main(args: list[str] | None = None) -> None:
    """Run the view node, as ``ros2 run cnc_view view`` would (below the machine's nodes)."""
    yield_to_the_machine()
    sys.exit(run_nodes([ViewNode], args=args))


if __name__ == "__main__":
    main()

