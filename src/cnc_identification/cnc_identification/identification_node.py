"""The identification node: runs the closed-loop PRBS experiment on the graph (thin wrapper).

During an experiment this node *is* the reference source (it replaces the interpolator): it
publishes the run description on /cnc/program (latched: ``n_samples``, ``ts``, ``axes``,
``"program": null``; the plant and the axis nodes only read ``n_samples``) and the reference
on /cnc/reference, staying ``lookahead`` samples ahead of /cnc/joint_states. It records u(k)
from /cnc/<axis>/command and y(k) from /cnc/joint_states (both raw CDR) and, per identified
axis, publishes the model on the latched /cnc/<axis>/model (std_msgs/String, JSON of
:func:`cnc_identification.report.model_message`). The schedule, the safety checks and all
the math are in the ROS-free core (:mod:`.plan`, :mod:`.experiment`, :mod:`.identify`).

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

import dataclasses
import datetime
import json
import queue
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.task import Future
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
from cnc_common.ros_codecs import ReferenceChunk, encode_reference
from cnc_common.ros_interface import (
    ACK_TIMEOUT,
    LATCHED_QOS,
    REFERENCE_QOS,
    STREAM_QOS,
    GraphNode,
    parameter_values,
    run_nodes,
)
from cnc_identification.config import SPECS, EstimationSettings, settings_from_values
from cnc_identification.errors import IdentificationError
from cnc_identification.experiment import SafetyViolation
from cnc_identification.identify import identify_axis
from cnc_identification.model import RSTController
from cnc_identification.plan import AxisRecord, ExperimentPlan, Reference
from cnc_identification.report import axis_params, model_message, summarize

__all__ = ["MODEL_TOPIC", "SPECS", "IdentificationNode", "main", "model_topic"]

MODEL_TOPIC = "/cnc/{axis}/model"
#: While identifying, the announced end stays at least this many samples beyond the reference
#: sent (so /cnc/program always arrives before the plant could reach the old end).
ANNOUNCE_MARGIN = 1000
_MAX_CHUNK = 1000  # samples per reference message when catching up
#: Samples beyond the reference sent at which the run ends once the models are out.
ENDING_MARGIN = 200
PLANT_EXIT_WAIT = 1.5  # s the node waits at the end for the plant to leave (its ack wait is 1 s)
_RESULTS_FILE = "identification.json"
_PARAMS_FILE = "identified_params.yaml"
_RECORDS_FILE = "records.npz"


def model_topic(axis: str) -> str:
    """Return the latched model topic of ``axis``."""
    return MODEL_TOPIC.format(axis=axis)


@dataclass(frozen=True)
class Job:
    """One record to identify: u [V], y [mm], r [mm] of an axis's PRBS window."""

    axis: str
    u: np.ndarray
    y: np.ndarray
    r: np.ndarray


def identify_jobs(jobs: list[Job], *, ts: float, kp: float,
                  estimation: EstimationSettings) -> Iterator[tuple[str, dict[str, Any] | None,
                                                                    str | None]]:
    """Identify each record; yield (axis, summary, None) or (axis, None, error message)."""
    controller = RSTController.proportional(kp)
    for job in jobs:
        try:
            result = identify_axis(job.u, job.y, ts=ts, controller=controller, reference=job.r,
                                   orders=estimation.orders, delays=estimation.delays,
                                   methods=estimation.methods, passes=estimation.passes)
        except IdentificationError as error:
            yield job.axis, None, str(error)
            continue
        yield job.axis, summarize(result), None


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
        self.lookahead = int(values["lookahead"])
        self.hold_lookahead = max(int(values["hold_lookahead"]), self.lookahead)
        self.output_dir = str(values["output_dir"])
        self.identified = [w.axis for w in self.plan.windows]
        self.records = {w.axis: AxisRecord(w) for w in self.plan.windows}
        self.status: dict[str, dict[str, Any]] = {
            a: {"status": "pending", "error": None, "summary": None, "push": None,
                "return_error_mm": None} for a in self.identified}
        self.phase = "waiting"  # waiting -> running -> computing -> ending -> ended
        self.base = 0  # sample of y(0): plan sample i is run sample base + i
        self.reference: Reference | None = None
        self.published = 0  # next run sample to send
        self.end = 0  # announced n_samples
        self.abort: dict[str, Any] | None = None
        self._results: queue.SimpleQueue[tuple[str, dict[str, Any] | None, str | None]] = (
            queue.SimpleQueue())
        self._worker: threading.Thread | None = None
        self._pending_results = 0
        self._pushes: dict[str, tuple[float, Future | None]] = {}
        self._last_sample_time: float | None = None
        self._latest = 0  # newest joint_states sample
        self._last_command = [-1] * len(self.axes)  # newest command sample per axis
        self._ended_at: float | None = None
        self._min_end = self.plan.planned_samples  # the run never ends before this sample
        self._paced_from = (0, 0.0)  # (sample, monotonic time) the real-time hold starts at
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
        self._announce(self.plan.planned_samples)
        s = self.settings
        self.get_logger().info(
            f"identification: {_axes_text(self.identified)}, PRBS "
            f"n={s.bits} p={s.divider} +-{s.amplitude:g} mm x {s.length} samples, Kp={s.kp:g} "
            f"V/mm, {self.plan.planned_samples} samples planned")

    def _param(self, name: str) -> Any:
        return self.get_parameter(name).value

    # ----------------------------------------------------------------- the run description
    def _announce(self, n_samples: int) -> None:
        """Publish /cnc/program with the run's end ``n_samples`` (run samples)."""
        self.end = n_samples
        self._pub_program.publish(String(data=json.dumps({
            "program": None, "kind": "identification", "ts": self.ts, "axes": self.axes,
            "identify": self.identified, "n_samples": n_samples})))

    # ----------------------------------------------------------------- reference stream
    def _publish_until(self, horizon: int) -> None:
        if self.reference is None:
            return
        if self.phase == "computing" and horizon + ANNOUNCE_MARGIN > self.end:
            self._announce(horizon + 3 * ANNOUNCE_MARGIN)
        limit = self.end + self.lookahead  # past the end the hold goes on, previews stay full
        horizon = min(horizon, limit)
        chunk = int(self._param("chunk"))
        while self.published < horizon:  # whole chunks (a few large messages, never a flood)
            size = min(max(chunk, (horizon - self.published) // 4), _MAX_CHUNK)
            stop = min(self.published + size, limit)
            positions = self.reference.positions(self.published - self.base, stop - self.base)
            zeros = np.zeros_like(positions)
            self._pub_ref.publish(encode_reference(
                ReferenceChunk(self.published, tuple(self.axes), positions, zeros, zeros),
                self.ts))
            self.published = stop

    def _horizon(self, k: int) -> int:
        """Last sample to send, seeing y(k): lookahead ahead, paced while computing."""
        if self.phase == "running":
            return k + self.lookahead
        if self.phase == "computing":  # hold in real time: the plant never waits long, and a
            # lockstep plant does not burn the CPU the identification needs
            paced = self._paced_from[0] + int((time.monotonic() - self._paced_from[1]) / self.ts)
            return min(k, paced) + self.hold_lookahead
        return self.end + self.lookahead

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
        self._last_sample_time = time.monotonic()
        self._latest = max(self._latest, k)
        if self.phase == "waiting":
            self._start(k, [msg.position[c] for c in columns])
        i = k - self.base
        if self.phase == "running" and i >= self.plan.experiment_end:
            self._give_up_incomplete()
        for axis, record in self.records.items():
            column = self.axes.index(axis)
            y = float(msg.position[columns[column]])
            record.offer_position(i, y)
            if i == record.window.end - 1 and self.reference is not None:
                self.status[axis]["return_error_mm"] = y - float(self.reference.start[column])
        self._publish_until(self._horizon(k))

    def _start(self, k: int, start: list[float]) -> None:
        self.base = k
        self.published = k
        self.reference = Reference(self.plan, start)
        if self.base:
            self._announce(self.base + self.plan.planned_samples)
        self._min_end = self.end  # the planned run is always completed
        self.phase = "running"
        self.get_logger().info(
            f"identification: start at sample {k}, positions "
            + ", ".join(f"{a}={p:.6f} mm" for a, p in zip(self.axes, start, strict=True)))

    def _command_handler(self, column: int) -> Callable[[bytes], None]:
        return lambda data: self._on_command(column, data)

    def _on_command(self, column: int, data: bytes) -> None:
        if self.reference is None or self.finished.done():
            return
        try:
            msg = decode_joint_state(data)
            k = self.grid.sample(msg.sec, msg.nanosec)
            command, measured = float(msg.effort[0]), float(msg.position[0])
        except (ValueError, IndexError) as error:
            self.get_logger().error(f"identification: ignoring malformed command: {error}")
            return
        i = k - self.base
        if self.abort is None and i >= 0:
            found = self.reference.check(i, column, position=measured, command=command)
            if found is not None:
                self._abort(self.axes[column], found, k)
        axis = self.axes[column]
        record = self.records.get(axis)
        if record is not None:
            record.offer_command(i, command)
        self._last_command[column] = max(self._last_command[column], k)
        if self.phase == "running" and all(r.complete for r in self.records.values()):
            self._start_computing()
        elif self.phase == "ending" and min(self._last_command) >= self.end - 1:
            self._end()  # every axis answered the last sample: the plant is done

    def _give_up_incomplete(self) -> None:
        """Past every window with a record still incomplete: samples were lost."""
        for axis, record in self.records.items():
            if not record.complete:
                self.status[axis] |= {"status": "failed", "error": (
                    f"axis {axis}: {record.missing} samples of u or y never arrived")}
        self._start_computing()

    # ----------------------------------------------------------------- abort
    def _abort(self, axis: str, violation: SafetyViolation, k: int) -> None:
        """Hold the reference from the first unsent sample, shorten the run, report."""
        assert self.reference is not None
        hold_from = self.published
        self.reference.hold(hold_from - self.base)
        violation = dataclasses.replace(violation, sample=k)  # the run's sample number
        started = {a for a, r in self.records.items() if self.base + r.window.settle <= k}
        skipped = [a for a, r in self.records.items() if not r.complete and a not in started]
        message = f"axis {axis}: {violation.message}; reference held from sample {hold_from}"
        if skipped:
            message += f"; not run: axis {', '.join(skipped)}"
        self.abort = {"axis": axis, "reason": str(violation.reason), "quantity":
                      violation.quantity, "value": violation.value, "limit": violation.limit,
                      "sample": k, "hold_from": hold_from, "message": message}
        self.get_logger().error(f"identification: {message}")
        self._min_end = hold_from + self.settings.return_samples
        if self._min_end < self.end:
            self._announce(self._min_end)
        for name, record in self.records.items():
            if record.complete:
                continue
            if name in skipped:
                self.status[name]["status"] = "skipped"
            else:
                self.status[name] |= {"status": "aborted", "error": message}
        if self.phase == "running":
            self._start_computing()

    # ----------------------------------------------------------------- identification
    def _start_computing(self) -> None:
        assert self.reference is not None
        jobs = []
        for axis, record in self.records.items():
            if not record.complete:
                continue
            column = self.axes.index(axis)
            r = self.reference.start[column] + self.plan.reference_of(axis)
            jobs.append(Job(axis, record.u.copy(), record.y.copy(), r))
            self.status[axis]["status"] = "computing"
        self.phase = "computing"
        self._paced_from = (self._latest, time.monotonic())
        self._pending_results = len(jobs)
        if not jobs:  # nothing to identify (aborted): end the run as planned
            self._finish_computing()
        else:
            self.get_logger().info(
                f"identification: records complete, identifying {', '.join(j.axis for j in jobs)}"
                " (axes held)")
            self._worker = threading.Thread(target=self._compute, args=(jobs,), daemon=True)
            self._worker.start()

    def _compute(self, jobs: list[Job]) -> None:
        """Worker thread: the core's identification, results into the queue."""
        try:
            for item in identify_jobs(jobs, ts=self.ts, kp=self.settings.kp,
                                      estimation=self.estimation):
                self._results.put(item)
        except Exception as error:  # a bug must still end the run cleanly
            for job in jobs:
                self._results.put((job.axis, None, f"internal error: {error!r}"))

    def _on_timer(self) -> None:
        self._check_peer()
        self._maybe_exit()
        if self.phase == "computing":
            self._publish_until(self._horizon(self._latest))
        while True:
            try:
                axis, summary, error = self._results.get_nowait()
            except queue.Empty:
                break
            if self.status[axis]["status"] != "computing":
                continue  # second report of an internal error
            self._pending_results -= 1
            self._on_result(axis, summary, error)
        self._poll_pushes()
        if self.phase == "computing" and self._pending_results <= 0 and not self._pushes:
            self._finish_computing()

    def _on_result(self, axis: str, summary: dict[str, Any] | None, error: str | None) -> None:
        if summary is None:  # reported once, as the node's fault at the end
            self.status[axis] |= {"status": "failed", "error": f"axis {axis}: {error}"}
            return
        model = summary["model"]
        self.status[axis] |= {"status": "identified", "summary": summary}
        self._pub_models[axis].publish(String(data=model_message(axis, model, time=_now())))
        self.get_logger().info(
            f"identification: axis {axis}: {model['method']} d={model['delay']} "
            f"R(0)={model['r0']:.4g} max|RN|={model['rn_max']:.4f} A={model['a']} "
            f"B={model['b']}")
        if axis in self._push_clients:
            self._pushes[axis] = (time.monotonic(), None)

    def _poll_pushes(self) -> None:
        for axis, (since, future) in list(self._pushes.items()):
            target, client = self._push_clients[axis]
            if future is None:
                if client.services_are_ready():
                    model = self.status[axis]["summary"]["model"]
                    params = axis_params({axis: model})
                    values = next(iter(params.values()))["ros__parameters"]
                    request = client.set_parameters_atomically(
                        [Parameter(name, value=value) for name, value in values.items()])
                    self._pushes[axis] = (since, request)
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
        self.status[axis]["push"] = {"node": target, "accepted": accepted, "reason": reason}
        if accepted:
            self.get_logger().info(f"identification: axis {axis}: model pushed into {target}")
        else:
            self.status[axis]["error"] = (f"axis {axis}: pushing the model into {target} "
                                          f"failed: {reason}")
            self.get_logger().error(f"identification: {self.status[axis]['error']}")

    def _finish_computing(self) -> None:
        """Models out: end the run soon (the hold extension is no longer needed)."""
        self.phase = "ending"
        soon = max(self.published + ENDING_MARGIN, self._min_end)
        if soon < self.end:
            self._announce(soon)
        self._write_results()
        self._publish_until(self._horizon(0))

    # ----------------------------------------------------------------- end
    def _fault(self) -> str | None:
        problems = [s["error"] for s in self.status.values() if s["error"]]
        if self.abort is not None and self.abort["message"] not in problems:
            problems.insert(0, self.abort["message"])
        return "identification: " + "; ".join(problems) if problems else None

    def _results_document(self) -> dict[str, Any]:
        assert self.reference is not None
        return {
            "time": _now(), "ok": self._fault() is None, "fault": self._fault(),
            "plan": self.plan.describe(), "base_sample": self.base, "end_sample": self.end,
            "start_positions": dict(zip(self.axes, self.reference.start.tolist(), strict=True)),
            "abort": self.abort,
            "axes": {a: dict(s) for a, s in self.status.items()},
        }

    def _write_results(self) -> None:
        if not self.output_dir:
            return
        folder = Path(self.output_dir)
        folder.mkdir(parents=True, exist_ok=True)
        models = {a: s["summary"]["model"] for a, s in self.status.items()
                  if s["status"] == "identified"}
        if models:
            (folder / _PARAMS_FILE).write_text(
                "# Identified axis models (cnc identify); load with --params-file.\n"
                + yaml.safe_dump(axis_params(models), sort_keys=False))
        arrays: dict[str, np.ndarray] = {}
        for axis, record in self.records.items():
            column = self.axes.index(axis)
            assert self.reference is not None
            arrays |= {f"{axis}_u": record.u, f"{axis}_y": record.y,
                       f"{axis}_r": self.reference.start[column]
                       + self.plan.reference_of(axis),
                       f"{axis}_k": self.base + np.arange(record.window.start,
                                                          record.window.stop)}
        np.savez(folder / _RECORDS_FILE, **arrays)  # type: ignore[arg-type]
        (folder / _RESULTS_FILE).write_text(json.dumps(self._results_document(), indent=1))

    def _end(self) -> None:
        """Every axis answered the last sample: wait for the plant to finish, then exit."""
        if self._ended_at is None:
            self._ended_at = time.monotonic()
            self.phase = "ended"

    def _maybe_exit(self) -> None:
        """Exit once the plant left (it waits for our ack of its last sample), or after a while."""
        if self._ended_at is None or self.finished.done():
            return
        plant_gone = self._sub_states.get_publisher_count() == 0
        if not plant_gone and time.monotonic() - self._ended_at < PLANT_EXIT_WAIT:
            return
        self._pub_ref.wait_for_all_acked(ACK_TIMEOUT)
        for pub in self._pub_models.values():
            pub.wait_for_all_acked(ACK_TIMEOUT)
        fault = self._fault()
        if fault is None:
            self.get_logger().info(f"identification: done after {self.end} samples")
        if self._param("exit_at_end"):
            self.finish(fault)
        else:
            self._ended_at = None  # keep serving the latched models

    def _fault_once(self, text: str) -> None:
        if not self.finished.done():
            self.finish(text)

    def _check_peer(self) -> None:
        last = self._last_sample_time
        if last is None or self.phase not in ("running", "ending") or self.finished.done():
            return
        self.fault_if_plant_silent("identification", last, float(self._param("peer_timeout")),
                                   self.published - 1)


def main(args: list[str] | None = None) -> None:
    """Run the identification node, as ``ros2 run cnc_identification identification`` would."""
    sys.exit(run_nodes([IdentificationNode], args=args))


if __name__ == "__main__":
    main()
