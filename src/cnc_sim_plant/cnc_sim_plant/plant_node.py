"""The plant node: the machine on the graph (thin wrapper around :mod:`cnc_sim_plant.machine`).

Lockstep (default): publish y(k) on /cnc/joint_states, wait until every axis sent u(k), apply
them, publish y(k+1). A waiting sample is re-published every ``resend_period``; an axis silent
for ``peer_timeout`` is a fault that names it. Real time: sample 0 is re-published the same way
until every axis has answered it (discovery may finish later on the axes' side), and only then
does a wall-clock timer start; it ticks every Ts and applies the newest command of each axis.
Late commands count as deadline misses. An axis silent for ``command_timeout`` is a fault, and
so is one that answered neither the current nor the previous sample in time at
``max_consecutive_misses`` ticks in a row (an axis a period late keeps control).

The backend (``sim`` or ``hal``) is enabled before sample 0 and made safe (0 V, disabled) on
every fault and at exit; the rest of the graph cannot tell the backends apart.
"""

from __future__ import annotations

import json
import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.timer import Timer
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from cnc_common.cdr import decode_joint_state, encode_clock, encode_joint_state
from cnc_common.errors import ConfigError
from cnc_common.interface import (
    JOINT_STATES_TOPIC,
    PROGRAM_TOPIC,
    ParamSpec,
    SampleGrid,
    command_topic,
    merge_specs,
)
from cnc_common.ros_codecs import time_msg
from cnc_common.ros_interface import (
    ACK_TIMEOUT,
    LATCHED_QOS,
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
from cnc_sim_plant.errors import PlantError
from cnc_sim_plant.lockstep import CommandGate, TickStats

__all__ = ["PlantNode", "main"]

DIAGNOSTICS_EVERY = 1000  # samples between /diagnostics messages
CLOCK_CHECK_EVERY = 100  # samples between checks whether anybody listens to /clock


class PlantNode(GraphNode):
    """Simulated machine node; see the module docstring for the protocol."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare parameters, build the machine and wait for the axis nodes."""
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
        self.gate = CommandGate(self.settings.axes)
        self.stats = TickStats()
        self.end_sample: int | None = None
        self._started = False
        self._waiting_since = time.monotonic()
        self._last_publish = 0.0
        self._created = time.monotonic()
        self._last_command = dict.fromkeys(self.settings.axes, self._created)
        self._stale_in_a_row = dict.fromkeys(self.settings.axes, 0)
        self._joint_names = list(self.settings.axes)
        self._publish_clock = bool(self._param("publish_clock"))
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
        self.create_subscription(String, PROGRAM_TOPIC, self._on_program, LATCHED_QOS)
        self._watchdog = self.create_timer(0.02, self._on_watchdog)
        self._rt_timer: Timer | None = None
        self.get_logger().info(
            f"plant: axes {', '.join(self.settings.axes)}, Ts={self.settings.ts} s, "
            f"mode {self.settings.mode}, backend {self.backend}"
            + (f", model {self.settings.model}" if self.backend == "sim" else "")
        )

    # ----------------------------------------------------------------- parameters
    def _param(self, name: str) -> Any:
        return self.get_parameter(name).value

    # ----------------------------------------------------------------- program
    def _on_program(self, msg: String) -> None:
        try:
            n = int(json.loads(msg.data)["n_samples"])
        except (ValueError, KeyError, TypeError) as error:
            self.get_logger().error(
                f"plant: ignoring malformed program on {PROGRAM_TOPIC}: {error!r}"
            )
            return
        self.end_sample = n
        self.get_logger().info(f"plant: program of {n} samples")
        self._maybe_finish()

    # ----------------------------------------------------------------- start-up
    def _missing_peers(self) -> list[str]:
        missing = [command_topic(a) for a, s in self._subs.items() if s.get_publisher_count() < 1]
        wanted = max(len(self.settings.axes), int(self._param("min_subscribers")))
        have = self._pub_states.get_subscription_count()
        if have < wanted:
            missing.append(f"{JOINT_STATES_TOPIC} subscribers ({have} of {wanted})")
        return missing

    def _try_start(self) -> None:
        missing = self._missing_peers()
        if not missing:
            try:
                self.machine.enable()
            except (PlantError, ConfigError) as error:
                self.finish(f"plant: fault: {error}")
                return
            self._started = True
            self.get_logger().info("plant: all axis nodes connected, starting")
            self._last_command = dict.fromkeys(self.settings.axes, time.monotonic())
            self._publish_sample()
            return
        if time.monotonic() - self._created > self._param("startup_timeout"):
            self.finish(
                f"plant: fault: peers missing after {self._param('startup_timeout')} s: "
                f"{'; '.join(missing)}"
            )

    # ----------------------------------------------------------------- sampling
    def _publish_sample(self) -> None:
        k = self.machine.k
        positions, velocities = self.machine.measure()
        sec, nanosec = self.grid.stamp(k)
        self._pub_states.publish(
            encode_joint_state(sec, nanosec, self._joint_names, positions, velocities)
        )
        if self._publish_clock and k % CLOCK_CHECK_EVERY == 0:
            # Asking for the subscriber count costs as much as a publish: ask now and then.
            self._clock_listened = self._pub_clock.get_subscription_count() > 0
        if self._publish_clock and self._clock_listened:
            self._pub_clock.publish(encode_clock(sec, nanosec))
        self._last_publish = self._waiting_since = time.monotonic()
        if k % DIAGNOSTICS_EVERY == 0:
            self._publish_diagnostics()

    def _on_command(self, data: bytes) -> None:
        try:
            msg = decode_joint_state(data)
            k = self.grid.sample(msg.sec, msg.nanosec)
            complete = self.gate.offer(msg.name[0], k, msg.effort[0])
        except (IndexError, KeyError, ValueError) as error:
            self.get_logger().error(f"plant: ignoring malformed command: {error}")
            return
        self._last_command[msg.name[0]] = time.monotonic()
        if not (complete and self._started):
            return
        if self.settings.mode == "lockstep":
            self._step(self.gate.take())
        elif self._rt_timer is None:
            self._start_clock()

    def _start_clock(self) -> None:
        """Real time: every axis answered sample 0, so the wall clock starts now."""
        self._last_command = dict.fromkeys(self.settings.axes, time.monotonic())
        self._rt_timer = self.create_timer(self.settings.ts, self._on_tick)
        self.get_logger().info("plant: every axis answered sample 0, running in real time")

    def _step(self, commands: list[float]) -> None:
        try:
            self.machine.advance(commands)
        except PlantError as error:
            self.finish(f"plant: fault: {error}")
            return
        if self.machine.k == 1 and self.settings.mode == "lockstep":
            # Discovery may finish later on the axes' side than on ours: only now is it done.
            self.get_logger().info("plant: every axis answered sample 0, running")
        if not self._maybe_finish():
            self._publish_sample()

    def _on_tick(self) -> None:
        if self.finished.done():
            return
        self.stats.tick(time.monotonic_ns())
        tick = self.gate.take_latest()
        if tick.late:
            self.stats.misses += 1
        fault = self._realtime_fault(tick.stale, time.monotonic())
        if fault is not None:
            self.finish(f"plant: fault: {fault}")
            return
        self._step(tick.commands)

    def _realtime_fault(self, stale: list[str], now: float) -> str | None:
        """The command watchdog and the deadline-miss limit of real-time mode."""
        limit = float(self._param("command_timeout"))
        silent = [a for a, t in self._last_command.items() if now - t > limit]
        if silent:
            return (f"no command from {', '.join(f'axis_{a}' for a in silent)} for "
                    f"{now - self._last_command[silent[0]]:.3f} s (command_timeout {limit} s) "
                    f"at sample {self.machine.k}; commands forced to 0 V")
        most = int(self._param("max_consecutive_misses"))
        for axis in self.settings.axes:
            self._stale_in_a_row[axis] = self._stale_in_a_row[axis] + 1 if axis in stale else 0
            if self._stale_in_a_row[axis] >= most:
                return (f"axis_{axis} missed {self._stale_in_a_row[axis]} deadlines in a row, "
                        "answering neither the current nor the previous sample in time "
                        f"(max_consecutive_misses {most}) at sample {self.machine.k}; "
                        "commands forced to 0 V")
        return None

    def _maybe_finish(self) -> bool:
        if self.end_sample is None or self.machine.k < self.end_sample:
            return False
        if self._param("exit_at_end") and not self.finished.done():
            self._publish_diagnostics()
            # The last samples must reach the monitor and interpolator before this node exits.
            self._pub_states.wait_for_all_acked(ACK_TIMEOUT)
            self.get_logger().info(
                f"plant: program complete after {self.machine.k} samples" + self._timing_text()
            )
            if self._rt_timer is not None:
                self._rt_timer.cancel()
            self.finish()
        return True

    def _on_watchdog(self) -> None:
        if self.finished.done():
            return
        if not self._started:
            self._try_start()
            return
        if self._rt_timer is not None:
            return  # real time and running: the ticks watch the axes
        if self.settings.mode == "realtime":
            try:
                self.machine.hold()  # sample 0 waits for the axes: keep the drives alive
            except (PlantError, ConfigError) as error:
                self.finish(f"plant: fault: {error}")
                return
        now = time.monotonic()
        waited = now - self._waiting_since
        # Until the first sample is answered, discovery may still be settling on either side.
        limit = self._param("peer_timeout" if self.gate.k > 0 else "startup_timeout")
        if waited > limit:
            missing = ", ".join(
                f"axis_{a} (no message on {command_topic(a)})" for a in self.gate.missing()
            )
            self.finish(
                f"plant: fault: no command for sample {self.gate.k} within "
                f"{limit} s from {missing}"
            )
        elif now - self._last_publish > self._param("resend_period"):
            self._publish_sample()
            self._waiting_since = now - waited

    # ----------------------------------------------------------------- ending
    def finish(self, fault: str | None = None) -> None:
        """Make the machine safe first (0 V, disabled), then end the node."""
        self.machine.safe_stop()
        if fault is not None and not self.finished.done():
            fault += self._timing_text()
            self._publish_diagnostics(fault)
        super().finish(fault)

    def destroy_node(self) -> None:
        """Release the backend (a HAL component leaves the machine safe and unloads)."""
        self.machine.close()
        super().destroy_node()

    # ----------------------------------------------------------------- diagnostics
    def _timing_text(self) -> str:
        if self.settings.mode != "realtime":
            return ""
        s = self.stats.summary()
        return (
            f"; period mean {s.period_mean_us:.1f} us, jitter {s.jitter_us:.1f} us, "
            f"p99 {s.period_p99_us:.1f} us, max {s.period_max_us:.1f} us, "
            f"deadline misses {s.deadline_misses}"
        )

    def _publish_diagnostics(self, fault: str | None = None) -> None:
        values = [
            KeyValue(key="sample", value=str(self.machine.k)),
            KeyValue(key="mode", value=self.settings.mode),
        ]
        if self.settings.mode == "realtime":
            s = self.stats.summary()
            values += [KeyValue(key=k, value=f"{v}") for k, v in vars(s).items()]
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
