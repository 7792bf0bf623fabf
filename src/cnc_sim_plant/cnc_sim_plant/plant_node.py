"""The plant node: the machine on the graph, a thin shell over :mod:`cnc_sim_plant.supervisor`.

Lockstep (default): publish y(k) on /cnc/joint_states, wait until every axis sent u(k), apply
them, publish y(k+1). A waiting sample is re-published every ``resend_period``; an axis silent
for ``peer_timeout`` is a fault that names it. Real time: sample 0 is re-published the same way
until every axis has answered it (discovery may finish later on the axes' side), and only then
does a wall-clock timer start; it ticks every Ts and applies the newest command of each axis.
Late commands count as deadline misses. An axis silent for ``command_timeout`` is a fault, and
so is one that answered neither the current nor the previous sample in time at
``max_consecutive_misses`` ticks in a row (an axis a period late keeps control).

The backend (``sim`` or ``hal``) is enabled before sample 0 and made safe (0 V, disabled) on
every fault and at exit; the rest of the graph cannot tell the backends apart. The plant also
reads /cnc/reference to check each axis's following error, travel and command against its
safety limits (:mod:`cnc_sim_plant.safety`); a trip is a fault reported at ERROR level on
/diagnostics with axis, quantity, value and limit.

Every decision is the supervisor's; this node turns messages and timers into its events and
its outputs into publishes, logs and the end of the node.
"""

from __future__ import annotations

import json
import sys
import time
from typing import TYPE_CHECKING, Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from cnc_common.cdr import decode_joint_state, encode_clock, encode_joint_state
from cnc_common.errors import ConfigError
from cnc_common.interface import (
    JOINT_STATES_TOPIC,
    PROGRAM_TOPIC,
    REFERENCE_TOPIC,
    ParamSpec,
    SampleGrid,
    command_topic,
    merge_specs,
)
from cnc_common.ros_codecs import decode_reference_cdr, time_msg
from cnc_common.ros_interface import (
    ACK_TIMEOUT,
    LATCHED_QOS,
    REFERENCE_QOS,
    STREAM_QOS,
    GraphNode,
    run_nodes,
)
from cnc_sim_plant.config import (
    BACKENDS,
    PlantSettings,
    axis_specs,
    backend_specs,
    plant_specs,
)
from cnc_sim_plant.hal_backend import HalMachine
from cnc_sim_plant.machine import Machine
from cnc_sim_plant.supervisor import (
    Command,
    Output,
    Phase,
    PlantSupervisor,
    Program,
    Reference,
    Result,
    Tick,
    Timeouts,
    Watchdog,
)

if TYPE_CHECKING:
    from rclpy.parameter import Parameter
    from rclpy.timer import Timer

    from cnc_sim_plant.safety import Trip

__all__ = ["PlantNode", "main"]

DIAGNOSTICS_EVERY = 1000  # samples between /diagnostics messages
SERVO_LOCK_PERIODS = 20  # periods to wait for the servo count to advance once, at start
SERVO_PHASE = 0.5  # of a period: the plant's tick behind the servo thread's edge
CLOCK_CHECK_EVERY = 100  # samples between checks whether anybody listens to /clock
DIAGNOSTIC_ACK_TIMEOUT = Duration(seconds=0.5)  # the machine is already safe while we wait


class PlantNode(GraphNode):
    """The machine on the graph: messages and timers in, :class:`PlantSupervisor` outputs out."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare parameters, build the machine and its supervisor, wait for the axis nodes."""
        super().__init__("plant", **kwargs)
        # The axes and the model decide which per-axis parameters exist: read them first.
        common = self.declare_table(plant_specs())
        axes = [str(a) for a in self.get_parameter("axes").value]
        model = str(self.get_parameter("model").value)
        per_axis = self.declare_table(merge_specs([axis_specs(a, model) for a in axes]).values())
        self.backend = str(self.get_parameter("backend").value)
        backend = self.declare_table(backend_specs(self.backend))
        self._specs: dict[str, ParamSpec] = common | per_axis | backend
        values = {name: self.get_parameter(name).value for name in self._specs}
        self.settings = PlantSettings.from_values(values)
        self.machine = BACKENDS[self.backend](self.settings)
        # The HAL machine, once: its servo clock and its trip's reference pins, per sample.
        self._hal = self.machine if isinstance(self.machine, HalMachine) else None
        self.supervisor = PlantSupervisor(
            self.machine, mode=self.settings.mode, now=time.monotonic(),
            timeouts=Timeouts.from_values(values),
            limits=PlantSupervisor.limits_from_values(self.settings.axes, values))
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self._joint_names = list(self.settings.axes)
        self._min_subscribers = int(values["min_subscribers"])
        self._publish_clock = bool(values["publish_clock"])
        self._clock_listened = True
        self.grid = SampleGrid(self.settings.ts)
        self._pub_states = self.create_publisher(JointState, JOINT_STATES_TOPIC, STREAM_QOS)
        self._pub_clock = self.create_publisher(Clock, "/clock", STREAM_QOS)
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._subs = {
            axis: self.create_subscription(
                JointState, command_topic(axis), self._on_command, STREAM_QOS, raw=True
            )
            for axis in self.settings.axes
        }
        self._program_sub = self.create_subscription(String, PROGRAM_TOPIC, self._on_program,
                                                     LATCHED_QOS)
        self.create_subscription(JointTrajectory, REFERENCE_TOPIC, self._on_reference,
                                 REFERENCE_QOS, raw=True)
        self._watchdog = self.create_timer(0.02, self._on_watchdog)
        self._rt_timer: Timer | None = None
        self.get_logger().info(
            f"plant: axes {', '.join(self.settings.axes)}, Ts={self.settings.ts} s, "
            f"mode {self.settings.mode}, backend {self.backend}"
            + (f", model {self.settings.model}" if self.backend == "sim" else "")
        )

    @property
    def end_sample(self) -> int | None:
        """The program's length in samples, once /cnc/program arrived."""
        return self.supervisor.end_sample

    # ----------------------------------------------------------------- parameters
    def _on_parameters_set(self, params: list[Parameter]) -> None:
        """Live changes: the supervisor's timeouts and limits, the simulated drive gains."""
        values = {name: self.get_parameter(name).value for name in self._specs}
        self.supervisor.timeouts = Timeouts.from_values(values)
        try:
            self.supervisor.limits = PlantSupervisor.limits_from_values(self.settings.axes,
                                                                        values)
        except ConfigError as error:  # e.g. min_position above max_position: keep the old
            self.get_logger().error(f"plant: safety limits unchanged: {error}")
        for param in params:
            axis, _, name = param.name.partition(".")
            if name == "gain_scale" and isinstance(self.machine, Machine):
                self.machine.set_gain_scale(axis, float(param.value))

    # ----------------------------------------------------------------- events in
    def _on_program(self, msg: String) -> None:
        try:
            data = json.loads(msg.data)
            event = Program(int(data["n_samples"]), data.get("program"),
                            tuple(str(a) for a in data.get("axes", ())))
        except (ValueError, KeyError, TypeError, AttributeError) as error:
            self.get_logger().error(
                f"plant: ignoring malformed program on {PROGRAM_TOPIC}: {error!r}"
            )
            return
        self._apply(self.supervisor.update(time.monotonic(), event))

    def _on_reference(self, data: bytes) -> None:
        try:
            chunk = decode_reference_cdr(data, self.settings.ts)
        except (ConfigError, ValueError) as error:
            self.get_logger().error(f"plant: ignoring reference chunk: {error}")
            return
        event = Reference(chunk.start, chunk.names, chunk.position, chunk.velocity)
        self._apply(self.supervisor.update(time.monotonic(), event))

    def _on_command(self, data: bytes) -> None:
        try:
            msg = decode_joint_state(data)
            event = Command(msg.name[0], self.grid.sample(msg.sec, msg.nanosec), msg.effort[0])
        except (IndexError, KeyError, ValueError) as error:
            self.get_logger().error(f"plant: ignoring malformed command: {error}")
            return
        self._apply(self.supervisor.update(time.monotonic(), event))

    def _on_tick(self) -> None:
        servo = None if self._hal is None else self._hal.servo_count()
        self._apply(self.supervisor.update(time.monotonic(), Tick(servo)))

    def _on_watchdog(self) -> None:
        event = Watchdog()
        if self.supervisor.phase is Phase.CONNECTING:
            event = Watchdog(tuple(self._missing_peers()),
                             self._program_sub.get_publisher_count() > 0)
        self._apply(self.supervisor.update(time.monotonic(), event))

    def _missing_peers(self) -> list[str]:
        missing = [command_topic(a) for a, s in self._subs.items() if s.get_publisher_count() < 1]
        wanted = max(len(self.settings.axes), self._min_subscribers)
        have = self._pub_states.get_subscription_count()
        if have < wanted:
            missing.append(f"{JOINT_STATES_TOPIC} subscribers ({have} of {wanted})")
        return missing

    # ----------------------------------------------------------------- results out
    def _apply(self, out: Output) -> None:
        """Carry out the supervisor's output: log, publish, start the clock or end."""
        for note in out.notes:
            self.get_logger().info(note)
        if out.result is Result.PUBLISH:
            self._publish_sample()
        elif out.result is Result.START_CLOCK:
            self._lock_to_servo_thread()
            self._rt_timer = self.create_timer(self.settings.ts, self._on_tick)
        elif out.result is Result.IGNORED:
            self.get_logger().error(out.message)
        elif out.result is Result.COMPLETE:
            self._complete(out.message)
        elif out.result is Result.FAULT:
            self._stop_clock()
            self._publish_diagnostics(out.message, out.trip)
            # The fault's diagnostic must reach its listeners before this node exits.
            self._pub_diag.wait_for_all_acked(DIAGNOSTIC_ACK_TIMEOUT)
            super().finish(out.message)

    def _lock_to_servo_thread(self) -> None:
        """Servo-clocked HAL: wait until half a period after the thread's edge (timer phase).

        rcl's timer keeps its phase (a late tick skips, it does not shift), and so does the
        servo thread: locked once, every tick falls between two of the thread's periods.
        """
        if self._hal is None or not self._hal.servo_clock:
            return
        ts = self.settings.ts
        edge = self._hal.servo_edge(timeout=SERVO_LOCK_PERIODS * ts)
        if edge is None:
            self.get_logger().error("plant: the HAL servo count (pin servo-count) did not advance "
                                    f"within {SERVO_LOCK_PERIODS} periods: is the thread's "
                                    "threadtest count wired to it (hal.nets_file)?")
            return
        time.sleep((edge + SERVO_PHASE * ts - time.monotonic()) % ts)
        self.get_logger().info(f"plant: sample clock locked to the HAL servo thread "
                               f"({SERVO_PHASE:.1f} period behind its edge)")

    def _publish_sample(self) -> None:
        k = self.machine.k
        positions, velocities = self.machine.measure()
        if self._hal is not None:
            self._hal.expect(self.supervisor.ferror_bounds())
        sec, nanosec = self.grid.stamp(k)
        self._pub_states.publish(
            encode_joint_state(sec, nanosec, self._joint_names, positions, velocities)
        )
        if self._publish_clock and k % CLOCK_CHECK_EVERY == 0:
            # Asking for the subscriber count costs as much as a publish: ask now and then.
            self._clock_listened = self._pub_clock.get_subscription_count() > 0
        if self._publish_clock and self._clock_listened:
            self._pub_clock.publish(encode_clock(sec, nanosec))
        if k % DIAGNOSTICS_EVERY == 0:
            self._publish_diagnostics()

    def _complete(self, message: str) -> None:
        self._publish_diagnostics()
        # The last samples must reach the monitor and interpolator before this node exits.
        self._pub_states.wait_for_all_acked(ACK_TIMEOUT)
        self.get_logger().info(message)
        self._stop_clock()
        self.finish()

    def _stop_clock(self) -> None:
        if self._rt_timer is not None:
            self._rt_timer.cancel()

    # ----------------------------------------------------------------- ending
    def finish(self, fault: str | None = None) -> None:
        """Make the machine safe first (0 V, disabled), then end the node."""
        self.supervisor.stop()
        if fault is not None and not self.finished.done():
            fault += self.supervisor.timing_text()
            self._publish_diagnostics(fault)
        super().finish(fault)

    def destroy_node(self) -> None:
        """Release the backend (a HAL component leaves the machine safe and unloads)."""
        self.machine.close()
        super().destroy_node()

    # ----------------------------------------------------------------- diagnostics
    def _publish_diagnostics(self, fault: str | None = None, trip: Trip | None = None) -> None:
        values = [
            KeyValue(key="sample", value=str(self.machine.k)),
            KeyValue(key="mode", value=self.settings.mode),
        ]
        if self.settings.mode == "realtime":
            s = self.supervisor.stats.summary()
            values += [KeyValue(key=k, value=f"{v}") for k, v in vars(s).items()]
        if trip is not None:
            values += [KeyValue(key=k, value=str(v)) for k, v in vars(trip).items()]
        if fault is not None:
            values += [KeyValue(key=f"output.{a}", value=repr(u))
                       for a, u in zip(self.settings.axes, self.machine.outputs(), strict=True)]
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK if fault is None else DiagnosticStatus.ERROR,
            name="cnc/plant",
            message="running" if fault is None else fault,
            hardware_id=self.backend,
            values=values,
        )
        array = DiagnosticArray(status=[status])
        array.header.stamp = time_msg(self.machine.k, self.settings.ts)
        self._pub_diag.publish(array)


def main(args: list[str] | None = None) -> None:
    """Run the plant node, as ``ros2 run cnc_sim_plant plant`` would."""
    sys.exit(run_nodes([PlantNode], args=args))


if __name__ == "__main__":
    main()
