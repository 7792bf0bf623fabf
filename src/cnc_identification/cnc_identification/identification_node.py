"""The identification node: runs the closed-loop PRBS experiment on the graph (thin wrapper).

During an experiment this node *is* the reference source (it replaces the interpolator): it
publishes the run description on /cnc/program (latched: ``n_samples``, ``ts``, ``axes``,
``"program": null``; the plant and the axis nodes only read ``n_samples``) and the reference
on /cnc/reference, staying ``lookahead`` samples ahead of /cnc/joint_states. It records u(k)
from /cnc/<axis>/command and y(k) from /cnc/joint_states (both raw CDR) and, per identified
axis, publishes the model on the latched /cnc/<axis>/model (std_msgs/String, JSON of
:func:`cnc_identification.report.model_message`). The schedule, the safety checks and all
the math are in the ROS-free core (:mod:`.plan`, :mod:`.experiment`, :mod:`.identify`), and
every decision of the run is :class:`.session.IdentificationSession`'s, a pure state machine
this node feeds with typed events (samples, timer ticks, results, push answers) and whose
actions (announce, send reference, publish, push, write, exit) it performs.

Why one run for all axes, one after the other (rather than one run per axis): the plant,
its noise generators and the axis nodes start once; the held axes are under position control
while the other one is excited (as on the machine, where the axes cannot be switched off);
and every model exists at the same time, so they can be pushed into live axis nodes together
before the run ends. The axes are excited one at a time because the CLOE methods identify a
single-input loop: exciting both at once would gain nothing for uncoupled axes.

Sequence: wait for y(0) (the start positions), run the experiments (:mod:`.plan`) at the
plant's pace, then hold every axis at its start while a worker thread runs the core's
identification on the records. The hold is sent in real time (``hold_lookahead`` samples
ahead), so a real-time plant never starves and a lockstep plant neither waits longer than
its peer timeout nor burns the CPU the identification needs; ``n_samples`` on /cnc/program is
extended (:data:`ANNOUNCE_MARGIN`) as long as the identification takes. Each model is
published when ready and, with ``push``, set in the running axis node with one
``set_parameters_atomically`` call (model.b, model.a, model.delay together, so a model-based
law uses the new model from the next sample and never a mix of old and new). Then the
results are written (``output_dir``), the run is ended :data:`ENDING_MARGIN` samples later,
and the node exits once the plant has left (the plant waits for our acknowledgement of its
last sample), with every problem of the run as its fault.

Safety: every command sample is checked against the limits (following error, command,
travel, standstill before the PRBS). A violation holds the reference of every axis from the
first sample not yet sent (at most ``lookahead`` samples after the violation), shortens the
run, reports the reason and skips the remaining experiments; the node then exits with the
reason as its fault.
"""

from __future__ import annotations

import datetime
import json
import queue
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from cnc_common.cdr import decode_joint_state
from cnc_common.errors import ConfigError
from cnc_common.interface import (
    JOINT_STATES_TOPIC,
    PROGRAM_TOPIC,
    REFERENCE_TOPIC,
    SampleGrid,
    command_topic,
)
from cnc_common.ros_codecs import ReferenceChunk, encode_reference_cdr
from cnc_common.ros_interface import (
    ACK_TIMEOUT,
    LATCHED_QOS,
    REFERENCE_QOS,
    STREAM_QOS,
    GraphNode,
    parameter_values,
    run_nodes,
)
from cnc_identification.config import SPECS, settings_from_values
from cnc_identification.plan import ExperimentPlan
from cnc_identification.report import axis_params, model_message
from cnc_identification.robustness import push_problem
from cnc_identification.session import (
    ANNOUNCE_MARGIN,
    ENDING_MARGIN,
    PLANT_EXIT_WAIT,
    Action,
    Announce,
    Command,
    Event,
    Exit,
    IdentificationSession,
    Identified,
    Job,
    JointStates,
    Log,
    PublishModel,
    PushAnswered,
    RequestPush,
    SendReference,
    SessionConfig,
    StartIdentification,
    Tick,
    WriteResults,
    identify_jobs,
)

if TYPE_CHECKING:
    from collections.abc import Callable

    from rclpy.task import Future

__all__ = ["ANNOUNCE_MARGIN", "ENDING_MARGIN", "MODEL_TOPIC", "PLANT_EXIT_WAIT", "SPECS",
           "IdentificationNode", "Job", "identify_jobs", "main", "model_topic"]

MODEL_TOPIC = "/cnc/{axis}/model"
_RESULTS_FILE = "identification.json"
_PARAMS_FILE = "identified_params.yaml"
_RECORDS_FILE = "records.npz"


def model_topic(axis: str) -> str:
    """Return the latched model topic of ``axis``."""
    return MODEL_TOPIC.format(axis=axis)


def _axes_text(axes: list[str]) -> str:
    if len(axes) == 1:
        return f"axis {axes[0]}"
    return f"axes {', '.join(axes)} one after the other"


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


class IdentificationNode(GraphNode):
    """Runs the identification experiment; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare and check the parameters, plan the experiment and connect the topics."""
        super().__init__("identification", **kwargs)
        self._specs = self.declare_table(SPECS)
        values = parameter_values(self, SPECS)
        self.axes = [str(a) for a in values["axes"]]
        try:
            self.settings, self.estimation = settings_from_values(values)
            self.plan = ExperimentPlan(self.axes, [str(a) for a in values["identify"]],
                                       self.settings)
        except ValueError as error:  # the core's and the table's errors name value and limit
            raise ConfigError(f"identification: {error}") from error
        self.ts = self.settings.ts
        self.grid = SampleGrid(self.ts)
        lookahead = int(values["lookahead"])
        self.session = IdentificationSession(SessionConfig(
            axes=tuple(self.axes), plan=self.plan, lookahead=lookahead,
            hold_lookahead=max(int(values["hold_lookahead"]), lookahead),
            push=bool(values["push"]),
            push_check=push_problem if values["push_check"] else None), chunk=int(values["chunk"]))
        self.output_dir = str(values["output_dir"])
        self.identified = self.session.identified
        self._results: queue.SimpleQueue[tuple[str, dict[str, Any] | None, str | None]] = (
            queue.SimpleQueue())
        self._worker: threading.Thread | None = None
        self._pushes: dict[str, tuple[float, dict[str, Any], Future | None]] = {}
        self._pub_ref = self.create_publisher(JointTrajectory, REFERENCE_TOPIC, REFERENCE_QOS)
        self._pub_program = self.create_publisher(String, PROGRAM_TOPIC, LATCHED_QOS)
        self._pub_models = {a: self.create_publisher(String, model_topic(a), LATCHED_QOS)
                            for a in self.identified}
        self._push_clients: dict[str, tuple[str, AsyncParameterClient]] = {}
        if values["push"]:  # created now, so discovery happens during the experiment
            for axis in self.identified:
                target = str(values["push_node"]).format(axis=axis)
                self._push_clients[axis] = (target, AsyncParameterClient(self, target))
        self._sub_states = self.create_subscription(
            JointState, JOINT_STATES_TOPIC, self._on_joint_states, STREAM_QOS, raw=True)
        for column, axis in enumerate(self.axes):
            self.create_subscription(JointState, command_topic(axis),
                                     self._command_handler(column), STREAM_QOS, raw=True)
        self.create_timer(0.02, self._on_timer)
        self._perform(self.session.initial_actions())
        s = self.settings
        self.get_logger().info(
            f"identification: {_axes_text(self.identified)}, PRBS "
            f"n={s.bits} p={s.divider} +-{s.amplitude:g} mm x {s.length} samples, Kp={s.kp:g} "
            f"V/mm, {self.plan.planned_samples} samples planned")

    def _param(self, name: str) -> Any:
        return self.get_parameter(name).value

    @property
    def phase(self) -> str:
        """The session's phase (waiting, running, computing, ending, ended)."""
        return str(self.session.phase)

    # ----------------------------------------------------------------- the cycle
    def _feed(self, event: Event) -> None:
        """Pass one event to the session and perform its actions."""
        self.session.chunk = int(self._param("chunk"))
        self._perform(self.session.update(time.monotonic(), event).actions)

    def _perform(self, actions: tuple[Action, ...]) -> None:
        for action in actions:
            match action:
                case Announce():
                    self._announce(action.n_samples)
                case SendReference():
                    zeros = np.zeros_like(action.positions)
                    self._pub_ref.publish(encode_reference_cdr(
                        ReferenceChunk(action.first, tuple(self.axes), action.positions, zeros,
                                       zeros), self.ts))
                case PublishModel():
                    self._pub_models[action.axis].publish(
                        String(data=model_message(action.axis, action.model, time=_now())))
                case StartIdentification():
                    self._worker = threading.Thread(target=self._compute,
                                                    args=(list(action.jobs),), daemon=True)
                    self._worker.start()
                case RequestPush():
                    self._pushes[action.axis] = (time.monotonic(), action.model, None)
                case WriteResults():
                    self._write_results()
                case Log():
                    self._log(action)
                case Exit():
                    self._exit(action.fault)

    def _log(self, action: Log) -> None:
        """Log a session line (one call site per severity: rclpy requires it)."""
        if action.level == "error":
            self.get_logger().error(action.text)
        else:
            self.get_logger().info(action.text)

    def _announce(self, n_samples: int) -> None:
        """Publish /cnc/program with the run's end ``n_samples`` (run samples)."""
        self._pub_program.publish(String(data=json.dumps({
            "program": None, "kind": "identification", "ts": self.ts, "axes": self.axes,
            "identify": self.identified, "n_samples": n_samples})))

    # ----------------------------------------------------------------- inputs
    def _on_joint_states(self, data: bytes) -> None:
        try:
            msg = decode_joint_state(data)
            k = self.grid.sample(msg.sec, msg.nanosec)
            columns = [msg.name.index(a) for a in self.axes]
        except ValueError as error:
            self._fault_once(f"identification: fault: joint_states without the axes "
                             f"{self.axes} or malformed: {error}")
            return
        self._feed(JointStates(k, tuple(float(msg.position[c]) for c in columns)))

    def _command_handler(self, column: int) -> Callable[[bytes], None]:
        return lambda data: self._on_command(column, data)

    def _on_command(self, column: int, data: bytes) -> None:
        if self.session.reference is None or self.finished.done():
            return
        try:
            msg = decode_joint_state(data)
            k = self.grid.sample(msg.sec, msg.nanosec)
            command, measured = float(msg.effort[0]), float(msg.position[0])
        except (ValueError, IndexError) as error:
            self.get_logger().error(f"identification: ignoring malformed command: {error}")
            return
        self._feed(Command(column, k, command, measured))

    # ----------------------------------------------------------------- identification
    def _compute(self, jobs: list[Job]) -> None:
        """Worker thread: the core's identification, results into the queue."""
        try:
            for item in identify_jobs(jobs, ts=self.ts, kp=self.settings.kp,
                                      estimation=self.estimation, uncertainty=True):
                self._results.put(item)
        except Exception as error:  # a bug must still end the run cleanly
            for job in jobs:
                self._results.put((job.axis, None, f"internal error: {error!r}"))

    def _on_timer(self) -> None:
        self._check_peer()
        self._feed(Tick(plant_gone=self._sub_states.get_publisher_count() == 0))
        while True:
            try:
                axis, summary, error = self._results.get_nowait()
            except queue.Empty:
                break
            self._feed(Identified(axis, summary, error))
        self._poll_pushes()

    def _poll_pushes(self) -> None:
        for axis, (since, model, future) in list(self._pushes.items()):
            target, client = self._push_clients[axis]
            if future is None:
                if client.services_are_ready():
                    values = next(iter(axis_params({axis: model}).values()))["ros__parameters"]
                    request = client.set_parameters_atomically(
                        [Parameter(name, value=value) for name, value in values.items()])
                    self._pushes[axis] = (since, model, request)
                elif time.monotonic() - since > float(self._param("push_timeout")):
                    self._push_done(axis, target, False,
                                    f"no parameter service after {self._param('push_timeout')} s")
                continue
            if future.done():
                result = future.result()
                if result is None:
                    self._push_done(axis, target, False, "the service call failed")
                else:
                    self._push_done(axis, target, bool(result.result.successful),
                                    str(result.result.reason))

    def _push_done(self, axis: str, target: str, accepted: bool, reason: str) -> None:
        del self._pushes[axis]
        self._feed(PushAnswered(axis, target, accepted, reason))

    # ----------------------------------------------------------------- end
    def _write_results(self) -> None:
        if not self.output_dir:
            return
        folder = Path(self.output_dir)
        folder.mkdir(parents=True, exist_ok=True)
        models = self.session.models()
        if models:
            (folder / _PARAMS_FILE).write_text(
                "# Identified axis models (cnc identify); load with --params-file.\n"
                + yaml.safe_dump(axis_params(models), sort_keys=False))
        np.savez(folder / _RECORDS_FILE, **self.session.record_arrays())  # type: ignore[arg-type]
        (folder / _RESULTS_FILE).write_text(
            json.dumps(self.session.document(time=_now()), indent=1))

    def _exit(self, fault: str | None) -> None:
        """The plant left (or did not in time): flush the publishers and finish."""
        if self.finished.done():
            return
        self._pub_ref.wait_for_all_acked(ACK_TIMEOUT)
        for pub in self._pub_models.values():
            pub.wait_for_all_acked(ACK_TIMEOUT)
        if self._param("exit_at_end"):
            self.finish(fault)

    def _fault_once(self, text: str) -> None:
        if not self.finished.done():
            self.finish(text)

    def _check_peer(self) -> None:
        last = self.session.last_sample_time
        if last is None or not self.session.watches_plant or self.finished.done():
            return
        self.fault_if_plant_silent("identification", last, float(self._param("peer_timeout")),
                                   self.session.published - 1)


def main(args: list[str] | None = None) -> None:
    """Run the identification node, as ``ros2 run cnc_identification identification`` would."""
    sys.exit(run_nodes([IdentificationNode], args=args))


if __name__ == "__main__":
    main()
