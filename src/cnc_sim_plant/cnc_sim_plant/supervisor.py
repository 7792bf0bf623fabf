"""The plant's supervisor: start-up, resends, peer timeouts, deadline misses, trips, end of run.

A pure state machine in ruckig's cycle style: the node turns messages and timers into typed
events and calls ``update(now, event)``; the returned :class:`Output` (a :class:`Result` and
its details) says what to publish, log or end. ``now`` is a monotonic time in seconds passed in
by the caller (no clock is read here), and the machine backend is driven from here (enable, hold,
advance, safe stop), so every fault path runs in a unit test with a fake clock.

Phases: CONNECTING (waiting for the peers, ``startup_timeout``, then up to ``program_wait``
for a published /cnc/program, so that a program beyond travel is refused before motion),
WAITING (sample k published, waiting for every axis's u(k); the sample is re-published every
``resend_period``; an axis silent for ``peer_timeout``, or ``startup_timeout`` before the first
answer, is a fault), RUNNING (real time only: the wall-clock timer ticks, applies the newest
command of each axis and counts deadline misses; an axis silent for ``command_timeout`` or not
keeping up for ``max_consecutive_misses`` ticks is a fault), DONE.

On a servo-clocked HAL machine each tick carries the servo thread's count of periods
(:class:`Tick`), and a sample is taken only when the thread has run since the last one, as
LinuxCNC's motion controller runs in the servo thread: a tick that finds no new period waits
(``servo_waits``; no sample, the reference does not move on while the machine stands), a count
that advanced by m > 1 means the thread applied the held command for m - 1 extra periods
(``servo_held``), and a count that stands still for ``command_timeout`` is a fault.

Safety (:mod:`cnc_sim_plant.safety`): each command is checked before it is applied and each new
sample y(k) against the soft limits and, where the reference r(k) is known, the following-error
limit; a trip stops the machine safely (0 V, drives disabled) at once, in the same update.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from cnc_common.errors import ConfigError
from cnc_common.interface import command_topic
from cnc_sim_plant.errors import PlantError
from cnc_sim_plant.lockstep import CommandGate, TickStats
from cnc_sim_plant.safety import (
    AxisLimits,
    ReferenceWindow,
    Trip,
    check_command,
    check_position,
    check_reference_travel,
    ferror_limit,
    limits_from_values,
)
from cnc_sim_plant.travel import program_travel_fault

if TYPE_CHECKING:
    from cnc_sim_plant.machine import MachineBackend

__all__ = [
    "Command",
    "Event",
    "Output",
    "Phase",
    "PlantSupervisor",
    "Program",
    "Reference",
    "Result",
    "Tick",
    "Timeouts",
    "Watchdog",
]


class Phase(Enum):
    """Where the run is (see the module docstring)."""

    CONNECTING = "connecting"
    WAITING = "waiting"
    RUNNING = "running"
    DONE = "done"


class Result(Enum):
    """What the node does after an update."""

    IDLE = "idle"  # nothing
    IGNORED = "ignored"  # log Output.message as an error (a malformed input), nothing else
    PUBLISH = "publish"  # publish sample k (a new one or a resend)
    START_CLOCK = "start_clock"  # real time: start the wall-clock timer of period Ts
    COMPLETE = "complete"  # the program ran to its end: flush, log Output.message, end cleanly
    FAULT = "fault"  # the machine is already safe: report Output.message, end with it


# ----------------------------------------------------------------------------- events
@dataclass(frozen=True)
class Watchdog:
    """The node's periodic check (every 20 ms).

    Attributes:
        missing: While CONNECTING, the peers not yet there (topic descriptions); else ignored.
        program_published: While CONNECTING, whether /cnc/program has a publisher (its latched
            message is then on the way: start-up waits ``program_wait`` for it).
    """

    missing: tuple[str, ...] = ()
    program_published: bool = False


@dataclass(frozen=True)
class Command:
    """u(k) of one axis, decoded from /cnc/<axis>/command.

    Attributes:
        axis: Axis name.
        k: Sample index of the command's stamp.
        value: The command, V.
    """

    axis: str
    k: int
    value: float


@dataclass(frozen=True)
class Tick:
    """A tick of the real-time timer.

    Attributes:
        servo: On a servo-clocked HAL machine, the servo thread's count of periods read at this
            tick (``<comp>.servo-count``, modulo 2**32); None on the wall clock alone.
    """

    servo: int | None = None


@dataclass(frozen=True)
class Program:
    """The latched /cnc/program: the run's length and, for a programmed run, its path.

    Attributes:
        n_samples: Samples of the run.
        program: The program (cnc_interpolator's program format as plain data), or None for a
            raw reference.
        axes: The run's axes, in the program's coordinate order.
    """

    n_samples: int
    program: Mapping[str, Any] | None = None
    axes: tuple[str, ...] = ()


@dataclass(frozen=True)
class Reference:
    """A chunk of /cnc/reference: samples start.., one column per name.

    Attributes:
        start: Sample index of the first row.
        names: Axis names of the columns.
        position: r, mm, shape (n, len(names)).
        velocity: v_r, mm/s, same shape.
    """

    start: int
    names: tuple[str, ...]
    position: npt.NDArray[np.float64]
    velocity: npt.NDArray[np.float64]


Event = Watchdog | Command | Tick | Program | Reference


@dataclass(frozen=True)
class Output:
    """The result of one update.

    Attributes:
        result: What to do.
        message: The fault, the completion or the ignored input (empty otherwise).
        notes: Progress lines to log at info level, in order.
        trip: The safety limit behind a FAULT, if one tripped.
    """

    result: Result
    message: str = ""
    notes: tuple[str, ...] = ()
    trip: Trip | None = None


_IDLE = Output(Result.IDLE)
SERVO_COUNT_MODULUS = 2**32  # the servo count is a HAL u32


@dataclass(frozen=True)
class Timeouts:
    """The supervisor's limits (meanings and units in :func:`cnc_sim_plant.config.plant_specs`)."""

    peer_timeout: float = 2.0
    startup_timeout: float = 30.0
    resend_period: float = 0.1
    command_timeout: float = 0.5
    max_consecutive_misses: int = 250
    exit_at_end: bool = True
    program_wait: float = 1.0

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> Timeouts:
        """Build them from parameter values keyed by parameter name."""
        return cls(
            peer_timeout=float(values["peer_timeout"]),
            startup_timeout=float(values["startup_timeout"]),
            resend_period=float(values["resend_period"]),
            command_timeout=float(values["command_timeout"]),
            max_consecutive_misses=int(values["max_consecutive_misses"]),
            exit_at_end=bool(values["exit_at_end"]),
            program_wait=float(values["program_wait"]),
        )


@dataclass
class _Clocks:
    """Monotonic times (s) the timeouts run from."""

    created: float
    waiting_since: float
    connected: float | None = None  # when every peer was first there
    last_publish: float = 0.0
    last_command: dict[str, float] = field(default_factory=dict)
    last_servo: float = 0.0  # when the servo count last advanced


# ----------------------------------------------------------------------------- the machine
class PlantSupervisor:
    """The plant's state machine over a machine backend; see the module docstring."""

    def __init__(
        self,
        machine: MachineBackend,
        *,
        mode: str,
        now: float,
        timeouts: Timeouts | None = None,
        limits: Mapping[str, AxisLimits] | None = None,
    ) -> None:
        """Supervise ``machine`` in ``mode`` (lockstep | realtime), created at ``now`` (s).

        ``limits`` per axis (default: :class:`AxisLimits` defaults for every axis).
        """
        self.machine = machine
        self.axes = tuple(machine.axis_names)
        self.mode = mode
        self.timeouts = timeouts or Timeouts()
        self.limits = dict(limits) if limits else dict.fromkeys(self.axes, AxisLimits())
        self.gate = CommandGate(self.axes)
        self.stats = TickStats()
        self.references = ReferenceWindow(self.axes)
        self.phase = Phase.CONNECTING
        self.end_sample: int | None = None
        self._clocks = _Clocks(created=now, waiting_since=now,
                               last_command=dict.fromkeys(self.axes, now))
        self._stale_in_a_row = dict.fromkeys(self.axes, 0)
        self._clock_started = False
        self._unchecked: int | None = 0  # sample whose reference had not arrived when measured
        self._servo: int | None = None  # the servo count at the last sample
        self._refused: Trip | None = None  # a reference beyond travel, seen before start-up

    @classmethod
    def limits_from_values(cls, axes: Sequence[str], values: Mapping[str, Any]
                           ) -> dict[str, AxisLimits]:
        """Return the limits of ``axes`` from the plant's parameter values."""
        return {a: limits_from_values(a, values) for a in axes}

    @property
    def k(self) -> int:
        """The machine's current sample."""
        return self.machine.k

    # ------------------------------------------------------------------------- the cycle
    def update(self, now: float, event: Event) -> Output:
        """Advance the state machine by one event at monotonic time ``now`` (s)."""
        if self.phase is Phase.DONE:
            return _IDLE
        if isinstance(event, Command):
            return self._on_command(now, event)
        if isinstance(event, Tick):
            return self._on_tick(now, event)
        if isinstance(event, Watchdog):
            return self._on_watchdog(now, event)
        if isinstance(event, Program):
            return self._on_program(event)
        return self._on_reference(event)

    def ferror_bounds(self) -> list[tuple[float, float, float]] | None:
        """Return (r, following-error limit, v_r) of every axis at the current sample, or None.

        The limit is :func:`~cnc_sim_plant.safety.ferror_limit` at v_r (mm; v_r in mm/s);
        None while the sample's reference has not arrived. A HAL machine repeats the check in
        its servo thread from these (:meth:`HalMachine.expect`).
        """
        reference = self.references.at(self.k)
        if reference is None:
            return None
        return [(r, ferror_limit(self.limits[axis], v), v)
                for axis, (r, v) in zip(self.axes, reference, strict=True)]

    def stop(self) -> None:
        """End the run from outside (the node is going away): the machine is made safe."""
        self.machine.safe_stop()
        self.phase = Phase.DONE

    # ------------------------------------------------------------------------- inputs
    def _on_program(self, event: Program) -> Output:
        self.end_sample = event.n_samples
        note = f"plant: program of {event.n_samples} samples"
        if event.program is not None:
            try:
                refused = program_travel_fault(event.program, event.axes or self.axes,
                                               self.limits)
            except (KeyError, TypeError, ValueError) as error:
                return Output(Result.IGNORED, f"plant: cannot check the program's travel: "
                              f"{error!r}", (note,))
            if refused is not None:
                when = "before motion" if self.k == 0 else f"at sample {self.k}"
                return self._fault(f"program refused {when}: {refused}")
        if self.phase is Phase.CONNECTING:
            return Output(Result.IDLE, notes=(note,))
        done = self._completion()
        return Output(done.result, done.message, (note,)) if done else \
            Output(Result.IDLE, notes=(note,))

    def _on_reference(self, event: Reference) -> Output:
        try:
            self.references.extend(event.start, event.names, event.position, event.velocity)
        except ConfigError as error:
            return Output(Result.IGNORED, f"plant: ignoring reference chunk: {error}")
        columns = [event.names.index(a) for a in self.axes]
        ahead = check_reference_travel(self.axes, self.limits, event.start,
                                       event.position[:, columns])
        if self.phase is Phase.CONNECTING:
            # Before motion: the program (which names the segment) may still be on its way.
            self._refused = self._refused or ahead
            return _IDLE
        if ahead is not None:  # refused before the axis gets there
            return self._trip(ahead)
        if self._unchecked is None:
            return _IDLE
        trip = self._check_sample(self._unchecked)  # the sample it arrived too late for
        return self._trip(trip) if trip is not None else _IDLE

    def _on_command(self, now: float, event: Command) -> Output:
        try:
            complete = self.gate.offer(event.axis, event.k, event.value)
        except KeyError as error:
            return Output(Result.IGNORED, f"plant: ignoring malformed command: {error}")
        self._clocks.last_command[event.axis] = now
        if not complete or self.phase is Phase.CONNECTING:
            return _IDLE
        if self.mode == "lockstep":
            return self._step(now, self.gate.take())
        if not self._clock_started:
            return self._start_clock(now)
        return _IDLE

    # ------------------------------------------------------------------------- start-up
    def _on_watchdog(self, now: float, event: Watchdog) -> Output:
        if self.phase is Phase.CONNECTING:
            return self._try_start(now, event)
        if self.phase is Phase.RUNNING:
            return _IDLE  # real time and running: the ticks watch the axes
        if self.mode == "realtime":
            try:
                self.machine.hold()  # sample 0 waits for the axes: keep the drives alive
            except (PlantError, ConfigError) as error:
                return self._fault(f"{error}")
        waited = now - self._clocks.waiting_since
        # Until the first sample is answered, discovery may still be settling on either side.
        name = "peer_timeout" if self.gate.k > 0 else "startup_timeout"
        limit = getattr(self.timeouts, name)
        if waited > limit:
            missing = ", ".join(
                f"axis_{a} (no message on {command_topic(a)})" for a in self.gate.missing()
            )
            return self._fault(f"no command for sample {self.gate.k} within {limit} s from "
                               f"{missing}")
        if now - self._clocks.last_publish > self.timeouts.resend_period:
            self._clocks.last_publish = now  # a resend: the wait goes on from where it was
            return Output(Result.PUBLISH)
        return _IDLE

    def _ready(self, now: float, event: Watchdog) -> bool:
        """Whether every peer is there and a published program had its chance to arrive."""
        if event.missing:
            return False
        if self._clocks.connected is None:
            self._clocks.connected = now
        # A published program is on its way: check it before any motion.
        return not (event.program_published and self.end_sample is None
                    and now - self._clocks.connected < self.timeouts.program_wait)

    def _try_start(self, now: float, event: Watchdog) -> Output:
        if self._refused is not None:
            return self._trip(self._refused)
        if not self._ready(now, event):
            limit = self.timeouts.startup_timeout
            if event.missing and now - self._clocks.created > limit:
                return self._fault(f"peers missing after {limit} s: {'; '.join(event.missing)}")
            return _IDLE
        try:
            self.machine.enable()
        except (PlantError, ConfigError) as error:
            return self._fault(f"{error}")
        self.phase = Phase.WAITING
        self._clocks.last_command = dict.fromkeys(self.axes, now)
        trip = self._check_sample(self.k)
        if trip is not None:
            return self._trip(trip)
        return self._published(now, ("plant: all axis nodes connected, starting",))

    def _start_clock(self, now: float) -> Output:
        """Real time: every axis answered sample 0, so the wall clock starts now."""
        self._clock_started = True
        self.phase = Phase.RUNNING
        self._clocks.last_command = dict.fromkeys(self.axes, now)
        self._clocks.last_servo = now
        return Output(Result.START_CLOCK,
                      notes=("plant: every axis answered sample 0, running in real time",))

    # ------------------------------------------------------------------------- sampling
    def _published(self, now: float, notes: tuple[str, ...] = ()) -> Output:
        self._clocks.last_publish = self._clocks.waiting_since = now
        return Output(Result.PUBLISH, notes=notes)

    def _step(self, now: float, commands: list[float]) -> Output:
        """Apply u(k) (checked first), move to k+1, check y(k+1); publish it or end the run."""
        for axis, u in zip(self.axes, commands, strict=True):
            trip = check_command(axis, self.limits[axis], u, self.k)
            if trip is not None:
                return self._trip(trip)
        try:
            self.machine.advance(commands)
        except PlantError as error:
            return self._fault(f"{error}")
        trip = self._check_sample(self.k)
        if trip is not None:
            return self._trip(trip)
        notes: tuple[str, ...] = ()
        if self.k == 1 and self.mode == "lockstep":
            # Discovery may finish later on the axes' side than on ours: only now is it done.
            notes = ("plant: every axis answered sample 0, running",)
        done = self._completion()
        if done is not None:
            return Output(done.result, done.message, notes)
        return self._published(now, notes)

    def _on_tick(self, now: float, event: Tick) -> Output:
        if event.servo is not None:
            periods = self._servo_periods(event.servo)
            if periods == 0:
                return self._servo_wait(now)
            self.stats.servo_held += periods - 1
            self._clocks.last_servo = now
        self.stats.tick(round(now * 1e9))
        tick = self.gate.take_latest()
        if tick.late:
            self.stats.misses += 1
        fault = self._realtime_fault(tick.stale, now)
        if fault is not None:
            return self._fault(fault)
        return self._step(now, tick.commands)

    def _servo_periods(self, count: int) -> int:
        """Return the servo periods since the last sample (1 at the first one), modulo 2**32."""
        last, self._servo = self._servo, count
        return 1 if last is None else (count - last) % SERVO_COUNT_MODULUS

    def _servo_wait(self, now: float) -> Output:
        """The servo thread has not run since the last sample: no sample; a long stall faults."""
        self.stats.servo_waits += 1
        limit = self.timeouts.command_timeout
        stalled = now - self._clocks.last_servo
        if stalled > limit:
            return self._fault(f"HAL servo thread stalled: its count (pin servo-count) has not "
                               f"advanced for {stalled:.3f} s (command_timeout {limit} s) at "
                               f"sample {self.k}; commands forced to 0 V")
        return _IDLE

    def _realtime_fault(self, stale: list[str], now: float) -> str | None:
        """The command watchdog and the deadline-miss limit of real-time mode."""
        limit = self.timeouts.command_timeout
        last = self._clocks.last_command
        silent = [a for a, t in last.items() if now - t > limit]
        if silent:
            return (f"no command from {', '.join(f'axis_{a}' for a in silent)} for "
                    f"{now - last[silent[0]]:.3f} s (command_timeout {limit} s) "
                    f"at sample {self.k}; commands forced to 0 V")
        most = self.timeouts.max_consecutive_misses
        for axis in self.axes:
            self._stale_in_a_row[axis] = self._stale_in_a_row[axis] + 1 if axis in stale else 0
            if self._stale_in_a_row[axis] >= most:
                return (f"axis_{axis} missed {self._stale_in_a_row[axis]} deadlines in a row, "
                        "answering neither the current nor the previous sample in time "
                        f"(max_consecutive_misses {most}) at sample {self.k}; "
                        "commands forced to 0 V")
        return None

    def _check_sample(self, k: int) -> Trip | None:
        """Check y(k) of every axis (travel; following error when r(k) is known)."""
        positions, _ = self.machine.measure()
        reference = self.references.at(k)
        self._unchecked = k if reference is None else None
        for i, axis in enumerate(self.axes):
            trip = check_position(axis, self.limits[axis], measured=positions[i],
                                  reference=None if reference is None else reference[i], k=k)
            if trip is not None:
                return trip
        if reference is not None:
            self.references.trim(k)
        return None

    # ------------------------------------------------------------------------- endings
    def _completion(self) -> Output | None:
        """Return the end of the run once sample k reached the program's end (None before).

        At the end no further sample is published; with ``exit_at_end`` the run completes.
        """
        if self.end_sample is None or self.k < self.end_sample:
            return None
        if not self.timeouts.exit_at_end:
            return _IDLE
        self.machine.safe_stop()
        self.phase = Phase.DONE
        return Output(Result.COMPLETE,
                      f"plant: program complete after {self.k} samples" + self.timing_text())

    def _fault(self, reason: str) -> Output:
        self.machine.safe_stop()
        self.phase = Phase.DONE
        return Output(Result.FAULT, f"plant: fault: {reason}" + self.timing_text())

    def _trip(self, trip: Trip) -> Output:
        self.machine.safe_stop()
        self.phase = Phase.DONE
        return Output(Result.FAULT, f"plant: trip: {trip.describe()}; commands forced to 0 V, "
                      "drives disabled" + self.timing_text(), trip=trip)

    def timing_text(self) -> str:
        """Return the real-time loop statistics as a message suffix (empty in lockstep)."""
        if self.mode != "realtime":
            return ""
        s = self.stats.summary()
        return (
            f"; period mean {s.period_mean_us:.1f} us, jitter {s.jitter_us:.1f} us, "
            f"p99 {s.period_p99_us:.1f} us, max {s.period_max_us:.1f} us, "
            f"deadline misses {s.deadline_misses}"
            + (f", servo waits {s.servo_waits}, servo periods held {s.servo_held}"
               if self._servo is not None else "")
        )

