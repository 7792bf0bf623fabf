"""The plant supervisor against a fake clock: every path the graph tests reach, without ROS.

Each test drives :class:`PlantSupervisor` with the events the node would turn messages and
timers into, at times chosen on a fake monotonic clock, over the simulated machine (wrapped to
inject drive faults and to count safe stops).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pytest

from cnc_sim_plant.config import PlantSettings, axis_specs, build_machine, plant_specs
from cnc_sim_plant.errors import PlantError
from cnc_sim_plant.safety import AxisLimits, ferror_limit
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
    from collections.abc import Mapping

    from cnc_sim_plant.machine import Machine

TS = 0.001
AXES = ("x", "y")


def _machine(**overrides: object) -> Machine:
    specs = [*plant_specs(), *axis_specs("x"), *axis_specs("y")]
    values = {s.name: s.default for s in specs} | overrides
    return build_machine(PlantSettings.from_values(values))


class Backend:
    """The simulated machine with injectable drive faults and a count of safe stops."""

    def __init__(self, machine: Machine) -> None:
        self.inner = machine
        self.axis_names = machine.axis_names
        self.ts = machine.ts
        self.fail_enable: str | None = None
        self.fail_hold: str | None = None
        self.fail_advance: str | None = None
        self.safe_stops = 0
        self.enabled = False

    @property
    def k(self) -> int:
        return self.inner.k

    @k.setter
    def k(self, value: int) -> None:
        self.inner.k = value

    def measure(self) -> tuple[list[float], list[float]]:
        return self.inner.measure()

    def advance(self, commands: list[float]) -> list[float]:
        if self.fail_advance:
            raise PlantError(self.fail_advance)
        return self.inner.advance(commands)

    def enable(self) -> None:
        if self.fail_enable:
            raise PlantError(self.fail_enable)
        self.enabled = True

    def hold(self) -> None:
        if self.fail_hold:
            raise PlantError(self.fail_hold)

    def safe_stop(self) -> None:
        self.safe_stops += 1
        self.inner.safe_stop()

    def outputs(self) -> list[float]:
        return self.inner.outputs()

    def close(self) -> None:
        self.safe_stop()


def _supervisor(mode: str = "lockstep", *, now: float = 0.0,
                limits: dict[str, AxisLimits] | None = None,
                **timeouts: float) -> tuple[PlantSupervisor, Backend]:
    backend = Backend(_machine(quantization=0.0))
    supervisor = PlantSupervisor(backend, mode=mode, now=now,
                                 timeouts=Timeouts(**timeouts),  # type: ignore[arg-type]
                                 limits=limits)
    return supervisor, backend


def _started(mode: str = "lockstep", **kwargs: object) -> tuple[PlantSupervisor, Backend]:
    supervisor, backend = _supervisor(mode, **kwargs)  # type: ignore[arg-type]
    out = supervisor.update(0.02, Watchdog())
    assert out.result is Result.PUBLISH
    return supervisor, backend


def _answer(supervisor: PlantSupervisor, now: float, u: tuple[float, float] = (0.1, 0.2),
            k: int | None = None) -> Output:
    k = supervisor.gate.k if k is None else k
    supervisor.update(now, Command("x", k, u[0]))
    return supervisor.update(now, Command("y", k, u[1]))


# ----------------------------------------------------------------------------- start-up
def test_missing_peers_wait_until_startup_timeout_then_fault_naming_them() -> None:
    supervisor, backend = _supervisor(startup_timeout=30.0)
    missing = ("/cnc/y/command", "/cnc/joint_states subscribers (1 of 2)")
    assert supervisor.update(29.9, Watchdog(missing)).result is Result.IDLE
    out = supervisor.update(30.01, Watchdog(missing))
    assert out.result is Result.FAULT
    assert out.message == ("plant: fault: peers missing after 30.0 s: /cnc/y/command; "
                           "/cnc/joint_states subscribers (1 of 2)")
    assert backend.safe_stops == 1
    assert not backend.enabled
    assert supervisor.update(31.0, Watchdog()).result is Result.IDLE  # done stays done


def test_peers_present_enable_the_machine_and_publish_sample_0() -> None:
    supervisor, backend = _supervisor()
    out = supervisor.update(0.02, Watchdog())
    assert out == Output(Result.PUBLISH, notes=("plant: all axis nodes connected, starting",))
    assert backend.enabled
    assert supervisor.phase is Phase.WAITING


def test_an_enable_handshake_that_fails_is_a_fault() -> None:
    supervisor, backend = _supervisor()
    backend.fail_enable = "drive of axis x not ready (pin x.enabled still false)"
    out = supervisor.update(0.02, Watchdog())
    assert out.result is Result.FAULT
    assert out.message == "plant: fault: drive of axis x not ready (pin x.enabled still false)"
    assert backend.safe_stops == 1


def test_commands_before_start_up_are_recorded_but_step_nothing() -> None:
    supervisor, backend = _supervisor()
    assert _answer(supervisor, 0.01).result is Result.IDLE
    assert backend.k == 0


def test_a_command_of_an_unknown_axis_is_ignored_with_the_reason() -> None:
    supervisor, _ = _started()
    out = supervisor.update(0.03, Command("z", 0, 1.0))
    assert out.result is Result.IGNORED
    assert "ignoring malformed command" in out.message
    assert "unknown axis 'z'" in out.message


# ----------------------------------------------------------------------------- lockstep
def test_lockstep_applies_exactly_the_commands_a_bare_machine_gets() -> None:
    supervisor, backend = _started()
    reference = _machine(quantization=0.0)  # the same machine driven directly
    rng = np.random.default_rng(3)
    for i in range(200):
        u = (float(rng.normal()), float(rng.normal()))
        out = _answer(supervisor, 0.03 + i * TS, u)
        assert out.result is Result.PUBLISH
        assert out.notes == (("plant: every axis answered sample 0, running",) if i == 0 else ())
        reference.advance(list(u))
        assert backend.measure() == reference.measure()  # bit for bit
    assert backend.k == 200


def test_a_waiting_sample_is_resent_every_resend_period_without_resetting_the_wait() -> None:
    supervisor, _ = _started(resend_period=0.1, startup_timeout=1.0)
    assert supervisor.update(0.1, Watchdog()).result is Result.IDLE  # 0.08 s since the publish
    assert supervisor.update(0.13, Watchdog()).result is Result.PUBLISH
    assert supervisor.update(0.2, Watchdog()).result is Result.IDLE
    assert supervisor.update(0.24, Watchdog()).result is Result.PUBLISH
    # The resends do not restart the wait: sample 0 unanswered since 0.02 s.
    out = supervisor.update(1.03, Watchdog())
    assert out.result is Result.FAULT
    assert out.message == ("plant: fault: no command for sample 0 within 1.0 s from axis_x "
                           "(no message on /cnc/x/command), axis_y (no message on /cnc/y/command)")


def test_a_silent_axis_after_sample_0_is_a_peer_timeout_naming_it() -> None:
    # test_graph_faults: axis_y SIGSTOPped mid-run with peer_timeout 0.5 s.
    supervisor, backend = _started(peer_timeout=0.5)
    now = 0.03
    for _ in range(10):
        now += TS
        _answer(supervisor, now)
    supervisor.update(now + 0.001, Command("x", 10, 0.0))
    assert supervisor.update(now + 0.4, Watchdog()).result in {Result.IDLE, Result.PUBLISH}
    out = supervisor.update(now + 0.51, Watchdog())
    assert out.result is Result.FAULT
    assert out.message == ("plant: fault: no command for sample 10 within 0.5 s from axis_y "
                           "(no message on /cnc/y/command)")
    assert backend.safe_stops == 1


def test_a_drive_fault_while_stepping_is_a_fault_with_the_drives_reason() -> None:
    supervisor, backend = _started()
    backend.fail_advance = "drive fault on axis x at sample 0 (pin x.fault true)"
    out = _answer(supervisor, 0.03)
    assert out.result is Result.FAULT
    assert out.message == "plant: fault: drive fault on axis x at sample 0 (pin x.fault true)"
    assert backend.safe_stops == 1


# ----------------------------------------------------------------------------- end of run
def test_the_run_completes_at_the_programs_last_sample_and_stops_safely() -> None:
    supervisor, backend = _started()
    assert supervisor.update(0.025, Program(3)).notes == ("plant: program of 3 samples",)
    results = [_answer(supervisor, 0.03 + i * TS).result for i in range(3)]
    assert results == [Result.PUBLISH, Result.PUBLISH, Result.COMPLETE]
    assert backend.safe_stops == 1
    assert supervisor.phase is Phase.DONE
    assert _answer(supervisor, 0.04).result is Result.IDLE


def test_completion_message_names_the_samples() -> None:
    supervisor, _ = _started()
    supervisor.update(0.025, Program(1))
    out = _answer(supervisor, 0.03)
    assert out.message == "plant: program complete after 1 samples"


def test_a_program_that_arrives_after_its_end_completes_at_once() -> None:
    supervisor, _ = _started()
    for i in range(4):
        _answer(supervisor, 0.03 + i * TS)
    out = supervisor.update(0.05, Program(2))
    assert out.result is Result.COMPLETE
    assert out.notes == ("plant: program of 2 samples",)


def test_without_exit_at_end_the_plant_stops_publishing_at_the_end_but_does_not_exit() -> None:
    supervisor, backend = _started(exit_at_end=False)
    supervisor.update(0.025, Program(2))
    assert [_answer(supervisor, 0.03 + i * TS).result for i in range(2)] == [
        Result.PUBLISH, Result.IDLE]
    assert supervisor.phase is Phase.WAITING
    assert backend.safe_stops == 0


# ----------------------------------------------------------------------------- real time
def _running(**kwargs: object) -> tuple[PlantSupervisor, Backend]:
    supervisor, backend = _started("realtime", **kwargs)
    out = _answer(supervisor, 0.05, k=0)
    assert out == Output(Result.START_CLOCK,
                         notes=("plant: every axis answered sample 0, running in real time",))
    return supervisor, backend


def test_realtime_keeps_the_drives_alive_while_sample_0_waits_and_a_hold_fault_stops() -> None:
    supervisor, backend = _started("realtime")
    assert supervisor.update(0.04, Watchdog()).result is Result.IDLE
    backend.fail_hold = "drive fault on axis y waiting for sample 0 (pin y.fault true)"
    out = supervisor.update(0.06, Watchdog())
    assert out.result is Result.FAULT
    assert out.message.startswith("plant: fault: drive fault on axis y waiting for sample 0")


def test_realtime_ticks_apply_the_newest_commands_and_count_late_samples() -> None:
    supervisor, backend = _running()  # sample 0 answered with (0.1, 0.2)
    bare = _machine(quantization=0.0)  # the same machine given what each tick should apply
    newest = [0.1, 0.2]
    now = 0.05
    for k in range(1, 21):
        now += TS
        assert supervisor.update(now, Tick()).result is Result.PUBLISH
        bare.advance(list(newest))  # the tick applied the newest command of each axis
        assert backend.measure() == bare.measure()
        newest[0] = 0.01 * k
        supervisor.update(now + 1e-4, Command("x", k, newest[0]))
        if k % 4:  # y skips every fourth sample: the tick applies its previous command
            newest[1] = -0.02 * k
            supervisor.update(now + 1e-4, Command("y", k, newest[1]))
    # Samples 4, 8, 12, 16 had no command from y in time: deadline misses, not a fault (the
    # tick that would find sample 20 late has not come yet).
    assert supervisor.stats.misses == 4
    assert backend.k == 20
    assert math.isclose(supervisor.stats.summary().period_mean_us, 1000.0, rel_tol=1e-6)


def test_realtime_an_axis_silent_for_command_timeout_is_a_fault_naming_it() -> None:
    supervisor, backend = _running(command_timeout=0.2)
    now = 0.05
    for k in range(1, 300):
        now += TS
        out = supervisor.update(now, Tick())
        if out.result is Result.FAULT:
            break
        supervisor.update(now + 1e-4, Command("y", k, 0.0))  # x has gone quiet
    assert out.result is Result.FAULT
    assert out.message.startswith("plant: fault: no command from axis_x for 0.20")
    assert "(command_timeout 0.2 s)" in out.message
    assert "commands forced to 0 V" in out.message
    assert "deadline misses" in out.message  # the timing report of the run so far
    assert 0.2 < now - 0.05 <= 0.2 + 2 * TS
    assert backend.safe_stops == 1


def test_realtime_an_axis_that_stops_keeping_up_is_a_fault_after_n_misses_in_a_row() -> None:
    supervisor, _ = _running(max_consecutive_misses=50, command_timeout=30.0)
    now, faults = 0.05, []
    for k in range(1, 200):
        now += TS
        out = supervisor.update(now, Tick())
        if out.result is Result.FAULT:
            faults.append((k, out.message))
            break
        supervisor.update(now + 1e-4, Command("y", k, 0.0))
        if k % 10 == 0:  # x answers now and then, far behind
            supervisor.update(now + 1e-4, Command("x", k - 5, 0.0))
    assert faults
    assert "axis_x missed 50 deadlines in a row" in faults[0][1]
    assert "(max_consecutive_misses 50)" in faults[0][1]


def test_realtime_an_axis_a_period_late_every_sample_keeps_control() -> None:
    supervisor, backend = _running(max_consecutive_misses=5)
    now = 0.05
    for k in range(1, 100):
        now += TS
        assert supervisor.update(now, Tick()).result is Result.PUBLISH
        supervisor.update(now + 1e-4, Command("y", k, 0.0))
        supervisor.update(now + 1e-4, Command("x", k - 1, 0.0))  # always one period behind
    assert backend.k == 99
    assert supervisor.stats.misses == 98  # every tick after the first found x late


# ----------------------------------------------------------------------------- safety
def _reference(start: int, position: list[list[float]], velocity: list[list[float]]
               ) -> Reference:
    return Reference(start, AXES, np.asarray(position, float), np.asarray(velocity, float))


def test_a_following_error_beyond_the_speed_dependent_limit_trips_at_once() -> None:
    limits = AxisLimits(min_ferror=0.01, ferror=0.5, max_velocity=100.0)
    supervisor, backend = _started(limits={"x": limits, "y": AxisLimits()})
    n = 50
    r = np.zeros((n, 2))
    v = np.zeros((n, 2))
    v[:, 0] = 10.0  # mm/s: the limit is max(0.01, 0.5 * 10 / 100) = 0.05 mm
    r[1:, 0] = 0.06  # from sample 1 on a reference 0.06 mm away from a machine at rest
    assert supervisor.update(0.025, _reference(0, r.tolist(), v.tolist())).result is Result.IDLE
    out = _answer(supervisor, 0.03, (0.0, 0.0))
    assert out.result is Result.FAULT
    trip = out.trip
    assert trip is not None
    assert (trip.axis, trip.quantity, trip.k, trip.unit) == ("x", "following error", 1, "mm")
    assert trip.value == pytest.approx(0.06, abs=1e-12)
    assert trip.limit == pytest.approx(ferror_limit(limits, 10.0), abs=1e-15)
    assert trip.limit == pytest.approx(0.05, abs=1e-15)
    assert out.message.startswith("plant: trip: axis x following error 0.06 mm exceeds its "
                                  "limit 0.05 mm at sample 1")
    assert backend.safe_stops == 1
    assert backend.outputs() == [0.0, 0.0]


def test_following_error_within_the_limit_runs_on() -> None:
    supervisor, backend = _started()
    n = 20
    r = np.full((n, 2), 0.5)  # 0.5 mm behind, limit 1 mm at standstill
    supervisor.update(0.025, _reference(0, r.tolist(), np.zeros((n, 2)).tolist()))
    for i in range(10):
        assert _answer(supervisor, 0.03 + i * TS, (0.0, 0.0)).result is Result.PUBLISH
    assert backend.safe_stops == 0


def test_a_reference_that_arrives_late_is_checked_when_it_arrives() -> None:
    supervisor, _ = _started()
    assert _answer(supervisor, 0.03, (0.0, 0.0)).result is Result.PUBLISH  # k=1, no reference
    r = np.zeros((5, 2))
    r[:, 1] = 2.0  # y 2 mm from the machine: beyond min_ferror 1 mm
    out = supervisor.update(0.031, _reference(1, r.tolist(), np.zeros((5, 2)).tolist()))
    assert out.result is Result.FAULT
    assert out.trip is not None
    assert (out.trip.axis, out.trip.quantity, out.trip.k) == ("y", "following error", 1)


def test_a_reference_beyond_the_soft_limit_trips_when_it_arrives_before_motion() -> None:
    limits = AxisLimits(min_position=-5.0, max_position=5.0, min_ferror=100.0)
    supervisor, backend = _supervisor(limits={"x": limits, "y": limits})
    r = np.zeros((5, 2))
    r[2, 1] = -5.5  # sample 2 of y, still connecting: the machine never moves
    assert supervisor.update(0.01, _reference(0, r.tolist(), np.zeros((5, 2)).tolist())
                             ).result is Result.IDLE  # the program may name the segment yet
    out = supervisor.update(0.02, Watchdog())
    assert out.trip is not None
    assert (out.trip.axis, out.trip.quantity, out.trip.value, out.trip.limit, out.trip.k) == (
        "y", "reference position", -5.5, -5.0, 2)
    assert not backend.enabled
    assert supervisor.update(0.04, Watchdog()).result is Result.IDLE  # and never starts


def _program(*segments: Mapping[str, object]) -> Program:
    return Program(100, {"feedrate": 1000.0, "acceleration": 1000.0, "settle_time": 0.3,
                         "segments": list(segments)}, AXES)


def test_a_program_beyond_travel_is_refused_before_motion_naming_segment_and_axis() -> None:
    limits = {"x": AxisLimits(max_position=50.0), "y": AxisLimits(min_position=-12.0)}
    supervisor, backend = _supervisor(limits=limits)
    line = {"type": "line", "start": [0.0, 0.0], "end": [40.0, 0.0]}
    # A full R10 circle about (40, -1) reaches y = -11 (inside) and x = 50 (on the limit) ...
    circle = {"type": "arc", "start": [40.0, 9.0], "end": [40.0, 9.0], "center": [40.0, -1.0],
              "direction": "ccw"}
    assert supervisor.update(0.01, _program(line, circle)).result is Result.IDLE
    # ... about (40, -3) it reaches y = -13.
    low = dict(circle, start=[40.0, 7.0], end=[40.0, 7.0], center=[40.0, -3.0])
    supervisor, backend = _supervisor(limits=limits)
    out = supervisor.update(0.01, _program(line, low))
    assert out.result is Result.FAULT
    assert out.message == ("plant: fault: program refused before motion: program segment 2 "
                           "(arc) takes axis y to -13 mm, beyond min_position -12 mm")
    assert not backend.enabled


def test_a_raw_reference_run_has_no_program_to_check() -> None:
    supervisor, _ = _supervisor()
    assert supervisor.update(0.01, Program(10, None, AXES)).result is Result.IDLE


def test_a_measured_position_beyond_the_soft_limit_trips() -> None:
    limits = AxisLimits(min_position=-0.001, max_position=0.001)
    supervisor, backend = _started(limits={"x": AxisLimits(), "y": limits})
    out = Output(Result.PUBLISH)
    for i in range(100):
        out = _answer(supervisor, 0.03 + i * TS, (0.0, -1.0))  # y runs off negative
        if out.result is not Result.PUBLISH:
            break
    assert out.trip is not None
    assert (out.trip.axis, out.trip.quantity, out.trip.limit) == ("y", "position", -0.001)
    assert out.trip.value < -0.001
    assert out.trip.k == backend.k


@pytest.mark.parametrize("command", [150.0, -1e9, math.nan, math.inf])
def test_a_command_beyond_max_command_or_not_finite_trips_and_is_not_applied(
        command: float) -> None:
    supervisor, backend = _started()
    out = _answer(supervisor, 0.03, (0.0, command))
    assert out.trip is not None
    assert (out.trip.axis, out.trip.quantity, out.trip.limit, out.trip.unit) == (
        "y", "command", 100.0, "V")
    assert backend.k == 0  # never applied
    assert backend.outputs() == [0.0, 0.0]


def test_the_initial_position_is_checked_at_start_up() -> None:
    backend = Backend(_machine(quantization=0.0, **{"x.initial_position": 20.0}))
    limits = {"x": AxisLimits(max_position=10.0), "y": AxisLimits()}
    supervisor = PlantSupervisor(backend, mode="lockstep", now=0.0, limits=limits)
    out = supervisor.update(0.02, Watchdog())
    assert out.trip is not None
    assert (out.trip.quantity, out.trip.value, out.trip.limit) == ("position", 20.0, 10.0)


def test_an_unstable_loop_trips_within_one_sample_of_crossing_the_limit() -> None:
    # P control with Kp = 8 V/mm on a drive whose gain tripled: Kp * 3 is beyond the stable
    # range of Table A.2's x axis; the error grows until the limit trips.
    supervisor, backend = _started()
    backend.inner.set_gain_scale("x", 3.0)
    backend.inner.set_gain_scale("y", 3.0)
    n, v = 4000, 16.0  # mm/s along x
    r = np.zeros((n, 2))
    r[:, 0] = v * TS * np.arange(n)
    vel = np.zeros((n, 2))
    vel[:, 0] = v
    supervisor.update(0.025, _reference(0, r.tolist(), vel.tolist()))
    limit = ferror_limit(AxisLimits(), v)
    errors = []
    out = Output(Result.PUBLISH)
    for i in range(n - 1):
        y, _ = backend.measure()
        k = backend.k
        errors.append(r[k, 0] - y[0])
        out = _answer(supervisor, 0.03 + i * TS, (8.0 * (r[k, 0] - y[0]), -8.0 * y[1]))
        if out.result is not Result.PUBLISH:
            break
    assert out.trip is not None
    assert out.trip.quantity == "following error"
    assert np.max(np.abs(errors)) <= limit  # every sample published was within the limit
    assert abs(out.trip.value) > limit


# ----------------------------------------------------------------------------- servo clock
def test_servo_clocked_ticks_sample_only_when_the_servo_thread_has_run() -> None:
    supervisor, backend = _running(command_timeout=30.0)
    now, count = 0.05, 2**32 - 3  # the count wraps (u32) during the run
    samples = []
    # The thread's periods seen by successive ticks: 1 each, then a stall of 4 ticks (the
    # thread did not run: no sample, the reference stays), then the thread's catch-up of 5
    # periods at once (it applied the held command 4 more times).
    for periods in [1, 1, 1, 0, 0, 0, 0, 5, 1, 1]:
        now += TS
        count = (count + periods) % 2**32
        out = supervisor.update(now, Tick(servo=count))
        assert out.result is (Result.PUBLISH if periods else Result.IDLE)
        samples.append(backend.k)
        supervisor.update(now + 1e-4, Command("x", backend.k, 0.0))
        supervisor.update(now + 1e-4, Command("y", backend.k, 0.0))
    assert samples == [1, 2, 3, 3, 3, 3, 3, 4, 5, 6]
    summary = supervisor.stats.summary()
    assert (summary.servo_waits, summary.servo_held) == (4, 4)
    assert "servo waits 4, servo periods held 4" in supervisor.timing_text()


def test_a_servo_thread_that_stops_is_a_fault_after_command_timeout() -> None:
    supervisor, backend = _running(command_timeout=0.1)
    now = 0.05
    assert supervisor.update(now + TS, Tick(servo=7)).result is Result.PUBLISH
    supervisor.update(now + TS + 1e-4, Command("x", 1, 0.0))
    supervisor.update(now + TS + 1e-4, Command("y", 1, 0.0))
    for k in range(2, 200):
        out = supervisor.update(now + k * TS, Tick(servo=7))  # the count stands still
        if out.result is not Result.IDLE:
            break
    assert out.result is Result.FAULT
    assert "HAL servo thread stalled: its count (pin servo-count) has not advanced for 0.10" in \
        out.message
    assert "(command_timeout 0.1 s)" in out.message
    assert 0.1 < (now + k * TS) - (now + TS) <= 0.1 + 2 * TS
    assert backend.safe_stops == 1


def test_the_ferror_bounds_for_the_hal_side_follow_the_reference_and_its_speed() -> None:
    limits = AxisLimits(min_ferror=0.1, ferror=2.0, max_velocity=100.0)
    supervisor, _ = _started(limits={"x": limits, "y": limits})
    assert supervisor.ferror_bounds() is None  # no reference yet: the machine holds
    position = [[0.5 * i, -0.25 * i] for i in range(10)]
    velocity = [[50.0, -1.0]] * 10
    supervisor.update(0.025, _reference(0, position, velocity))
    bounds = supervisor.ferror_bounds()
    assert bounds is not None
    assert bounds[0] == (0.0, ferror_limit(limits, 50.0), 50.0)
    assert bounds[0][1] == pytest.approx(1.0, abs=1e-15)  # 2.0 * 50 / 100
    assert bounds[1] == (0.0, 0.1, -1.0)  # below min_ferror's speed: min_ferror
