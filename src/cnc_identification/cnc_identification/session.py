r"""The identification session as a pure state machine (no ROS): what the node decides.

:class:`IdentificationSession` is everything :mod:`.identification_node` used to decide by
itself, with the middleware taken out. In the cycle style of ruckig, the node feeds it one
typed event at a time with the current monotonic time,

.. code-block:: python

    step = session.update(now, JointStates(k, positions))
    for action in step.actions:  # Announce, SendReference, PublishModel, ...
        ...                      # the node does the I/O
    if step.result is Result.FINISHED: ...

and performs the actions it returns, in order. The session never reads a clock, a
parameter or a topic, so a test drives it with a fake clock and hand-made samples.

**Phases** (:class:`Phase`): ``waiting`` for y(0) -> ``running`` the experiments (the
reference ``lookahead`` samples ahead of the newest joint_states sample) -> ``computing``
(records complete; every axis held at its start, the reference sent in real time
``hold_lookahead`` ahead, the announced end pushed forward by :data:`ANNOUNCE_MARGIN`
while the identification runs) -> ``ending`` (models out; the run ends
:data:`ENDING_MARGIN` samples later) -> ``ended`` (every axis answered the last sample;
the node exits once the plant has left, or after :data:`PLANT_EXIT_WAIT`).

**Noise.** The standstill before each axis's PRBS (``settle`` samples, the axis held at its
start) is recorded; its standard deviation is the noise measured before the experiment
(``standstill_noise_mm`` of the axis, and a log line), against which ``cnc identify``
re-judges a planned experiment (the bound scales with σ).

**Faults.** A command sample outside the limits holds the reference from the first unsent
sample (:class:`AbortRecord`), shortens the run, marks the axes not yet run as skipped and
the running one as aborted. A record still incomplete past the last window marks its axis
failed (samples lost), as does an identification error or a refused push. The node's fault
at the end (:meth:`IdentificationSession.fault`) joins them all.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import IdentificationError
from .identify import identify_axis
from .model import RSTController
from .plan import AxisRecord, ExperimentPlan, Reference
from .polynomials import FloatArray
from .report import summarize

if TYPE_CHECKING:
    from .config import EstimationSettings
    from .experiment import SafetyViolation

__all__ = [
    "ANNOUNCE_MARGIN",
    "ENDING_MARGIN",
    "PLANT_EXIT_WAIT",
    "AbortRecord",
    "Action",
    "Announce",
    "AxisOutcome",
    "AxisStatus",
    "Command",
    "Event",
    "Exit",
    "IdentificationSession",
    "Identified",
    "Job",
    "JointStates",
    "Log",
    "Phase",
    "PublishModel",
    "PushAnswered",
    "PushOutcome",
    "RequestPush",
    "Result",
    "SendReference",
    "SessionConfig",
    "StartIdentification",
    "Step",
    "Tick",
    "WriteResults",
    "identify_jobs",
]

#: While identifying, the announced end stays at least this many samples beyond the reference
#: sent (so /cnc/program always arrives before the plant could reach the old end).
ANNOUNCE_MARGIN = 1000
_MAX_CHUNK = 1000  # samples per reference message when catching up
#: Samples beyond the reference sent at which the run ends once the models are out.
ENDING_MARGIN = 200
PLANT_EXIT_WAIT = 1.5  # s the node waits at the end for the plant to leave (its ack wait is 1 s)


@dataclass(frozen=True)
class Job:
    """One record to identify: u [V], y [mm], r [mm] of an axis's PRBS window."""

    axis: str
    u: np.ndarray
    y: np.ndarray
    r: np.ndarray


def identify_jobs(jobs: list[Job], *, ts: float, kp: float, estimation: EstimationSettings,
                  uncertainty: bool = False
                  ) -> Iterator[tuple[str, dict[str, Any] | None, str | None]]:
    """Identify each record; yield (axis, summary, None) or (axis, None, error message).

    ``uncertainty`` adds the covariance to each summary; ``estimation.refine`` finishes
    each model with the output-error refinement (:attr:`.identify.EstimationOptions.refine`).
    """
    controller = RSTController.proportional(kp)
    for job in jobs:
        try:
            result = identify_axis(job.u, job.y, ts=ts, controller=controller, reference=job.r,
                                   orders=estimation.orders, delays=estimation.delays,
                                   methods=estimation.methods, passes=estimation.passes,
                                   refine=estimation.refine)
        except IdentificationError as error:
            yield job.axis, None, str(error)
            continue
        yield job.axis, summarize(result, uncertainty=uncertainty), None


class Phase(StrEnum):
    """Phase of the session (see the module docstring)."""

    WAITING = "waiting"
    RUNNING = "running"
    COMPUTING = "computing"
    ENDING = "ending"
    ENDED = "ended"


class AxisOutcome(StrEnum):
    """State of one identified axis."""

    PENDING = "pending"
    COMPUTING = "computing"
    IDENTIFIED = "identified"
    FAILED = "failed"
    ABORTED = "aborted"
    SKIPPED = "skipped"


class Result(StrEnum):
    """What :meth:`IdentificationSession.update` returns besides its actions."""

    WORKING = "working"
    FINISHED = "finished"  # the run is over: the node may exit (see :class:`Exit`)


@dataclass(frozen=True)
class PushOutcome:
    """Answer of an axis node to the model push."""

    node: str
    accepted: bool
    reason: str

    def to_dict(self) -> dict[str, Any]:
        """The results file's view."""
        return {"node": self.node, "accepted": self.accepted, "reason": self.reason}


@dataclass
class AxisStatus:
    """Status of one identified axis (the results file's ``axes.<axis>``).

    Attributes:
        status: Where the axis is.
        error: Its problem, for the node's fault (None: none).
        summary: :func:`.report.summarize` of its identification.
        push: The push's answer (None: not pushed).
        return_error_mm: y - y(0) at the end of its return phase [mm].
        standstill_noise_mm: Standard deviation of y over the standstill before its PRBS
            [mm] (the noise measured before the experiment; None: not measured).
    """

    status: AxisOutcome = AxisOutcome.PENDING
    error: str | None = None
    summary: dict[str, Any] | None = None
    push: PushOutcome | None = None
    return_error_mm: float | None = None
    standstill_noise_mm: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """The results file's view (the key order of the file)."""
        return {"status": str(self.status), "error": self.error, "summary": self.summary,
                "push": None if self.push is None else self.push.to_dict(),
                "return_error_mm": self.return_error_mm,
                "standstill_noise_mm": self.standstill_noise_mm}


@dataclass(frozen=True)
class AbortRecord:
    """A safety abort: which limit, where, and from which sample the reference is held.

    Attributes:
        axis: Axis whose sample violated the limit.
        reason: :class:`.experiment.AbortReason` value.
        quantity: The quantity, as the message names it.
        value: Its value.
        limit: The limit.
        sample: Run sample of the violation.
        hold_from: First run sample of the held reference.
        message: The full message (also the node's fault).
    """

    axis: str
    reason: str
    quantity: str
    value: float
    limit: float
    sample: int
    hold_from: int
    message: str

    def to_dict(self) -> dict[str, Any]:
        """The results file's ``abort``."""
        return dataclasses.asdict(self)


# ----------------------------------------------------------------------------- events
@dataclass(frozen=True)
class JointStates:
    """A /cnc/joint_states sample: run sample k, positions in the session's axis order [mm]."""

    k: int
    positions: tuple[float, ...]


@dataclass(frozen=True)
class Command:
    """A /cnc/<axis>/command sample of the axis in ``column``: u(k) [V], y(k) [mm]."""

    column: int
    k: int
    command: float
    measured: float


@dataclass(frozen=True)
class Tick:
    """The node's timer; ``plant_gone``: nobody publishes joint_states any more."""

    plant_gone: bool = False


@dataclass(frozen=True)
class Identified:
    """The worker's result of one axis: the summary, or the error message."""

    axis: str
    summary: dict[str, Any] | None
    error: str | None


@dataclass(frozen=True)
class PushAnswered:
    """The push of one axis's model ended (accepted, refused, or no service)."""

    axis: str
    node: str
    accepted: bool
    reason: str


Event = JointStates | Command | Tick | Identified | PushAnswered


# ----------------------------------------------------------------------------- actions
@dataclass(frozen=True)
class Announce:
    """Publish the run description with its end ``n_samples`` (run samples)."""

    n_samples: int


@dataclass(frozen=True, eq=False)
class SendReference:
    """Publish the reference of run samples [first, first + len(positions)) [mm]."""

    first: int
    positions: FloatArray


@dataclass(frozen=True)
class PublishModel:
    """Publish an identified model (latched)."""

    axis: str
    model: dict[str, Any]


@dataclass(frozen=True)
class StartIdentification:
    """Identify these records in the background; answer with :class:`Identified` events."""

    jobs: tuple[Job, ...]


@dataclass(frozen=True)
class RequestPush:
    """Push ``model`` into the axis node; answer with :class:`PushAnswered`."""

    axis: str
    model: dict[str, Any]


@dataclass(frozen=True)
class WriteResults:
    """Write the results (models, records, document) now."""


@dataclass(frozen=True)
class Log:
    """A log line (``level`` "info" or "error")."""

    level: str
    text: str


@dataclass(frozen=True)
class Exit:
    """The run is over; ``fault`` is the node's fault (None: success)."""

    fault: str | None


Action = Announce | SendReference | PublishModel | StartIdentification | RequestPush | \
    WriteResults | Log | Exit


@dataclass(frozen=True)
class Step:
    """Return value of :meth:`IdentificationSession.update`."""

    result: Result
    actions: tuple[Action, ...]


@dataclass(frozen=True)
class SessionConfig:
    """Fixed settings of a session.

    Attributes:
        axes: Machine axes, in the order of the reference and the positions.
        plan: The experiment schedule.
        lookahead: Samples of reference ahead of joint_states while running.
        hold_lookahead: Samples ahead while computing (>= lookahead).
        push: Whether identified models are pushed into the axis nodes.
        push_check: Why a summary's model must not be pushed (None: it may), e.g.
            :func:`.robustness.push_problem`; None: every model is pushed.
    """

    axes: tuple[str, ...]
    plan: ExperimentPlan
    lookahead: int
    hold_lookahead: int
    push: bool = False
    push_check: Callable[[str, dict[str, Any]], str | None] | None = None


@dataclass
class _Clock:
    """Times and samples the session keeps (monotonic seconds, run samples)."""

    last_sample_time: float | None = None
    latest: int = 0  # newest joint_states sample
    paced_from: tuple[int, float] = (0, 0.0)  # (sample, time) the real-time hold starts at
    ended_at: float | None = None
    exited: bool = False


class IdentificationSession:
    """The decisions of the identification run; see the module docstring."""

    def __init__(self, config: SessionConfig, *, chunk: int = 50) -> None:
        """Start waiting for y(0) with the run's planned end announced (first action)."""
        self.config = config
        self.axes = list(config.axes)
        self.plan = config.plan
        self.ts = self.plan.settings.ts
        self.chunk = int(chunk)  # samples per reference message (may change at run time)
        self.identified = [w.axis for w in self.plan.windows]
        self.records = {w.axis: AxisRecord(w) for w in self.plan.windows}
        self.status = {a: AxisStatus() for a in self.identified}
        self.phase = Phase.WAITING
        self.base = 0  # sample of y(0): plan sample i is run sample base + i
        self.reference: Reference | None = None
        self.published = 0  # next run sample to send
        self.end = 0  # announced n_samples
        self.abort: AbortRecord | None = None
        self.clock = _Clock()
        self._pending_results = 0
        self._pushes: set[str] = set()
        self._last_command = [-1] * len(self.axes)
        self._min_end = self.plan.planned_samples  # the run never ends before this sample
        self._out: list[Action] = []
        self._announce(self.plan.planned_samples)

    # ------------------------------------------------------------------ the cycle
    def initial_actions(self) -> tuple[Action, ...]:
        """Actions of the construction (the first announcement)."""
        out, self._out = tuple(self._out), []
        return out

    def update(self, now: float, event: Event) -> Step:
        """Handle one event at monotonic time ``now`` [s]; return the actions to perform."""
        self._out = []
        match event:
            case JointStates():
                self._on_joint_states(now, event)
            case Command():
                self._on_command(now, event)
            case Tick():
                self._on_tick(now, event)
            case Identified():
                self._on_result(event)
            case PushAnswered():
                self._on_push(event)
        self._maybe_finish_computing()
        out, self._out = tuple(self._out), []
        finished = any(isinstance(a, Exit) for a in out)
        return Step(Result.FINISHED if finished else Result.WORKING, out)

    @property
    def last_sample_time(self) -> float | None:
        """Monotonic time of the newest joint_states sample (None before the first)."""
        return self.clock.last_sample_time

    @property
    def watches_plant(self) -> bool:
        """Whether a silent plant is a fault now (running or ending)."""
        return self.phase in {Phase.RUNNING, Phase.ENDING}

    # ------------------------------------------------------------------ reference
    def _announce(self, n_samples: int) -> None:
        self.end = n_samples
        self._out.append(Announce(n_samples))

    def _log(self, text: str, level: str = "info") -> None:
        self._out.append(Log(level, f"identification: {text}"))

    def _publish_until(self, horizon: int) -> None:
        if self.reference is None:
            return
        if self.phase is Phase.COMPUTING and horizon + ANNOUNCE_MARGIN > self.end:
            self._announce(horizon + 3 * ANNOUNCE_MARGIN)
        limit = self.end + self.config.lookahead  # past the end the hold goes on
        horizon = min(horizon, limit)
        while self.published < horizon:  # whole chunks (a few large messages, never a flood)
            size = min(max(self.chunk, (horizon - self.published) // 4), _MAX_CHUNK)
            stop = min(self.published + size, limit)
            positions = self.reference.positions(self.published - self.base, stop - self.base)
            self._out.append(SendReference(self.published, positions))
            self.published = stop

    def _horizon(self, now: float, k: int) -> int:
        """Last sample to send, seeing y(k): lookahead ahead, paced while computing."""
        if self.phase is Phase.RUNNING:
            return k + self.config.lookahead
        if self.phase is Phase.COMPUTING:  # hold in real time
            since, t0 = self.clock.paced_from
            paced = since + int((now - t0) / self.ts)
            return min(k, paced) + self.config.hold_lookahead
        return self.end + self.config.lookahead

    # ------------------------------------------------------------------ inputs
    def _on_joint_states(self, now: float, event: JointStates) -> None:
        k = event.k
        self.clock.last_sample_time = now
        self.clock.latest = max(self.clock.latest, k)
        if self.phase is Phase.WAITING:
            self._start(k, list(event.positions))
        i = k - self.base
        if self.phase is Phase.RUNNING and i >= self.plan.experiment_end:
            self._give_up_incomplete(now)
        for axis, record in self.records.items():
            column = self.axes.index(axis)
            y = float(event.positions[column])
            record.offer_position(i, y)
            if i == record.window.start - 1:
                self._standstill_measured(axis, record)
            if i == record.window.end - 1 and self.reference is not None:
                self.status[axis].return_error_mm = y - float(self.reference.start[column])
        self._publish_until(self._horizon(now, k))

    def _standstill_measured(self, axis: str, record: AxisRecord) -> None:
        """The standstill before the PRBS is over: its spread is the measured noise."""
        sigma = record.standstill_std
        self.status[axis].standstill_noise_mm = sigma
        if sigma is not None:
            self._log(f"axis {axis}: noise at standstill {1e3 * sigma:.3g} um (std of y "
                      f"over {record.still.size} samples before the PRBS)")

    def _start(self, k: int, start: list[float]) -> None:
        self.base = k
        self.published = k
        self.reference = Reference(self.plan, start)
        if self.base:
            self._announce(self.base + self.plan.planned_samples)
        self._min_end = self.end  # the planned run is always completed
        self.phase = Phase.RUNNING
        self._log(f"start at sample {k}, positions "
                  + ", ".join(f"{a}={p:.6f} mm" for a, p in zip(self.axes, start, strict=True)))

    def _on_command(self, now: float, event: Command) -> None:
        if self.reference is None:
            return
        column, k = event.column, event.k
        i = k - self.base
        if self.abort is None and i >= 0:
            found = self.reference.check(i, column, position=event.measured,
                                         command=event.command)
            if found is not None:
                self._abort(now, self.axes[column], found, k)
        record = self.records.get(self.axes[column])
        if record is not None:
            record.offer_command(i, event.command)
        self._last_command[column] = max(self._last_command[column], k)
        if self.phase is Phase.RUNNING and all(r.complete for r in self.records.values()):
            self._start_computing(now)
        elif self.phase is Phase.ENDING and min(self._last_command) >= self.end - 1:
            self._end(now)  # every axis answered the last sample: the plant is done

    def _give_up_incomplete(self, now: float) -> None:
        """Past every window with a record still incomplete: samples were lost."""
        for axis, record in self.records.items():
            if not record.complete:
                self.status[axis].status = AxisOutcome.FAILED
                self.status[axis].error = (
                    f"axis {axis}: {record.missing} samples of u or y never arrived")
        self._start_computing(now)

    # ------------------------------------------------------------------ abort
    def _abort(self, now: float, axis: str, violation: SafetyViolation, k: int) -> None:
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
        self.abort = AbortRecord(axis=axis, reason=str(violation.reason),
                                 quantity=violation.quantity, value=violation.value,
                                 limit=violation.limit, sample=k, hold_from=hold_from,
                                 message=message)
        self._log(message, "error")
        self._min_end = hold_from + self.plan.settings.return_samples
        if self._min_end < self.end:
            self._announce(self._min_end)
        for name, record in self.records.items():
            if record.complete:
                continue
            if name in skipped:
                self.status[name].status = AxisOutcome.SKIPPED
            else:
                self.status[name].status = AxisOutcome.ABORTED
                self.status[name].error = message
        if self.phase is Phase.RUNNING:
            self._start_computing(now)

    # ------------------------------------------------------------------ identification
    def _start_computing(self, now: float) -> None:
        assert self.reference is not None
        jobs = []
        for axis, record in self.records.items():
            if not record.complete:
                continue
            column = self.axes.index(axis)
            r = self.reference.start[column] + self.plan.reference_of(axis)
            jobs.append(Job(axis, record.u.copy(), record.y.copy(), r))
            self.status[axis].status = AxisOutcome.COMPUTING
        self.phase = Phase.COMPUTING
        self.clock.paced_from = (self.clock.latest, now)
        self._pending_results = len(jobs)
        if not jobs:  # nothing to identify (aborted): end the run as planned
            self._finish_computing()
        else:
            self._log(f"records complete, identifying {', '.join(j.axis for j in jobs)}"
                      " (axes held)")
            self._out.append(StartIdentification(tuple(jobs)))

    def _on_tick(self, now: float, event: Tick) -> None:
        self._maybe_exit(now, plant_gone=event.plant_gone)
        if self.phase is Phase.COMPUTING:
            self._publish_until(self._horizon(now, self.clock.latest))

    def _on_result(self, event: Identified) -> None:
        axis = event.axis
        if self.status[axis].status is not AxisOutcome.COMPUTING:
            return  # second report of an internal error
        self._pending_results -= 1
        status = self.status[axis]
        if event.summary is None:  # reported once, as the node's fault at the end
            status.status = AxisOutcome.FAILED
            status.error = f"axis {axis}: {event.error}"
            return
        model = event.summary["model"]
        status.status, status.summary = AxisOutcome.IDENTIFIED, event.summary
        spread = event.summary.get("uncertainty")
        self._out.append(PublishModel(axis, model if spread is None
                                      else dict(model) | {"uncertainty": spread}))
        self._log(f"axis {axis}: {model['method']} d={model['delay']} R(0)={model['r0']:.4g} "
                  f"max|RN|={model['rn_max']:.4f} A={model['a']} B={model['b']}")
        if self.config.push:
            check = self.config.push_check
            problem = None if check is None else check(axis, event.summary)
            if problem is not None:  # refused here: never sent to the axis node
                status.push = PushOutcome("", False, problem)
                status.error = f"axis {axis}: model not pushed: {problem}"
                self._log(status.error, "error")
                return
            self._pushes.add(axis)
            self._out.append(RequestPush(axis, model))

    def _on_push(self, event: PushAnswered) -> None:
        if event.axis not in self._pushes:
            return
        self._pushes.discard(event.axis)
        status = self.status[event.axis]
        status.push = PushOutcome(event.node, event.accepted, event.reason)
        if event.accepted:
            self._log(f"axis {event.axis}: model pushed into {event.node}")
        else:
            status.error = (f"axis {event.axis}: pushing the model into {event.node} "
                            f"failed: {event.reason}")
            self._log(status.error, "error")

    def _maybe_finish_computing(self) -> None:
        if self.phase is Phase.COMPUTING and self._pending_results <= 0 and not self._pushes:
            self._finish_computing()

    def _finish_computing(self) -> None:
        """Models out: end the run soon (the hold extension is no longer needed)."""
        self.phase = Phase.ENDING
        soon = max(self.published + ENDING_MARGIN, self._min_end)
        if soon < self.end:
            self._announce(soon)
        self._out.append(WriteResults())
        self._publish_until(self.end + self.config.lookahead)

    # ------------------------------------------------------------------ end
    def _end(self, now: float) -> None:
        if self.clock.ended_at is None:
            self.clock.ended_at = now
            self.phase = Phase.ENDED

    def _maybe_exit(self, now: float, *, plant_gone: bool) -> None:
        """Exit once the plant left (it waits for our ack of its last sample), or after a while."""
        ended = self.clock.ended_at
        if ended is None or self.clock.exited:
            return
        if not plant_gone and now - ended < PLANT_EXIT_WAIT:
            return
        self.clock.exited = True
        fault = self.fault()
        if fault is None:
            self._log(f"done after {self.end} samples")
        self._out.append(Exit(fault))

    def fault(self) -> str | None:
        """Every problem of the run, joined (None: the run succeeded)."""
        problems = [s.error for s in self.status.values() if s.error]
        if self.abort is not None and self.abort.message not in problems:
            problems.insert(0, self.abort.message)
        return "identification: " + "; ".join(problems) if problems else None

    # ------------------------------------------------------------------ results
    def models(self) -> dict[str, dict[str, Any]]:
        """The identified models by axis."""
        return {a: s.summary["model"] for a, s in self.status.items()
                if s.status is AxisOutcome.IDENTIFIED and s.summary is not None}

    def document(self, *, time: str) -> dict[str, Any]:
        """The results file (``time``: ISO time stamp of the writing)."""
        assert self.reference is not None
        fault = self.fault()
        return {
            "time": time, "ok": fault is None, "fault": fault,
            "plan": self.plan.describe(), "base_sample": self.base, "end_sample": self.end,
            "start_positions": dict(zip(self.axes, self.reference.start.tolist(), strict=True)),
            "abort": None if self.abort is None else self.abort.to_dict(),
            "axes": {a: s.to_dict() for a, s in self.status.items()},
        }

    def record_arrays(self) -> dict[str, np.ndarray]:
        """u, y, r and the run sample numbers k of every identified axis's window."""
        assert self.reference is not None
        arrays: dict[str, np.ndarray] = {}
        for axis, record in self.records.items():
            column = self.axes.index(axis)
            arrays |= {f"{axis}_u": record.u, f"{axis}_y": record.y,
                       f"{axis}_r": self.reference.start[column]
                       + self.plan.reference_of(axis),
                       f"{axis}_k": self.base + np.arange(record.window.start,
                                                          record.window.stop)}
        return arrays
